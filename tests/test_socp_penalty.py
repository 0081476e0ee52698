"""The penalty convex-concave passes of ``socp:cone=linearized`` (``allocation.socp_penalty``).

Pins: from a cold start the default (``passes="auto"``) reaches the exact program's optimum
(``sqp``, multi-start) to 1e-4 at the median and 1e-3 at worst; it is never above the
inscribed cone's objective; from starts the inscribed cones cannot carry (a wrench only the
exact set holds, a previous answer turned the wrong way, the pseudo-inverse forces) it
solves every problem ``sqp`` solves; truly infeasible wrenches stay ``infeasible`` (the
relaxed program's certificate, or the penalty's); every answer meets (10) and the ORIGINAL
(12)-(13) to 1e-6; a warm start in a slowly varying sequence takes one pass; a fixed
``passes`` makes exactly that many.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from allocation import AllocationProblem, AllocationStatus, make_allocator
from allocation.cones import inscribed_cones
from allocation.socp import SOCPAllocator
from allocation.socp_penalty import STALL_PASSES
from dynamics.rotations import rotation
from tests.strategies import (
    PAPER_SPHERE_HEIGHT,
    PAPER_SPHERE_RADIUS,
    PAPER_TIE_POINTS,
    feasible_problems,
    inner_forces,
    paper_problem,
    rectangle_tie_points,
)

TOL = 1e-6
LINEARIZED = "socp:cone=linearized"


def _check_original(result):
    viol = result.violations
    assert viol.equality <= TOL, viol
    assert viol.sphere <= TOL, viol
    assert viol.upward <= TOL, viol
    assert viol.bound <= TOL, viol
    assert viol.inactive == 0.0, viol


def _attitude(rng, n):
    """A random attitude that keeps every tie point 2% clear of the sphere."""
    tie = PAPER_TIE_POINTS if n == 4 else rectangle_tie_points(n)
    while True:
        rot = rotation(np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3),
                                 rng.uniform(-np.pi, np.pi)]))
        arms = tie @ rot.T - PAPER_SPHERE_HEIGHT * np.array([0.0, 0.0, 1.0])
        if np.linalg.norm(arms, axis=1).min() > 1.02 * PAPER_SPHERE_RADIUS:
            return tie, rot


def inner_problems(count, seed):
    """Wrenches made by forces inside the inscribed cones (as ``feasible_problems``)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        n = int(rng.choice([4, 4, 8]))
        tie, rot = _attitude(rng, n)
        base = AllocationProblem(tie, rot, [0, 0, 1.0], [0, 0, 0], PAPER_SPHERE_HEIGHT,
                                 PAPER_SPHERE_RADIUS)
        forces = inner_forces(base, rng.uniform(0, 1, size=(n, 9)) * rng.uniform(1, 15))
        wrench = base.equality_matrix @ forces.ravel()
        out.append(AllocationProblem(tie, rot, wrench[:3], wrench[3:], PAPER_SPHERE_HEIGHT,
                                     PAPER_SPHERE_RADIUS))
    return out


def original_problems(count, seed, out_of_service=1):
    """Wrenches made by forces anywhere in the ORIGINAL set (12)-(13), with
    ``out_of_service`` random ropes failed: feasible by construction, and mostly beyond
    what the inscribed cones can carry."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        tie, rot = _attitude(rng, 4)
        active = np.ones(4, dtype=bool)
        active[rng.choice(4, size=out_of_service, replace=False)] = False
        base = AllocationProblem(tie, rot, [0, 0, 1.0], [0, 0, 0], PAPER_SPHERE_HEIGHT,
                                 PAPER_SPHERE_RADIUS, active=active)
        forces = np.zeros((4, 3))
        for i in np.flatnonzero(active):
            while True:
                d = rng.normal(size=3)
                d /= np.linalg.norm(d)
                trial = np.zeros((4, 3))
                trial[i] = d
                if d[2] > 0.05 and base.sphere_miss(trial)[i] < -0.05:
                    break
            forces[i] = rng.uniform(3.0, 15.0) * d
        wrench = base.equality_matrix @ forces.ravel()
        out.append(AllocationProblem(tie, rot, wrench[:3], wrench[3:], PAPER_SPHERE_HEIGHT,
                                     PAPER_SPHERE_RADIUS, active=active))
    return out


def sqp_best(problem, *seeds):
    """The exact program's best objective over a cold start and each seed (multi-start)."""
    values = []
    for seed in (None, *seeds):
        alloc = make_allocator("sqp")
        if seed is not None:
            alloc.seed(seed)
        result = alloc.solve(problem)
        if result.found and result.violations.within(1e-6, 1e-6):
            values.append(result.objective)
    return min(values) if values else None


# -- reaching the exact optimum -----------------------------------------------------------
def test_a_cold_start_reaches_the_exact_optimum():
    problems = inner_problems(24, seed=5) + original_problems(12, seed=6, out_of_service=0)
    alloc = SOCPAllocator(cone="linearized")
    ratios = []
    for problem in problems:
        alloc.reset()
        result = alloc.solve(problem)
        assert result.status is AllocationStatus.OPTIMAL, result.message
        _check_original(result)
        best = sqp_best(problem, result.forces)
        assert best is not None
        ratios.append(result.objective / best)
    ratios = np.array(ratios)
    assert np.median(ratios) <= 1.0001, ratios
    assert ratios.max() <= 1.001, ratios
    assert ratios.min() >= 1.0 - 1e-4, ratios  # an inner approximation (sqp stops at ~1e-5)


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(feasible_problems(n_choices=(4, 8), with_bounds=True, with_inactive=True))
def test_never_above_the_inscribed_cone(case):
    problem, _ = case
    inscribed = SOCPAllocator(cone="inscribed").solve(problem)
    result = SOCPAllocator(cone="linearized").solve(problem)
    assert result.status is AllocationStatus.OPTIMAL, result.message
    _check_original(result)
    assert result.objective <= inscribed.objective * (1 + 1e-7) + 1e-9


# -- starts the inscribed cones cannot carry ---------------------------------------------
@pytest.mark.parametrize("start", ["cold", "pinv", "turned"])
def test_every_problem_sqp_solves_is_solved_from_any_start(start):
    problems = original_problems(14, seed=8) + original_problems(6, seed=9, out_of_service=0)
    refused = solved = 0
    for problem in problems:
        exact = make_allocator("sqp").solve(problem)
        if not exact.found:
            continue
        solved += 1
        refused += not SOCPAllocator(cone="inscribed").solve(problem).found
        alloc = SOCPAllocator(cone="linearized")
        if start == "pinv":  # breaks (12): forces straight along the least-squares wrench
            alloc.warm_start(make_allocator("pinv").solve(problem).forces)
        elif start == "turned":  # a previous answer turned half a turn around each a_i
            axes = inscribed_cones(problem).axes
            unit = problem.axes / problem.axis_norms[:, None]
            along = np.einsum("ij,ij->i", axes, unit)[:, None] * unit
            alloc.warm_start(10.0 * (2 * along - axes))
        result = alloc.solve(problem)
        assert result.status is AllocationStatus.OPTIMAL, result.message
        _check_original(result)
        if start != "turned":  # from far away, a local optimum of its own may be reached
            assert result.objective <= exact.objective * (1 + 1e-3)
    assert solved >= 15
    assert refused >= 5  # the test reaches wrenches beyond the inscribed cones


def test_the_torque_the_inner_cones_refuse_is_carried():
    problem = paper_problem(torque=(0.0, 0.0, 60.0), max_force=12.0)
    assert not SOCPAllocator(cone="inscribed").solve(problem).found
    result = make_allocator(LINEARIZED).solve(problem)
    assert result.status is AllocationStatus.OPTIMAL, result.message
    _check_original(result)
    exact = make_allocator("sqp").solve(problem)
    assert result.objective <= exact.objective * (1 + 1e-4)


# -- infeasible wrenches -------------------------------------------------------------------
ONE_ROPE = dict(active=np.array([True, False, False, False]))


def _one_rope_problem():
    """Rope 1 alone must pull straight up through the sphere: (10) fixes its force, which
    breaks (12); (10), (13) and the bounds alone are satisfiable."""
    base = paper_problem(**ONE_ROPE)
    force = np.array([0.0, 0.0, 20.0])
    torque = np.cross(base.arms[0], force)
    return paper_problem(force=force, torque=torque, **ONE_ROPE)


INFEASIBLE = {
    "downward force": (lambda: paper_problem(force=(0.0, 0.0, -5.0)), "downward"),
    "torque beyond the bounds": (lambda: paper_problem(torque=(0.0, 0.0, 200.0),
                                                       max_force=12.0), "PrimalInfeasible"),
    "one rope through the sphere": (_one_rope_problem, "penalty certificate"),
}


@pytest.mark.parametrize("backend", ["clarabel", "cvxpy"])
@pytest.mark.parametrize("case", sorted(INFEASIBLE))
def test_truly_infeasible_wrenches_stay_infeasible(backend, case):
    make, reason = INFEASIBLE[case]
    problem = make()
    result = SOCPAllocator(cone="linearized", backend=backend).solve(problem)
    assert result.status is AllocationStatus.INFEASIBLE, result.message
    assert reason in result.message
    assert np.all(np.isfinite(result.forces))
    # consistent with the exact program
    assert not make_allocator("sqp").solve(problem).found


def test_the_penalty_certificate_needs_the_slacks_at_the_cap():
    problem = _one_rope_problem()
    alloc = SOCPAllocator(cone="linearized", penalty=1.0, penalty_cap=4.0, penalty_growth=2.0)
    result = alloc.solve(problem)
    assert result.status is AllocationStatus.INFEASIBLE
    assert "the last at the penalty cap 4" in result.message
    # the inscribed axes, then the least-squares forces: each until its slacks stall
    assert alloc.last_passes >= 2 * (STALL_PASSES + 1)
    short = SOCPAllocator(cone="linearized", passes=2).solve(problem)
    assert short.status is AllocationStatus.FAILED  # two passes prove nothing
    assert "slacks are still" in short.message


# -- passes ------------------------------------------------------------------------------
def _sequence(count, tie_break=0.01):
    """A slowly varying sequence: the load turning and tilting, the wrench drifting (with
    the scenario's tie-break, so that the optimum itself moves slowly). With 150 samples
    the load turns by about 3 mrad a sample, as in the 50 Hz loop on the paper's helix."""
    t = np.linspace(0.0, 4.0, count)
    return [paper_problem(force=(0.5 * np.sin(s), 0.4 * np.cos(s), 29.43 + 0.3 * np.sin(2 * s)),
                          torque=(0.2 * np.sin(s), -0.1, 0.05 * np.cos(s)),
                          eta=(0.05 * np.sin(s), 0.05 * np.cos(s), 0.1 * s),
                          tie_break=tie_break) for s in t]


def test_a_warm_start_in_a_slowly_varying_sequence_takes_one_pass():
    alloc = SOCPAllocator(cone="linearized")
    exact = make_allocator("sqp")
    passes, gaps = [], []
    for k, problem in enumerate(_sequence(150)):
        result = alloc.solve(problem)
        assert result.status is AllocationStatus.OPTIMAL, result.message
        _check_original(result)
        if k:
            passes.append(alloc.last_passes)
            gaps.append(result.objective / exact.solve(problem).objective - 1.0)
        else:
            exact.solve(problem)
    assert np.mean(np.array(passes) == 1) >= 0.9, passes
    assert max(gaps) <= 1e-4, max(gaps)


def test_a_fixed_pass_count_makes_exactly_that_many_passes():
    problem = paper_problem(torque=(0.5, -0.3, 0.2), eta=(0.1, -0.05, 0.3))
    for passes in (1, 2, 5):
        alloc = SOCPAllocator(cone="linearized", passes=passes)
        result = alloc.solve(problem)
        assert result.status is AllocationStatus.OPTIMAL
        assert alloc.last_passes == passes
        assert f"{passes} passes" in result.message
    auto = SOCPAllocator(cone="linearized")
    result = auto.solve(problem)
    assert "converged after" in result.message
    assert 1 <= auto.last_passes <= auto.config.max_passes


def test_the_stopping_rule_trades_passes_for_accuracy():
    problems = inner_problems(10, seed=12)
    loose = SOCPAllocator(cone="linearized", decrease=1e-2)
    tight = SOCPAllocator(cone="linearized", decrease=1e-7)
    counts, gains = [], []
    for problem in problems:
        loose.reset()
        tight.reset()
        a, b = loose.solve(problem), tight.solve(problem)
        counts.append((loose.last_passes, tight.last_passes))
        gains.append(a.objective - b.objective)
    counts = np.array(counts)
    assert np.all(counts[:, 0] <= counts[:, 1]) and counts[:, 0].sum() < counts[:, 1].sum()
    assert min(gains) >= -1e-6
