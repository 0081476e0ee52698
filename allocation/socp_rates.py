"""``socp`` with rate limits (``allocation.rates``): the program of ``allocation.socp_clarabel``
plus, as second-order cones on the scaled forces ``y = F / scale``,

    |y_i - P_i / scale| <= max_change / scale                    (change bound, SOC(4))
    |(b1_i . y_i, b2_i . y_i)| <= tan(max_turn) e_i . y_i         (turn bound, SOC(3))
    + (rate_weight scale / 2) |y_i - P_i / scale|^2              (in the objective)

with ``e_i = P_i / |P_i|`` and ``(e, b1, b2)`` orthonormal (``rates.turn_frames``); the
problem's lie cone (``AllocationProblem.lie_angle``) is the same cone around each rope's
``lying`` direction (``lie_blocks``), and a sample that has one comes here too. Built
fresh each call with Clarabel's own API (the rows depend on the previous answer); the
tuned in-place backends serve the samples without rate limits.
"""

from __future__ import annotations

import math

import clarabel
import numpy as np
import scipy.sparse as sp

from .carrier import carrier_blocks
from .problem import AllocationProblem
from .rates import RateLimits, turn_frames
from .socp_clarabel import BackendAnswer, solver_settings
from .socp_data import SampleData
from .sqp_layout import equality_blocks


def rate_blocks(rates: RateLimits, previous: np.ndarray, mask: np.ndarray,
                scale: float) -> list[tuple[np.ndarray, np.ndarray, object]]:
    """Clarabel blocks ``(A (rows, 3k), b (rows,), cone)`` with ``b - A y in cone`` over the
    scaled forces ``y`` ``(3k,)`` of the ropes in service ``mask`` ``(n,)``."""
    act = np.flatnonzero(mask)
    k = act.size
    blocks: list[tuple[np.ndarray, np.ndarray, object]] = []
    prev = previous[act] / scale
    if rates.max_change is not None:
        for pos in range(k):
            mat = np.zeros((4, 3 * k))
            mat[1:, 3 * pos:3 * pos + 3] = -np.eye(3)
            blocks.append((mat, np.r_[rates.max_change / scale, -prev[pos]],
                           clarabel.SecondOrderConeT(4)))
    turning = rates.turning(previous, mask)[act]
    if turning.any():
        blocks += _cone_blocks(turn_frames(previous[act]), rates.max_turn,
                               np.flatnonzero(turning), k)
    return blocks


def _cone_blocks(frames: np.ndarray, angle: float, positions: np.ndarray, k: int
                 ) -> list[tuple[np.ndarray, np.ndarray, object]]:
    """SOC(3) blocks ``|(b1 . y, b2 . y)| <= tan(angle) e . y`` for the ropes at ``positions``
    among the ``k`` in service, each in its frame ``frames[pos]`` (rows ``e, b1, b2``)."""
    tan = math.tan(angle)
    blocks: list[tuple[np.ndarray, np.ndarray, object]] = []
    for pos in positions:
        mat = np.zeros((3, 3 * k))
        mat[0, 3 * pos:3 * pos + 3] = -tan * frames[pos, 0]
        mat[1:, 3 * pos:3 * pos + 3] = -frames[pos, 1:]
        blocks.append((mat, np.zeros(3), clarabel.SecondOrderConeT(3)))
    return blocks


def lie_blocks(problem: AllocationProblem) -> list[tuple[np.ndarray, np.ndarray, object]]:
    """Clarabel blocks of the problem's lie cone over the scaled forces ``(3k,)`` of the ropes
    in service (the cone has its apex at 0: any scale); ``[]`` without one."""
    act = np.flatnonzero(problem.mask)
    k = act.size
    if not problem.has_lie_cone or k == 0:
        return []
    return _cone_blocks(turn_frames(problem.lying[act]), problem.lie_angle, np.arange(k), k)


def solve_with_rates(data: SampleData, rates: RateLimits, previous: np.ndarray,
                     mask: np.ndarray, tolerance: float, max_iterations: int,
                     lie: list[tuple[np.ndarray, np.ndarray, object]] | None = None
                     ) -> BackendAnswer:
    """The ``socp`` program of ``data`` with ``rates`` against ``previous`` ``(n, 3)`` and the
    lie cone's blocks ``lie`` (``lie_blocks``), when given."""
    n = data.n
    act = np.flatnonzero(mask)
    k = act.size
    nv = k + 3 * k  # (t, F) of the ropes in service
    f0 = k
    rows: list[np.ndarray] = []
    rhs: list[np.ndarray] = []
    cones: list[object] = []

    def add(mat: np.ndarray, vec: np.ndarray, cone: object) -> None:
        rows.append(mat)
        rhs.append(np.asarray(vec, dtype=float))
        cones.append(cone)

    eq = np.zeros((6, nv))
    eq[:, f0:] = equality_blocks(data.arms[act]).reshape(6, 3 * k)
    add(eq, data.wrench, clarabel.ZeroConeT(6))  # (10)
    lin = np.zeros((2 * k, nv))
    lin[np.arange(k), f0 + 3 * np.arange(k) + 2] = -1.0  # (13)
    lin[k + np.arange(k), np.arange(k)] = data.bound_gain[act]  # bound on t_i
    add(lin, np.r_[np.zeros(k), data.bound_value[act]], clarabel.NonnegativeConeT(2 * k))
    for pos in range(k):  # |F_i| <= t_i
        mat = np.zeros((4, nv))
        mat[0, pos] = -1.0
        mat[1:, f0 + 3 * pos:f0 + 3 * pos + 3] = -np.eye(3)
        add(mat, np.zeros(4), clarabel.SecondOrderConeT(4))
    for pos, j in enumerate(act):  # inner approximation of (12)
        mat = np.zeros((3, nv))
        mat[:, f0 + 3 * pos:f0 + 3 * pos + 3] = -data.rows.gains[j]
        add(mat, data.rows.offsets[j], clarabel.SecondOrderConeT(3))
    for mat, vec, cone in (rate_blocks(rates, previous, mask, data.scale)
                           + carrier_blocks(data.carrier, k) + list(lie or [])):
        full = np.zeros((mat.shape[0], nv))
        full[:, f0:] = mat
        add(full, vec, cone)
    weight = rates.rate_weight * data.scale
    diag = np.r_[np.zeros(k), np.full(3 * k, data.quadratic + weight)]
    q = np.r_[np.ones(k), -rates.rate_weight * previous[act].ravel()]
    settings = clarabel.DefaultSettings()
    for key, value in solver_settings(tolerance, max_iterations).items():
        setattr(settings, key, value)
    settings.presolve_enable = True
    settings.equilibrate_enable = True
    hessian = sp.diags(diag, format="csc")
    if data.lie is not None:  # the ropes' lie (AllocationProblem.lie_blocks), scaled
        hessian = hessian + sp.block_diag([sp.csc_matrix((k, k))]
                                          + [sp.csc_matrix(b) for b in data.lie[act]],
                                          format="csc")
    solver = clarabel.DefaultSolver(sp.triu(hessian, format="csc"), q,
                                    sp.csc_matrix(np.vstack(rows)), np.concatenate(rhs),
                                    cones, settings)
    sol = solver.solve()
    x = np.asarray(sol.x)
    forces = None
    if x.shape == (nv,):
        forces = np.zeros((n, 3))
        forces[act] = x[f0:].reshape(k, 3) * data.scale
    constant = 0.5 * rates.rate_weight * float(np.sum(previous[act] ** 2))
    return BackendAnswer(forces=forces, status=str(sol.status), iterations=int(sol.iterations),
                         cost=float(sol.obj_val) * data.scale + constant)
