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
from .qp_qpsolvers import solve_ropes
from .qp_rates import polyhedral_rows, rate_rows
from .result import AllocationStatus
from .sqp_layout import equality_blocks

if TYPE_CHECKING:
    from .qp import QPAllocator

REGULARISATION = 1e-7
"""Weight of the allocator's cost ``1/2 sum w_i |F_i / scale|^2`` in each phase."""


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
    weights = np.repeat(data.weights[act], 3)
    qp = qpsolvers.Problem(P=a_r.T @ a_r + REGULARISATION * np.diag(weights), q=-a_r.T @ r,
                           G=np.vstack([g_cone, g_rate]), h=np.concatenate([h_cone, h_rate]),
                           A=eq_a, b=eq_b)
    initvals = None if start is None else (np.asarray(start)[act] / scale).ravel()
    what = "force residual" if force is None else "torque residual"
    out = solve_ropes(qp, settings, act, n, scale, initvals, what, polish=False)
    if out.forces is None and settings.solver == "osqp" and "daqp" in qpsolvers.available_solvers:
        # a first-order method can run out of iterations on this small dense QP (about 1 in
        # 3000 random wrenches); the active-set solver finishes it exactly
        again = solve_ropes(qp, dataclasses.replace(settings, backend="qpsolvers.daqp"), act,
                            n, scale, initvals, what + " (after OSQP: " + out.message + ")")
        if again.forces is not None:
            return Outcome(again.forces, again.status, out.iterations + again.iterations,
                           again.message)
    return out
