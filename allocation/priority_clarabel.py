"""Stages 1-2 of a prioritised wrench (``allocation.priority``) as conic programs, by Clarabel.

Used by ``socp`` (its inner cones, (13), the bound; the residual as an EPIGRAPH cone
``|A_r F - r| <= s``, minimise ``s``) and by ``pinv`` (the bound only; the residual as
BOUNDED LEAST SQUARES ``1/2 |A_r F - r|^2`` with ``|F_i| <= max_force_i``). The stages:

- force phase: ``A_r F = sum F_i``, ``r = f``;
- torque phase: ``A_r F = sum (R p_i) x F_i``, ``r = tau``, with ``sum F_i = f`` (zero cone)
  when the force phase met ``f``, else ``|sum F_i - f| <= (1 + EDGE_SLACK) |f* - f|`` (a cone:
  ``f*`` is on the edge of the achievable forces, where an equality leaves an interior-point
  method no interior).

Variables are the forces of the ropes in service only (the others are exactly zero), divided
by ``scale = max(1, |f|_inf)``. A tiny ``REGULARISATION / 2 |F|^2`` makes the answer unique;
``allocation.priority``'s stage 3 then re-solves the allocator's own program. Built fresh each
call (the programs are small, and run only when the exact program has no solution).
"""

from __future__ import annotations

from collections.abc import Callable

import clarabel
import numpy as np
import scipy.sparse as sp

from .base import Outcome
from .carrier import carrier_blocks, scaled_carrier
from .problem import AllocationProblem
from .result import AllocationStatus
from .socp_data import ConeRows
from .sqp_layout import equality_blocks

REGULARISATION = 1e-8
"""Weight of ``1/2 |F / scale|^2`` added to each stage's objective (uniqueness)."""
EDGE_SLACK = 1e-7
"""Relative room of the torque phase's force residual over the force phase's least one."""
GOOD = {"Solved": AllocationStatus.OPTIMAL, "AlmostSolved": AllocationStatus.INACCURATE}


def least_residual(problem: AllocationProblem, force: np.ndarray | None, *,
                   cone_rows: ConeRows | None, upward: bool, epigraph: bool,
                   tolerance: float = 1e-9, max_iterations: int = 200,
                   extra: Callable[[float], list] | None = None) -> Outcome:
    """One stage (force phase when ``force`` is ``None``, else the torque phase with
    ``sum F_i = force`` ``(3,)``) over the hard set: ``cone_rows`` (per rope
    ``G_i F_i + h_i in SOC(3)``, N; ``None`` for none), ``F_iz >= 0`` when ``upward``, the
    problem's bounds. ``epigraph``: minimise ``|r|`` (SOC) rather than ``1/2 |r|^2``.
    ``extra(scale)``: more hard blocks ``(A (rows, 3k), b, cone)`` with ``b - A y in cone``
    on the scaled forces ``y`` of the ropes in service (``socp_rates.rate_blocks``).

    Returns an ``Outcome`` with forces ``(n, 3)``, or without when Clarabel did not solve it.
    """
    act = np.flatnonzero(problem.mask)
    k, n = act.size, problem.n
    if k == 0:
        return Outcome(np.zeros((n, 3)), AllocationStatus.OPTIMAL, 0, "no rope in service")
    scale = max(1.0, float(np.abs(problem.force).max()))
    blocks = equality_blocks(problem.arms[act]).reshape(6, 3 * k)
    if force is None:
        a_r, r = blocks[:3], problem.force / scale
    else:
        a_r, r = blocks[3:], problem.torque / scale
    nf = 3 * k
    nv = nf + (1 if epigraph else 0)
    rows: list[np.ndarray] = []
    rhs: list[np.ndarray] = []
    cones: list[object] = []

    def add(mat: np.ndarray, vec: np.ndarray, cone: object) -> None:
        full = np.zeros((mat.shape[0], nv))
        full[:, :mat.shape[1]] = mat
        rows.append(full)
        rhs.append(np.asarray(vec, dtype=float))
        cones.append(cone)

    if force is not None:
        target = np.asarray(force, dtype=float)
        reach = float(np.linalg.norm(target - problem.force))
        if reach == 0.0:  # sum F_i = f  (Clarabel: b - A x in ZeroCone)
            add(blocks[:3], target / scale, clarabel.ZeroConeT(3))
        else:
            # f is out of reach and f* is on the edge of what the ropes can produce, where the
            # equality leaves no interior: keep the force residual within its least value
            mat = np.zeros((4, nf))
            mat[1:] = -blocks[:3]
            radius = reach * (1.0 + EDGE_SLACK) / scale + EDGE_SLACK
            add(mat, np.r_[radius, -problem.force / scale], clarabel.SecondOrderConeT(4))
    # (13) F_iz >= 0 and a vacuous 0 <= 1 row (so the program is never without rows)
    lin = np.zeros((k + 1 if upward else 1, nf))
    if upward:
        lin[np.arange(k), 3 * np.arange(k) + 2] = -1.0
    add(lin, np.r_[np.zeros(k if upward else 0), 1.0], clarabel.NonnegativeConeT(lin.shape[0]))
    bounds = problem.bounds[act] / scale
    for j in np.flatnonzero(np.isfinite(bounds)):  # |F_j| <= M_j
        mat = np.zeros((4, nf))
        mat[1:, 3 * j:3 * j + 3] = -np.eye(3)
        add(mat, np.r_[bounds[j], 0.0, 0.0, 0.0], clarabel.SecondOrderConeT(4))
    if cone_rows is not None:  # G_j F_j + h_j in SOC(3)
        for pos, j in enumerate(act):
            mat = np.zeros((3, nf))
            mat[:, 3 * pos:3 * pos + 3] = -cone_rows.gains[j]
            add(mat, cone_rows.offsets[j] / scale, clarabel.SecondOrderConeT(3))
    for mat, vec, cone in (extra(scale) if extra is not None else []):
        add(mat, vec, cone)
    for mat, vec, cone in carrier_blocks(scaled_carrier(problem, scale), k):
        add(mat, vec, cone)
    diag = np.r_[np.full(nf, REGULARISATION), np.zeros(nv - nf)]
    if epigraph:  # |A_r F - r| <= s
        mat = np.zeros((4, nv))
        mat[0, nf] = -1.0
        mat[1:, :nf] = -a_r
        rows.append(mat)
        rhs.append(np.r_[0.0, -r])
        cones.append(clarabel.SecondOrderConeT(4))
        p = sp.diags(diag, format="csc")
        q = np.r_[np.zeros(nf), 1.0]
    else:  # 1/2 |A_r F - r|^2
        dense = np.diag(diag)
        dense[:nf, :nf] += a_r.T @ a_r
        p = sp.csc_matrix(np.triu(dense))
        q = np.r_[-a_r.T @ r, np.zeros(nv - nf)]
    a = sp.csc_matrix(np.vstack(rows))
    b = np.concatenate(rhs)
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_feas = settings.tol_gap_abs = settings.tol_gap_rel = tolerance
    settings.max_iter = max_iterations
    settings.max_threads = 1
    solution = clarabel.DefaultSolver(sp.triu(p, format="csc"), q, a, b, cones,
                                      settings).solve()
    status = str(solution.status)
    what = "force" if force is None else "torque"
    text = f"{what} residual by Clarabel: {status} after {int(solution.iterations)} iterations"
    if status not in GOOD:
        return Outcome(None, AllocationStatus.FAILED, int(solution.iterations), text)
    x = np.asarray(solution.x)
    out = np.zeros((n, 3))
    out[act] = x[:nf].reshape(k, 3) * scale
    if upward:
        out[:, 2] = np.maximum(out[:, 2], 0.0)
    return Outcome(out, GOOD[status], int(solution.iterations), text)
