"""Where the ``"sqp"`` allocator starts SLSQP: never at zero.

At ``F_i = 0`` the norm (14) and the constraint (12) have no useful gradient, and SLSQP
stalls (with the exact norm it fails outright). A cold start puts every rope on its inscribed
cone's axis (``allocation.cones``), strictly inside the original feasible set; a warm start
is the previous sample's solution (the paper's choice) with the ropes that were slack, or are
back in service, moved off zero the same way.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import nnls

from .cones import inscribed_cones
from .problem import AllocationProblem
from .sqp_program import RopeProgram

START_RIDGE = 0.1
"""Ridge weight of ``cone_start``'s least squares (wrench rows are N and N m per N of pull)."""


def cone_start(problem: AllocationProblem, program: RopeProgram,
               floor: float) -> np.ndarray:
    """A cold start ``x`` ``(3k,)`` that satisfies (12), (13) and the bounds STRICTLY, with
    every rope taut.

    ``F_i = t_i d_i`` with ``d_i`` the inscribed cone's axis and ``t >= 0`` the
    ridge-regularised non-negative least-squares fit of the wrench (10),
    ``min |B t - w|^2 + rho |t|^2`` (``B`` ``(6, k)`` the wrench of a unit pull along each
    axis). The ridge spreads the load over all ropes, as the optimum of (14) usually does,
    where a plain fit picks at most six (measured: about half the cold iterations for four
    ropes). Then ``t >= floor > 0`` and ``t <= 0.999 max_force``."""
    act = program.layout.active
    axes = inscribed_cones(problem).axes[act]  # (k, 3) unit
    basis = np.vstack([axes.T, np.cross(problem.arms[act], axes).T])
    k = axes.shape[0]
    ridge = np.vstack([basis, np.sqrt(START_RIDGE) * np.eye(k)])
    weights = nnls(ridge, np.concatenate([problem.wrench, np.zeros(k)]))[0]
    weights = np.maximum(weights, floor)
    if program.caps.size:
        bounded = program.layout.bounded
        weights[bounded] = np.minimum(weights[bounded], 0.999 * program.caps)
    return (weights[:, None] * axes).ravel()


def warm_start(previous: np.ndarray, problem: AllocationProblem, program: RopeProgram,
               floor: float, restart: float) -> np.ndarray:
    """The previous forces ``(n, 3)`` of the ropes in service as ``x`` ``(3k,)``; a rope
    below ``floor`` N (e.g. back in service) restarts at ``restart`` N along its inscribed
    cone's axis, where (12) holds strictly, rather than at zero."""
    forces = previous[program.layout.active].copy()
    slack = (forces * forces).sum(axis=1) < floor * floor
    if slack.any():
        axes = inscribed_cones(problem).axes[program.layout.active]
        forces[slack] = restart * axes[slack]
    return forces.ravel()
