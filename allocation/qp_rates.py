"""``qp`` with rate limits (``allocation.rates``), as polyhedral rows the QP keeps linear:

    -d / sqrt(3) <= F_ik - P_ik <= d / sqrt(3)        a box inside the ball |F_i - P_i| <= d
    M_ij . F_i >= 0, j < faces                         inside the turn cone around P_i
    + rate_weight / 2 |F - P|^2                        in the cost

where ``M_ij`` are the inward normals of the polyhedral cone of ``faces`` rays on the circular
cone of half-angle ``max_turn`` around ``e_i = P_i / |P_i|`` (``cones.polyhedral_faces``).
Both are INNER approximations, like the qp's own cone and cap. The samples with rate limits
go through qpsolvers with the allocator's solver; the others keep the in-place backends.
So do the samples whose problem has a lie term (``AllocationProblem.lie_blocks``: its
``B_i`` blocks join the Hessian; with or without rate limits) or a lie cone (``lie_rows``:
the same polyhedral cone as the turn bound's, around each rope's ``lying`` direction with
half-angle ``lie_angle``).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
import qpsolvers

from .base import Outcome
from .cones import InscribedCones, polyhedral_faces
from .problem import AllocationProblem
from .qp_qpsolvers import solve_ropes
from .rates import RateLimits
from .sqp_layout import equality_blocks

if TYPE_CHECKING:
    from .qp import QPAllocator, QPData


def polyhedral_rows(data: QPData, act: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """``G y <= h`` ``((rows, 3k), (rows,))`` of the qp's faces and finite caps on the scaled
    forces ``y = F / scale`` of the ropes ``act``."""
    k = act.size
    g_rows, h_vals = [], []
    for pos, j in enumerate(act):
        cols = slice(3 * pos, 3 * pos + 3)
        faces = np.zeros((data.n_faces, 3 * k))
        faces[:, cols] = -data.faces[j]
        g_rows.append(faces)
        h_vals.append(np.zeros(data.n_faces))
        finite = np.isfinite(data.cap_bounds[j])
        if finite.any():
            caps = np.zeros((int(finite.sum()), 3 * k))
            caps[:, cols] = data.caps[j][finite]
            g_rows.append(caps)
            h_vals.append(data.cap_bounds[j][finite] / scale)
    return np.vstack(g_rows), np.concatenate(h_vals)


def rate_rows(rates: RateLimits, previous: np.ndarray, mask: np.ndarray, faces: int,
              scale: float) -> tuple[np.ndarray, np.ndarray]:
    """``G y <= h`` of the rate bounds (module docstring) on the scaled forces of the ropes in
    service ``mask``; ``(0, 3k)`` when none is on."""
    act = np.flatnonzero(mask)
    k = act.size
    g_rows, h_vals = [np.zeros((0, 3 * k))], [np.zeros(0)]
    prev = previous[act].ravel() / scale
    if rates.max_change is not None:
        half = rates.max_change / math.sqrt(3.0) / scale
        eye = np.eye(3 * k)
        g_rows += [eye, -eye]
        h_vals += [prev + half, half - prev]
    turning = rates.turning(previous, mask)[act]
    if turning.any():
        mags = np.linalg.norm(previous[act][turning], axis=1)
        g_rows.append(_cone_rows(previous[act][turning] / mags[:, None], rates.max_turn,
                                 np.flatnonzero(turning), k, faces))
        h_vals.append(np.zeros(g_rows[-1].shape[0]))
    return np.vstack(g_rows), np.concatenate(h_vals)


def _cone_rows(axes: np.ndarray, angle: float, positions: np.ndarray, k: int,
               faces: int) -> np.ndarray:
    """``G`` ``(t faces, 3k)`` with ``G y <= 0``: ``faces`` planes inside the circular cone of
    half-angle ``angle`` around each unit axis ``axes`` ``(t, 3)``, on the forces of the ropes
    at ``positions`` ``(t,)`` among the ``k`` in service."""
    cones = InscribedCones(axes=axes, half_angles=np.full(len(positions), angle))
    normals = polyhedral_faces(cones, faces)  # (t, faces, 3): N . F >= 0
    mat = np.zeros((len(positions) * faces, 3 * k))
    for row, pos in enumerate(positions):
        mat[row * faces:(row + 1) * faces, 3 * pos:3 * pos + 3] = -normals[row]
    return mat


def lie_rows(problem: AllocationProblem, faces: int) -> tuple[np.ndarray, np.ndarray]:
    """``G y <= 0`` of the problem's lie cone on the ropes in service: ``faces`` planes per
    rope inside the circular cone of half-angle ``lie_angle`` around its ``lying`` direction
    (``(0, 3k)`` without a lie cone)."""
    act = np.flatnonzero(problem.mask)
    k = act.size
    if not problem.has_lie_cone or k == 0:
        return np.zeros((0, 3 * k)), np.zeros(0)
    return (_cone_rows(problem.lying[act], problem.lie_angle, np.arange(k), k, faces),
            np.zeros(k * faces))


def solve_with_rates(allocator: QPAllocator, problem: AllocationProblem) -> Outcome:
    """The qp program of ``problem`` with the allocator's rate limits against its previous
    answer (when it has one) and the problem's lie term and lie cone (when it has them), by
    qpsolvers with
    the allocator's solver."""
    settings, rates, previous = allocator.settings, allocator.rates, allocator.previous
    data = allocator.data(problem)
    act = np.flatnonzero(problem.mask)
    k, n = act.size, problem.n
    scale = max(1.0, float(np.abs(problem.force).max()))
    g_cone, h_cone = polyhedral_rows(data, act, scale)
    weights = np.repeat(data.weights[act], 3)
    # the cost over scale^2, in y = F / scale: sum w |y|^2 + rate_weight / 2 |y - P / scale|^2
    # (+ 1/2 y^T B y, the lie term)
    if rates.applies(previous, n):
        g_rate, h_rate = rate_rows(rates, previous, problem.mask, settings.faces, scale)
        hessian = np.diag(2.0 * weights + rates.rate_weight)
        linear = -rates.rate_weight * (previous[act].ravel() / scale)
    else:
        g_rate, h_rate = np.zeros((0, 3 * k)), np.zeros(0)
        hessian, linear = np.diag(2.0 * weights), np.zeros(3 * k)
    g_lie, h_lie = lie_rows(problem, settings.faces)
    g_rate, h_rate = np.vstack([g_rate, g_lie]), np.concatenate([h_rate, h_lie])
    lie = problem.lie_blocks()
    if lie is not None:
        for pos, j in enumerate(act):
            hessian[3 * pos:3 * pos + 3, 3 * pos:3 * pos + 3] += lie[j]
    qp = qpsolvers.Problem(P=hessian, q=linear, G=np.vstack([g_cone, g_rate]),
                           h=np.concatenate([h_cone, h_rate]),
                           A=equality_blocks(problem.arms[act]).reshape(6, 3 * k),
                           b=problem.wrench / scale)
    start = None if previous is None or previous.shape != (n, 3) else \
        (previous[act] / scale).ravel()
    what = ("rate-limited qp" if rates.applies(previous, n) else
            "qp in the lie cone" if problem.has_lie_cone else "qp with the ropes' lie")
    outcome = solve_ropes(qp, settings, act, n, scale, start, what)
    if outcome.forces is None:
        return outcome
    return replace(outcome, cost=data.cost(outcome.forces))
