"""Shared test data: the paper's geometry and hypothesis strategies for allocation problems.

Feasible wrenches are made feasible BY CONSTRUCTION: forces are drawn inside a polyhedral
cone that lies inside each rope's inscribed cone (which lies inside the original feasible
set), and the wrench is what they produce. Every allocator's constraint set contains them.
"""

from __future__ import annotations

import numpy as np
from hypothesis import assume
from hypothesis import strategies as st

from allocation import AllocationProblem, inscribed_cones
from allocation.cones import cone_generators
from dynamics.rotations import rotation
from studies.scenario.layouts import rectangle as rectangle_tie_points

PAPER_TIE_POINTS = np.array([[2.0, 1.0, 0.2], [2.0, -1.0, 0.2], [-2.0, -1.0, 0.2],
                             [-2.0, 1.0, 0.2]])
PAPER_SPHERE_HEIGHT = 4.0
PAPER_SPHERE_RADIUS = 3.5
LOAD_WEIGHT = 3.0 * 9.81


def paper_problem(force=(0.0, 0.0, LOAD_WEIGHT), torque=(0.0, 0.0, 0.0), eta=(0.0, 0.0, 0.0),
                  **kwargs) -> AllocationProblem:
    return AllocationProblem(PAPER_TIE_POINTS, rotation(np.asarray(eta, dtype=float)), force,
                             torque, PAPER_SPHERE_HEIGHT, PAPER_SPHERE_RADIUS, **kwargs)


def inner_forces(problem: AllocationProblem, weights: np.ndarray, faces: int = 8,
                 shrink: float = 0.9) -> np.ndarray:
    """Forces ``(n, 3)`` strictly inside every allocator's constraint set.

    ``weights`` ``(n, faces + 1)`` >= 0 mix the axis and ``faces`` rays of a cone ``shrink``
    times narrower than the inscribed one (so they are inside any polyhedral approximation
    with at least ``faces``... faces that share the axis).
    """
    cones = inscribed_cones(problem)
    narrow = type(cones)(axes=cones.axes, half_angles=cones.half_angles * shrink)
    rays = cone_generators(narrow, faces)  # (n, faces, 3)
    dirs = np.concatenate([narrow.axes[:, None, :], rays], axis=1)  # (n, faces + 1, 3)
    return np.einsum("ik,ikj->ij", weights, dirs) * problem.mask[:, None]


@st.composite
def feasible_problems(draw, n_choices=(4,), max_tilt=0.3, with_bounds=False,
                      with_inactive=False):
    """A random attitude (|roll|, |pitch| <= ``max_tilt`` rad, any yaw) and a wrench that
    strictly feasible forces produce. Returns ``(problem, forces_that_work)``.

    Attitudes that bring a tie point within 2% of the sphere are skipped (the paper's
    geometry leaves only 0.9 m between the corners and the sphere when level)."""
    n = draw(st.sampled_from(n_choices))
    phi = draw(st.floats(-max_tilt, max_tilt))
    theta = draw(st.floats(-max_tilt, max_tilt))
    psi = draw(st.floats(-np.pi, np.pi))
    tie = PAPER_TIE_POINTS if n == 4 else rectangle_tie_points(n)
    rot = rotation(np.array([phi, theta, psi]))
    active = None
    if with_inactive and n > 3:
        off = draw(st.integers(0, n - 1))
        active = np.ones(n, dtype=bool)
        active[off] = False
    arms = tie @ rot.T - PAPER_SPHERE_HEIGHT * np.array([0.0, 0.0, 1.0])
    assume(np.linalg.norm(arms, axis=1).min() > PAPER_SPHERE_RADIUS * 1.02)
    base = AllocationProblem(tie, rot, [0, 0, 1.0], [0, 0, 0], PAPER_SPHERE_HEIGHT,
                             PAPER_SPHERE_RADIUS, active=active)
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    weights = rng.uniform(0.0, 1.0, size=(n, 9)) * draw(st.floats(1.0, 15.0))
    forces = inner_forces(base, weights)
    wrench = base.equality_matrix @ forces.ravel()
    max_force = None
    if with_bounds:
        max_force = float(np.linalg.norm(forces, axis=1).max() * draw(st.floats(1.05, 2.0)))
    problem = AllocationProblem(tie, rot, wrench[:3], wrench[3:], PAPER_SPHERE_HEIGHT,
                                PAPER_SPHERE_RADIUS, max_force=max_force, active=active)
    return problem, forces
