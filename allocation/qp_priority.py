"""``qp``'s residual phases of a prioritised wrench (``allocation.priority``): a QUADRATIC
residual over the allocator's own polyhedral set, solved by the allocator's own solver.

    minimise    1/2 |A_r F - r|^2 + REGULARISATION / 2 sum_i w_i |F_i|^2
    subject to  N_ik . F_i >= 0 (faces), C_ij . F_i <= b_ij (caps), [sum F_i = f*],
                the rate rows of ``allocation.qp_rates`` when they apply

``A_r F - r`` is the force residual ``sum F_i - f`` (force phase) or the torque residual
(torque phase, with the zero-cone row ``sum F_i = f*``). Variables are the ropes in service,
divided by ``scale = max(1, |f|_inf)``. It goes through qpsolvers with the allocator's solver
(``osqp``, ``daqp``, or the named qpsolvers backend) and its tolerances; the regularisation
keeps the Hessian positive definite for the active-set solvers.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np
import qpsolvers

from .base import Outcome
from .problem import AllocationProblem
from .qp_data import QPSOLVERS_PREFIX
from .qp_qpsolvers import solve_ropes
from .qp_rates import lie_rows, polyhedral_rows, rate_rows
from .result import AllocationStatus
from .sqp_layout import equality_blocks

if TYPE_CHECKING:
    from .qp import QPAllocator

REGULARISATION = 1e-7
"""Weight of the allocator's cost ``1/2 sum w_i |F_i / scale|^2`` in each phase."""

RETRIES = ("daqp", "clarabel")
"""Solvers (through qpsolvers) that take over a residual phase the allocator's own solver
could not finish, in this order (its own solver skipped): the active-set method is exact on
this small dense QP, the interior-point method indifferent to its conditioning."""

FORCE_BAND = 5e-7
"""Half-width, in scaled newtons (``F / scale``), of the band about the force phase's force
that a retried torque phase keeps: inside ``priority.RESIDUAL_TOLERANCE``, which the
answer's force must meet."""


def qp_least_residual(allocator: QPAllocator, problem: AllocationProblem,
                      force: np.ndarray | None, start: np.ndarray | None) -> Outcome:
    """``Allocator._least_residual`` for ``qp``; ``start`` ``(n, 3)`` warm-starts it."""
    settings = allocator.settings
    data = allocator.data(problem)
    act = np.flatnonzero(problem.mask)
    k, n = act.size, problem.n
    if k == 0:
        return Outcome(np.zeros((n, 3)), AllocationStatus.OPTIMAL, 0, "no rope in service")
    scale = max(1.0, float(np.abs(problem.force).max()))
    blocks = equality_blocks(problem.arms[act]).reshape(6, 3 * k)
    if force is None:
        a_r, r = blocks[:3], problem.force / scale
        eq_a = eq_b = None
    else:
        a_r, r = blocks[3:], problem.torque / scale
        eq_a, eq_b = blocks[:3], np.asarray(force, dtype=float) / scale
    g_cone, h_cone = polyhedral_rows(data, act, scale)
    g_rate, h_rate = np.zeros((0, 3 * k)), np.zeros(0)
    if allocator.rates.applies(allocator.previous, n):
        g_rate, h_rate = rate_rows(allocator.rates, allocator.previous, problem.mask,
                                   settings.faces, scale)
    g_lie, h_lie = lie_rows(problem, settings.faces)  # the lie cone: hard, kept here too
    g_rate, h_rate = np.vstack([g_rate, g_lie]), np.concatenate([h_rate, h_lie])
    weights = np.repeat(data.weights[act], 3)
    hessian, linear = a_r.T @ a_r + REGULARISATION * np.diag(weights), -a_r.T @ r
    qp = qpsolvers.Problem(P=hessian, q=linear, G=np.vstack([g_cone, g_rate]),
                           h=np.concatenate([h_cone, h_rate]), A=eq_a, b=eq_b)
    initvals = None if start is None else (np.asarray(start)[act] / scale).ravel()
    what = "force residual" if force is None else "torque residual"
    out = solve_ropes(qp, settings, act, n, scale, initvals, what, polish=False)
    banded = None  # the retries' program: the torque phase's force as a band
    for backup in RETRIES:
        if out.forces is not None:
            break
        if backup == settings.solver or backup not in qpsolvers.available_solvers:
            continue
        # a first-order method can run out of iterations on this small dense QP, and the
        # active-set method call a torque phase infeasible whose start is the force phase's
        # own answer: that answer meets its faces only to the solver's tolerance, so the
        # retries keep its force within a band FORCE_BAND wide instead of exactly
        if banded is None:
            banded = qp if eq_a is None else qpsolvers.Problem(
                P=hessian, q=linear, G=np.vstack([g_cone, g_rate, eq_a, -eq_a]),
                h=np.concatenate([h_cone, h_rate, eq_b + FORCE_BAND, FORCE_BAND - eq_b]))
        again = solve_ropes(banded, dataclasses.replace(settings,
                                                        backend=QPSOLVERS_PREFIX + backup),
                            act, n, scale, initvals, f"{what} (after {out.message})")
        if again.forces is not None:
            return Outcome(again.forces, again.status, out.iterations + again.iterations,
                           again.message)
    return out
