"""The "socp" allocator: convex inner approximations of (12) solved by Clarabel, two backends.

Pins: answers satisfy (10), their own cone AND the original (12)-(13) (inner
approximations), bounds and the inactive mask; the inscribed optimum beats any forces
inside the inscribed cone; the two backends agree; convex-concave passes never raise the
objective; infeasible wrenches are reported; bad options raise; the Clarabel workspace is
built once per size.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from allocation import AllocationError, AllocationProblem, AllocationStatus, make_allocator
from allocation.cones import inscribed_cones
from allocation.socp import SOCPAllocator
from allocation.socp_data import (
    Linearization,
    inscribed_rows,
    linearized_rows,
    repair_points,
)
from tests.strategies import (
    LOAD_WEIGHT,
    feasible_problems,
    paper_problem,
    rectangle_tie_points,
)

TOL = 1e-6
SETTINGS = settings(max_examples=30, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
PROBLEMS = feasible_problems(n_choices=(4, 8), with_bounds=True, with_inactive=True)
CONES = ("inscribed", "linearized")
BACKENDS = ("clarabel", "cvxpy")


@pytest.fixture(scope="module")
def cvxpy_allocators():
    """One cvxpy-backed allocator per cone, shared so that each size compiles once."""
    return {cone: SOCPAllocator(cone=cone, backend="cvxpy") for cone in CONES}


def _check_original(problem, result):
    viol = result.violations
    assert viol.equality <= TOL, viol
    assert viol.sphere <= TOL, viol  # (12), though the allocator only saw an inner set
    assert viol.upward <= TOL, viol  # (13)
    assert viol.bound <= TOL, viol
    assert np.all(result.forces[~problem.mask] == 0.0)  # exactly, not approximately
    assert np.all(np.isfinite(result.forces))


def _linearized_gap_ok(problem, lin: Linearization, forces) -> bool:
    """NOTES section 3: (a.F)^2 <= c (2 F_p.F - |F_p|^2), relative tolerance."""
    gap = lin.gap(problem, forces)[lin.linearized & problem.mask]
    mags = np.linalg.norm(forces, axis=1)[lin.linearized & problem.mask]
    scale = problem.cone_slack[lin.linearized & problem.mask] * np.maximum(1.0, mags) ** 2
    return bool(np.all(gap >= -TOL * scale))


# -- answers lie in every constraint set ------------------------------------------------
@SETTINGS
@given(PROBLEMS)
def test_inscribed_answer_satisfies_its_cone_and_the_original_constraints(case):
    problem, _ = case
    result = SOCPAllocator(cone="inscribed").solve(problem)
    assert result.status is AllocationStatus.OPTIMAL, result.message
    _check_original(problem, result)
    inside = inscribed_cones(problem).contains(result.forces, tol=TOL)
    assert np.all(inside[problem.mask])


@SETTINGS
@given(PROBLEMS)
def test_linearized_answer_satisfies_its_linearisation_and_the_original_constraints(case):
    problem, _ = case
    alloc = SOCPAllocator(cone="linearized")
    alloc.solve(problem)  # cold start: the inscribed program
    for _ in range(2):  # then linearised at the last answer
        result = alloc.solve(problem)
        assert result.status is AllocationStatus.OPTIMAL, result.message
        _check_original(problem, result)
        lin = alloc.last_linearization
        assert lin is not None
        assert _linearized_gap_ok(problem, lin, result.forces)


@SETTINGS
@given(PROBLEMS)
def test_inscribed_objective_is_no_worse_than_known_forces_inside_the_cone(case):
    problem, known = case
    result = SOCPAllocator(cone="inscribed").solve(problem)
    assert result.objective <= problem.objective(known) + TOL * max(1.0, result.objective)


@SETTINGS
@given(PROBLEMS)
def test_repeated_linearized_solves_never_raise_the_objective(case):
    problem, _ = case
    inscribed = SOCPAllocator(cone="inscribed").solve(problem).objective
    alloc = SOCPAllocator(cone="linearized")
    objectives = [alloc.solve(problem).objective for _ in range(4)]
    slack = 1e-8 * inscribed + 1e-9
    assert np.all(np.diff(objectives) <= slack), objectives
    assert max(objectives) <= inscribed + slack


def test_linearized_passes_approach_the_exact_optimum_below_the_inscribed_one():
    # a tilted load: the inscribed cone is strictly conservative there
    problem = paper_problem(torque=(0.5, -0.3, 0.2), eta=(0.1, -0.05, 0.3))
    inscribed = SOCPAllocator(cone="inscribed").solve(problem).objective
    alloc = SOCPAllocator(cone="linearized", passes=5)
    alloc.solve(problem)
    result = alloc.solve(problem)
    assert result.objective < inscribed * (1 - 1e-4)
    _check_original(problem, result)


def test_passes_re_linearise_at_the_last_answer():
    problem = paper_problem(torque=(0.5, -0.3, 0.2), eta=(0.1, -0.05, 0.3))
    three = SOCPAllocator(cone="linearized", passes=3).solve(problem)
    single = SOCPAllocator(cone="linearized")
    for _ in range(3):
        last = single.solve(problem)
    assert three.iterations > last.iterations
    np.testing.assert_allclose(three.forces, last.forces, atol=1e-9)


# -- the two backends -------------------------------------------------------------------
@settings(max_examples=15, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(PROBLEMS, st.sampled_from(CONES))
def test_clarabel_and_cvxpy_backends_agree(cvxpy_allocators, case, cone):
    problem, _ = case
    fast = SOCPAllocator(cone=cone)
    slow = cvxpy_allocators[cone]
    if cone == "linearized":  # the same linearisation point for both
        point = SOCPAllocator(cone="inscribed").solve(problem).forces
        fast.warm_start(point)
        slow.warm_start(point)
    a, b = fast.solve(problem), slow.solve(problem)
    assert a.status is b.status is AllocationStatus.OPTIMAL, (a.message, b.message)
    np.testing.assert_allclose(a.forces, b.forces, atol=TOL, rtol=0)
    assert a.objective == pytest.approx(b.objective, rel=1e-9, abs=1e-9)
    assert a.allocator != b.allocator


def test_clarabel_backend_builds_its_solver_once_per_size():
    alloc = SOCPAllocator(cone="linearized", passes=2)
    for k in range(6):
        tilt = 0.02 * k
        result = alloc.solve(paper_problem(force=(0.3 * k, 0.0, LOAD_WEIGHT), eta=(tilt, 0, 0)))
        assert result.found
    assert alloc.backend.setups == 1
    bounded = paper_problem(max_force=20.0, active=np.array([True, True, True, False]))
    assert alloc.solve(bounded).found  # bounds and the mask change numbers, not structure
    assert alloc.backend.setups == 1
    six = AllocationProblem(rectangle_tie_points(6), np.eye(3), [0, 0, LOAD_WEIGHT], [0, 0, 0],
                            4.0, 3.5)
    assert alloc.solve(six).found
    assert alloc.backend.setups == 2
    alloc.reset()
    alloc.solve(six)
    assert alloc.backend.setups == 3


def test_cvxpy_backend_compiles_one_dpp_problem_per_size():
    alloc = SOCPAllocator(cone="inscribed", backend="cvxpy")
    for k in range(3):
        assert alloc.solve(paper_problem(eta=(0.05 * k, 0, 0))).found
    assert alloc.backend.builds == 1
    assert alloc.backend.problem.is_dpp()


# -- infeasible and failing -------------------------------------------------------------
INFEASIBLE = {
    "downward force": dict(force=(0.0, 0.0, -5.0)),
    "torque beyond the bounds": dict(torque=(0.0, 0.0, 500.0), max_force=15.0),
}


@pytest.mark.parametrize("cone", CONES)
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("case", sorted(INFEASIBLE))
def test_infeasible_wrenches_are_reported_infeasible(cvxpy_allocators, cone, backend, case):
    alloc = SOCPAllocator(cone=cone) if backend == "clarabel" else cvxpy_allocators[cone]
    alloc.reset()
    result = alloc.solve(paper_problem(**INFEASIBLE[case]))
    assert result.status is AllocationStatus.INFEASIBLE, result.message
    assert np.all(np.isfinite(result.forces))


def test_torque_beyond_the_bounds_is_proved_by_the_solver_not_the_certificate():
    problem = paper_problem(**INFEASIBLE["torque beyond the bounds"])
    assert problem.infeasibility_certificate() is None
    result = SOCPAllocator().solve(problem)
    assert "PrimalInfeasible" in result.message


def test_infeasible_linearisation_falls_back_to_the_inscribed_cone():
    problem = paper_problem(max_force=12.0)
    alloc = SOCPAllocator(cone="linearized")
    # a tiny linearisation point confines each rope to a thin slab: no room for 29 N
    alloc.warm_start(0.01 * inscribed_cones(problem).axes)
    result = alloc.solve(problem)
    assert result.status is AllocationStatus.OPTIMAL
    assert "fell back to the inscribed cone" in result.message
    assert alloc.last_linearization is None
    assert np.all(inscribed_cones(problem).contains(result.forces, tol=TOL))
    _check_original(problem, result)


@pytest.mark.parametrize("backend", BACKENDS)
def test_an_iteration_limit_fails_with_the_solver_status_and_finite_forces(backend):
    alloc = SOCPAllocator(backend=backend, max_iterations=1)
    result = alloc.solve(paper_problem(torque=(0.4, 0.2, 0.1), eta=(0.1, 0.1, 0.0)))
    assert result.status is AllocationStatus.FAILED
    assert "MaxIterations" in result.message
    assert np.array_equal(result.forces, np.zeros((4, 3)))  # nothing better to fly on


@pytest.mark.parametrize("cone", CONES)
def test_forces_are_never_nan(cone):
    alloc = SOCPAllocator(cone=cone)
    problems = [paper_problem(), paper_problem(force=(0, 0, -1.0)),
                paper_problem(torque=(0, 0, 1e4), max_force=10.0),
                paper_problem(force=(1e4, 0, 1e-3)), paper_problem(force=(0, 0, 0)),
                paper_problem(active=np.zeros(4, dtype=bool), force=(0, 0, 0))]
    for problem in problems:
        result = alloc.solve(problem)
        assert np.all(np.isfinite(result.forces)), result.message
        assert np.isfinite(result.objective)


def test_zero_wrench_gives_zero_forces():
    result = SOCPAllocator(cone="linearized").solve(paper_problem(force=(0, 0, 0)))
    assert result.status is AllocationStatus.OPTIMAL
    assert np.abs(result.forces).max() < 1e-6


# -- the cone rows shared by the backends -----------------------------------------------
def test_inscribed_rows_describe_the_inscribed_cones():
    rng = np.random.default_rng(7)
    problem = paper_problem(eta=(0.2, -0.1, 0.7))
    cones = inscribed_cones(problem)
    rows = inscribed_rows(cones)
    forces = rng.normal(size=(4, 3)) * 10
    forces[:, 2] = np.abs(forces[:, 2])
    mags = np.linalg.norm(forces, axis=1)
    margin = np.einsum("ij,ij->i", cones.axes, forces) - mags * np.cos(cones.half_angles)
    clear = np.abs(margin) > 1e-9
    assert np.array_equal((rows.slack(forces) >= 0)[clear], (margin >= 0)[clear])
    assert np.all(rows.slack(5.0 * cones.axes) > 0)


def test_linearized_rows_describe_the_notes_inequality():
    rng = np.random.default_rng(11)
    problem = paper_problem(eta=(0.1, 0.2, -0.4))
    point = SOCPAllocator().solve(problem).forces
    lin = Linearization(points=point, linearized=np.ones(4, dtype=bool))
    rows = linearized_rows(problem, lin, None)
    for _ in range(20):
        forces = point + rng.normal(size=(4, 3)) * 3.0
        gap = lin.gap(problem, forces)
        clear = np.abs(gap) > 1e-6
        assert np.array_equal((rows.slack(forces) >= 0)[clear], (gap >= 0)[clear])
    # the point itself satisfies (12), so its own linearisation contains it
    assert np.all(lin.gap(problem, point) >= -1e-9)


def test_repair_turns_a_force_just_inside_the_excluded_cone_back_onto_12():
    problem = paper_problem()
    unit = problem.axes / problem.axis_norms[:, None]
    beta = np.arcsin(problem.sphere_radius / problem.axis_norms)
    side = np.cross(unit, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side, axis=1)[:, None]
    side = np.cross(side, unit)  # perpendicular to a, in its vertical plane
    angle = beta - 1e-3  # just inside the excluded cone around -a (the upward nappe)
    forces = 10.0 * (-np.cos(angle)[:, None] * unit + np.sin(angle)[:, None] * side)
    assert np.all(problem.sphere_miss(forces) > 0)
    repaired, feasible = repair_points(problem, forces)
    assert np.all(feasible)
    assert np.all(problem.sphere_miss(repaired) <= 0)
    np.testing.assert_allclose(np.linalg.norm(repaired, axis=1), 10.0)
    assert np.abs(repaired - forces).max() < 10.0 * 2e-3


# -- options ----------------------------------------------------------------------------
@pytest.mark.parametrize("options", [
    dict(cone="exact"), dict(backend="osqp"), dict(margin=-0.1), dict(margin=1.0),
    dict(margin=float("nan")), dict(passes=0), dict(passes=1.5), dict(passes=True),
    dict(tolerance=0.0), dict(tolerance=0.1), dict(max_iterations=0),
    dict(max_iterations="many"), dict(slack_force=0.0), dict(safeguard="none"),
])
def test_bad_options_raise_allocation_error_naming_the_option(options):
    with pytest.raises(AllocationError) as info:
        SOCPAllocator(**options)
    assert info.value.field == next(iter(options))


def test_options_and_label_name_the_defining_options():
    assert SOCPAllocator().label == "socp:cone=inscribed,backend=clarabel"
    alloc = SOCPAllocator(cone="linearized", passes=3, margin=0.01)
    assert alloc.label == "socp:cone=linearized,backend=clarabel,margin=0.01,passes=3"
    assert alloc.constraint_set == "linearized"
    assert SOCPAllocator(passes=3).options() == {"cone": "inscribed", "backend": "clarabel"}
    again = make_allocator(alloc.label)
    assert isinstance(again, SOCPAllocator) and again.options() == alloc.options()


def test_warm_start_rejects_malformed_forces():
    with pytest.raises(AllocationError):
        SOCPAllocator().warm_start(np.ones((4, 2)))
    with pytest.raises(AllocationError):
        SOCPAllocator().warm_start(np.full((4, 3), np.nan))


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_stalled_solve_is_retried_with_refinement_and_the_settings_restored(
        monkeypatch, backend):
    import allocation.socp_clarabel as clarabel_backend
    import allocation.socp_cvxpy as cvxpy_backend

    problem = paper_problem(torque=(0.4, 0.2, 0.1), eta=(0.1, 0.1, 0.0))
    reference = SOCPAllocator(backend=backend).solve(problem)
    alloc = SOCPAllocator(backend=backend)
    # pretend every first attempt stalled, so the retry path runs
    monkeypatch.setattr(clarabel_backend, "RETRY_ON", frozenset({"Solved"}))
    monkeypatch.setattr(cvxpy_backend, "RETRY_ON", frozenset({"Solved"}))
    retried = alloc.solve(problem)
    assert retried.status is AllocationStatus.OPTIMAL
    assert "retried with iterative refinement after Solved" in retried.message
    assert retried.iterations > reference.iterations
    # another path to the optimum: the same objective, though not always the same forces
    # (the optimum of sum |F_i| can be flat to 1e-8 over 1e-3 N)
    assert retried.objective == pytest.approx(reference.objective, rel=1e-7)
    _check_original(problem, retried)
    monkeypatch.undo()
    again = alloc.solve(problem)  # the default settings are back
    assert "retried" not in again.message
    assert again.iterations == reference.iterations
    np.testing.assert_array_equal(again.forces, reference.forces)


def test_point_safeguard_linearises_a_cold_start_at_a_small_force_along_the_axis():
    problem = paper_problem(torque=(0.3, 0.0, 0.1))
    alloc = SOCPAllocator(cone="linearized", safeguard="point", slack_force=0.5)
    result = alloc.solve(problem)
    assert result.status is AllocationStatus.OPTIMAL, result.message
    lin = alloc.last_linearization
    np.testing.assert_allclose(lin.points, 0.5 * inscribed_cones(problem).axes)
    assert lin.linearized.all()
    assert _linearized_gap_ok(problem, lin, result.forces)
    _check_original(problem, result)
