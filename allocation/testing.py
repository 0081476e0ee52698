"""The property checks every built-in allocator passes, for any allocator class: one call.

    from allocation.testing import check_allocator
    check_allocator(MyAllocator)                 # or a spec: check_allocator("smooth:weight=1")

runs every check of ``CHECKS`` on fixed, seeded problems (no hypothesis needed) and raises
``AllocatorCheckError`` (an ``AssertionError``) naming the first check and case that fails;
it returns the names of the checks that ran. Each check is also a function of its own
(``check_equality(factory)``, ...), to parametrise a test suite over ``CHECKS``.

- ``equality``: on wrenches made feasible by construction (forces inside a cone narrower
  than each rope's inscribed one), the answer is ``optimal`` and meets (10) to
  ``equality_tolerance`` (N, N m, relative to the largest wrench component, at least 1);
- ``cones``: those answers meet the ORIGINAL (12) and (13) to ``constraint_tolerance``
  (skipped for ``constraint_set == "equality"``, which promises (10) only);
- ``bounds``: with ``max_force``, ``|F_i| <= max_force`` to ``constraint_tolerance`` (same
  exception);
- ``active_mask``: ropes out of service carry exactly zero, and the others meet (10);
- ``infeasible``: a net downward force is ``infeasible``, and (unless ``"equality"``) so is
  a yaw torque beyond what the bounded ropes can give, which the cheap certificate does not
  see;
- ``finite_forces``: forces are finite for every status, ill-posed problems included, and
  ``solve_time`` is positive;
- ``carrier_cone``: with a carrier cone (``AllocationProblem.carrier_tilt``) that a plain
  answer breaks, the answer is ``infeasible`` or lies inside it to ``constraint_tolerance``;
  with a wide one, it is found and inside (skipped for ``"equality"``);
- ``warm_start``: held at one problem, repeated calls (each warm-started from the last)
  stay found, and their objective never rises by more than ``constraint_tolerance``
  relative; after a size change (4 ropes to 6) the allocator still answers;
- ``reproducible``: the same sequence through a ``reset()`` allocator, a new one, and the
  new one again after ``reset()`` gives bit-identical forces.

``factory`` is an ``Allocator`` subclass (constructed without arguments), a spec string for
``make_allocator``, or any callable returning a new allocator.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from .base import Allocator, make_allocator
from .cones import inscribed_cones
from .problem import AllocationProblem
from .result import Allocation, AllocationStatus

PAPER_TIE_POINTS = np.array([[2.0, 1.0, 0.2], [2.0, -1.0, 0.2], [-2.0, -1.0, 0.2],
                             [-2.0, 1.0, 0.2]])
"""m, the paper's four tie points (Section 7)."""
SPHERE_HEIGHT, SPHERE_RADIUS = 4.0, 3.5
"""m, the paper's constraint sphere."""
LOAD_WEIGHT = 3.0 * 9.81
"""N, the paper's 3 kg load."""


class AllocatorCheckError(AssertionError):
    """A check of ``allocation.testing`` that an allocator fails: ``check``, ``case`` and
    what was seen."""

    def __init__(self, check: str, case: str, detail: str):
        self.check, self.case, self.detail = check, case, detail
        super().__init__(f"{check} [{case}]: {detail}")


Factory = type | str | Callable[[], Allocator]


def allocator_factory(factory: Factory) -> Callable[[], Allocator]:
    """A zero-argument callable making a new allocator from ``factory`` (module docstring)."""
    if isinstance(factory, str):
        return lambda: make_allocator(factory)
    if callable(factory):
        return factory  # a class or a function
    raise TypeError(f"factory must be an Allocator class, a spec or a callable, not {factory!r}")


def rectangle_tie_points(n: int, length: float = 4.0, width: float = 2.0,
                         height: float = 0.2) -> np.ndarray:
    """``n`` (even) tie points ``(n, 3)`` on the long sides of a ``length x width``
    rectangle, evenly spaced, ``height`` above the centre of mass."""
    half = n // 2
    xs = np.linspace(length / 2, -length / 2, half)
    top = np.column_stack([xs, np.full(half, width / 2), np.full(half, height)])
    bottom = np.column_stack([xs[::-1], np.full(half, -width / 2), np.full(half, height)])
    return np.vstack([top, bottom])


def paper_problem(force: Iterable[float] = (0.0, 0.0, LOAD_WEIGHT),
                  torque: Iterable[float] = (0.0, 0.0, 0.0), rotation: np.ndarray | None = None,
                  tie_points: np.ndarray | None = None, **kwargs: Any) -> AllocationProblem:
    """The paper's geometry with the wrench ``force``, ``torque`` ``(3,)`` at ``rotation``
    ``(3, 3)`` (level by default); ``kwargs`` go to ``AllocationProblem``."""
    tie = PAPER_TIE_POINTS if tie_points is None else tie_points
    rot = np.eye(3) if rotation is None else rotation
    return AllocationProblem(tie, rot, list(force), list(torque), SPHERE_HEIGHT, SPHERE_RADIUS,
                             **kwargs)


def _rotation(rng: np.random.Generator, tilt: float) -> np.ndarray:
    """A rotation by a random yaw, then roll and pitch within ``tilt`` rad."""
    phi, theta = rng.uniform(-tilt, tilt, 2)
    psi = rng.uniform(-np.pi, np.pi)
    c, s = np.cos, np.sin
    rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    return rz @ ry @ rx


def feasible_problem(rng: np.random.Generator, n: int = 4, bounded: bool = False,
                     inactive: bool = False, tilt: float = 0.25,
                     shrink: float = 0.8) -> AllocationProblem:
    """A problem whose wrench is made by forces strictly inside every allocator's set: each
    rope's force lies in a cone ``shrink`` times as wide as its inscribed cone (a random
    mix of its axis and 8 rays on it). ``bounded``: ``max_force`` 1.05-2 times the largest of
    those forces; ``inactive``: one random rope out of service."""
    tie = PAPER_TIE_POINTS if n == 4 else rectangle_tie_points(n)
    while True:
        rot = _rotation(rng, tilt)
        arms = tie @ rot.T - SPHERE_HEIGHT * np.array([0.0, 0.0, 1.0])
        if np.linalg.norm(arms, axis=1).min() > SPHERE_RADIUS * 1.02:
            break
    active = None
    if inactive:
        active = np.ones(n, dtype=bool)
        active[rng.integers(n)] = False
    base = paper_problem((0.0, 0.0, 1.0), rotation=rot, tie_points=tie, active=active)
    cones = inscribed_cones(base)
    gamma = cones.half_angles * shrink
    axes = cones.axes
    helper = np.where(np.abs(axes[:, :1]) < 0.9, np.array([[1.0, 0, 0]]),
                      np.array([[0, 1.0, 0]]))
    u = np.cross(axes, helper)
    u /= np.linalg.norm(u, axis=1)[:, None]
    v = np.cross(axes, u)
    angles = np.linspace(0.0, 2 * np.pi, 8, endpoint=False)
    rays = (np.cos(gamma)[:, None, None] * axes[:, None, :]
            + np.sin(gamma)[:, None, None] * (np.cos(angles)[None, :, None] * u[:, None, :]
                                              + np.sin(angles)[None, :, None] * v[:, None, :]))
    dirs = np.concatenate([axes[:, None, :], rays], axis=1)  # (n, 9, 3)
    weights = rng.uniform(0.0, 1.0, (n, 9)) * rng.uniform(1.0, 12.0)
    forces = np.einsum("ik,ikj->ij", weights, dirs) * base.mask[:, None]
    wrench = base.equality_matrix @ forces.ravel()
    max_force = None
    if bounded:
        max_force = float(np.linalg.norm(forces, axis=1).max() * rng.uniform(1.05, 2.0))
    return paper_problem(wrench[:3], wrench[3:], rotation=rot, tie_points=tie,
                         max_force=max_force, active=active)


def _cases(seed: int, count: int, **kwargs: Any) -> list[AllocationProblem]:
    rng = np.random.default_rng(seed)
    return [feasible_problem(rng, n=(4, 8)[k % 2], **kwargs) for k in range(count)]


def _sequence(count: int = 8) -> list[AllocationProblem]:
    """A slowly varying sequence (the load turning and tilting, the wrench drifting)."""
    out = []
    for s in np.linspace(0.0, 2.0, count):
        c, si = np.cos(0.1 * s), np.sin(0.1 * s)
        rot = np.array([[c, -si, 0.0], [si, c, 0.0], [0.0, 0.0, 1.0]])
        out.append(paper_problem((0.5 * np.sin(s), 0.4 * np.cos(s), LOAD_WEIGHT),
                                 (0.2 * np.sin(s), -0.1, 0.05 * np.cos(s)), rotation=rot))
    return out


def _limit(problem: AllocationProblem, tolerance: float) -> float:
    return tolerance * max(1.0, float(np.abs(problem.wrench).max()))


def _solve(make: Callable[[], Allocator], problem: AllocationProblem,
           allocator: Allocator | None = None) -> Allocation:
    return (allocator or make()).solve(problem)


def _promises_cones(make: Callable[[], Allocator]) -> bool:
    return make().constraint_set != "equality"


# -- the checks ----------------------------------------------------------------------------
def check_equality(factory: Factory, equality_tolerance: float = 1e-6, count: int = 8,
                   **_: Any) -> None:
    """``optimal`` answers meeting (10) on wrenches feasible by construction."""
    make = allocator_factory(factory)
    for k, problem in enumerate(_cases(11, count)):
        result = _solve(make, problem)
        if result.status is not AllocationStatus.OPTIMAL:
            raise AllocatorCheckError("equality", f"problem {k}, n={problem.n}",
                                      f"status {result.status}: {result.message}")
        miss = result.violations.equality
        if miss > _limit(problem, equality_tolerance):
            raise AllocatorCheckError("equality", f"problem {k}, n={problem.n}",
                                      f"(10) missed by {miss:.3g}")


def check_cones(factory: Factory, constraint_tolerance: float = 1e-5, count: int = 8,
                **_: Any) -> None:
    """Answers meeting the original (12) and (13) (unless ``constraint_set`` is
    ``"equality"``)."""
    make = allocator_factory(factory)
    if not _promises_cones(make):
        return
    for k, problem in enumerate(_cases(12, count)):
        result = _solve(make, problem)
        v = result.violations
        if not result.found or max(v.sphere, v.upward) > _limit(problem, constraint_tolerance):
            raise AllocatorCheckError("cones", f"problem {k}, n={problem.n}",
                                      f"status {result.status}, (12) {v.sphere:.3g}, (13) "
                                      f"{v.upward:.3g}")


def check_bounds(factory: Factory, constraint_tolerance: float = 1e-5, count: int = 8,
                 **_: Any) -> None:
    """Answers within ``max_force`` (unless ``constraint_set`` is ``"equality"``)."""
    make = allocator_factory(factory)
    if not _promises_cones(make):
        return
    for k, problem in enumerate(_cases(13, count, bounded=True)):
        result = _solve(make, problem)
        over = result.violations.bound
        if not result.found or over > _limit(problem, constraint_tolerance):
            raise AllocatorCheckError("bounds", f"problem {k}, n={problem.n}",
                                      f"status {result.status}, bound exceeded by {over:.3g}")


def check_active_mask(factory: Factory, equality_tolerance: float = 1e-6, count: int = 8,
                      **_: Any) -> None:
    """Ropes out of service carry exactly zero; the others still meet (10)."""
    make = allocator_factory(factory)
    for k, problem in enumerate(_cases(14, count, inactive=True)):
        result = _solve(make, problem)
        off = result.forces[~problem.mask]
        if not result.found or np.any(off != 0.0):
            raise AllocatorCheckError("active_mask", f"problem {k}, n={problem.n}",
                                      f"status {result.status}, inactive ropes carry "
                                      f"{np.abs(off).max(initial=0.0):.3g} N")
        if result.violations.equality > _limit(problem, equality_tolerance):
            raise AllocatorCheckError("active_mask", f"problem {k}, n={problem.n}",
                                      f"(10) missed by {result.violations.equality:.3g}")


def check_infeasible(factory: Factory, **_: Any) -> None:
    """A net downward force, and a yaw torque beyond the bounds, are ``infeasible``."""
    make = allocator_factory(factory)
    cases = {"downward force": paper_problem((0.0, 0.0, -5.0))}
    if _promises_cones(make):
        # 4 x 2.24 m x 12 N = 107 N m at most: 200 N m is infeasible, and only a solver sees it
        cases["yaw torque beyond the bounds"] = paper_problem(torque=(0.0, 0.0, 200.0),
                                                              max_force=12.0)
    for case, problem in cases.items():
        result = _solve(make, problem)
        if result.status is not AllocationStatus.INFEASIBLE:
            raise AllocatorCheckError("infeasible", case,
                                      f"status {result.status}: {result.message}")


def check_finite_forces(factory: Factory, **_: Any) -> None:
    """Finite forces and a positive ``solve_time`` whatever the status."""
    make = allocator_factory(factory)
    # pitched by 1.4 rad: the tie point (-2, 1, 0.2) comes within 2.3 m of the sphere's centre
    tilted = np.array([[np.cos(1.4), 0.0, np.sin(1.4)], [0.0, 1.0, 0.0],
                       [-np.sin(1.4), 0.0, np.cos(1.4)]])
    cases = {
        "feasible": paper_problem(),
        "downward force": paper_problem((0.0, 0.0, -5.0)),
        "torque beyond the bounds": paper_problem(torque=(0.0, 0.0, 200.0), max_force=12.0),
        "no rope in service": paper_problem(active=np.zeros(4, dtype=bool)),
        # a rotation in a loop that brings a tie point inside the sphere (the ``defect``)
        "ill-posed (tie point inside the sphere)": paper_problem().updated(
            tilted, np.array([0.0, 0.0, LOAD_WEIGHT]), np.zeros(3)),
        "huge wrench": paper_problem((1e9, 0.0, 1e9)),
    }
    allocator = make()
    allocator.solve(paper_problem())  # with a warm start to fall back on
    for case, problem in cases.items():
        for fresh in (True, False):
            result = _solve(make, problem, None if fresh else allocator)
            if result.forces.shape != (problem.n, 3) or not np.all(np.isfinite(result.forces)):
                raise AllocatorCheckError("finite_forces", case,
                                          f"forces {result.forces!r} (status {result.status})")
            if not result.solve_time > 0.0:
                raise AllocatorCheckError("finite_forces", case,
                                          f"solve_time {result.solve_time!r}")


def check_carrier_cone(factory: Factory, constraint_tolerance: float = 1e-5, **_: Any) -> None:
    """Answers inside the carrier cone when the problem has one (unless ``"equality"``)."""
    make = allocator_factory(factory)
    if not _promises_cones(make):
        return
    wrench = ((3.0, 1.0, LOAD_WEIGHT), (0.1, -0.1, 0.05))
    # the plain answers of every built-in allocator tilt a carrier by 0.14-0.16 rad here
    for tilt, must_find in ((0.12, False), (0.6, True)):
        problem = paper_problem(*wrench, carrier_tilt=tilt, carrier_lift=2.0 * 9.81)
        result = _solve(make, problem)
        case = f"carrier_tilt={tilt}"
        if must_find and not result.found or not (
                result.found or result.status is AllocationStatus.INFEASIBLE):
            raise AllocatorCheckError("carrier_cone", case,
                                      f"status {result.status}: {result.message}")
        miss = float(problem.carrier_miss(result.forces).max())
        if result.found and miss > _limit(problem, constraint_tolerance):
            raise AllocatorCheckError("carrier_cone", case,
                                      f"a force lies {miss:.3g} N outside the carrier cone")


def check_warm_start(factory: Factory, constraint_tolerance: float = 1e-5, repeats: int = 4,
                     **_: Any) -> None:
    """Held at one problem, repeated warm calls stay found and never raise the objective;
    a size change is answered."""
    make = allocator_factory(factory)
    allocator = make()
    for k, problem in enumerate(_cases(15, 3)):
        values = []
        for _ in range(repeats):
            result = allocator.solve(problem)
            if not result.found:
                raise AllocatorCheckError("warm_start", f"problem {k}, n={problem.n}",
                                          f"status {result.status}: {result.message}")
            values.append(result.objective)
        worst = max(b - a for a, b in zip(values, values[1:], strict=False))
        if worst > constraint_tolerance * max(1.0, values[0]):
            raise AllocatorCheckError("warm_start", f"problem {k}, n={problem.n}",
                                      f"the objective rose by {worst:.3g} N between repeats "
                                      f"({values})")
    six = feasible_problem(np.random.default_rng(16), n=6)
    for problem in (paper_problem(), six, paper_problem()):
        result = allocator.solve(problem)
        if not result.found:
            raise AllocatorCheckError("warm_start", f"size change to n={problem.n}",
                                      f"status {result.status}: {result.message}")


def check_reproducible(factory: Factory, **_: Any) -> None:
    """``reset()`` makes an allocator answer bit for bit as a new one, repeatedly."""
    make = allocator_factory(factory)
    sequence = _sequence()
    used = make()
    for problem in _cases(17, 2):
        used.solve(problem)  # workspaces and a warm start from other problems
    used.reset()
    runs = {"reset": [used.solve(p).forces for p in sequence]}
    fresh = make()
    runs["new"] = [fresh.solve(p).forces for p in sequence]
    fresh.reset()
    runs["new, reset"] = [fresh.solve(p).forces for p in sequence]
    first = runs["new"]
    for name, forces in runs.items():
        for k, (a, b) in enumerate(zip(first, forces, strict=True)):
            if not np.array_equal(a, b):
                raise AllocatorCheckError("reproducible", f"sample {k}, {name} vs new",
                                          f"forces differ by {np.abs(a - b).max():.3g} N")


CHECKS: dict[str, Callable[..., None]] = {
    "equality": check_equality,
    "cones": check_cones,
    "bounds": check_bounds,
    "active_mask": check_active_mask,
    "infeasible": check_infeasible,
    "finite_forces": check_finite_forces,
    "carrier_cone": check_carrier_cone,
    "warm_start": check_warm_start,
    "reproducible": check_reproducible,
}
"""Every check by name, in the order ``check_allocator`` runs them."""


def check_allocator(factory: Factory, equality_tolerance: float = 1e-6,
                    constraint_tolerance: float = 1e-5,
                    checks: Iterable[str] | None = None) -> list[str]:
    """Run ``checks`` (default every one of ``CHECKS``) on ``factory``'s allocators.

    Parameters
    ----------
    factory : Allocator subclass, spec string or callable
        What makes a new allocator (module docstring).
    equality_tolerance : float
        (10)'s residual allowed, relative to the largest wrench component (at least 1).
    constraint_tolerance : float
        (12), (13) and the bounds' violation allowed, same scale.
    checks : iterable of str or None
        Names from ``CHECKS``.

    Returns
    -------
    list of str
        The checks that ran (all passed).

    Raises
    ------
    AllocatorCheckError
        At the first failing check, naming it and its case.
    KeyError
        For a name not in ``CHECKS``.
    """
    names = list(CHECKS if checks is None else checks)
    for name in names:
        CHECKS[name](factory, equality_tolerance=equality_tolerance,
                     constraint_tolerance=constraint_tolerance)
    return names
