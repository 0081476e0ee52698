"""The "socp" allocator: convex inner approximations of (12) solved by Clarabel, two backends.

Pins: answers satisfy (10), their own cone AND the original (12)-(13) (inner
approximations), bounds and the inactive mask; the inscribed optimum beats any forces
inside the inscribed cone; the two backends agree bit for bit; convex-concave passes never
raise the objective; infeasible wrenches are reported; bad options raise; the Clarabel
workspace is built once per size and kind of program, and a kept one answers as a new one.
The penalty passes themselves (reaching the exact optimum, infeasible starts, the stopping
rule) are pinned in ``test_socp_penalty``.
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
    linearization,
    tangent_rows,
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
    """Inside the tangent cones: (r / |a|) |F| <= w . F, tolerance relative to the force."""
    gap = lin.gap(problem, forces)[problem.mask]
    mags = np.linalg.norm(forces, axis=1)[problem.mask]
    return bool(np.all(gap >= -TOL * np.maximum(1.0, mags)))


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
    for _ in range(3):  # cold, then linearised at the last answer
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
    assert "3 passes" in three.message
    single = SOCPAllocator(cone="linearized", passes=1)
    for _ in range(3):
        last = single.solve(problem)
    assert three.iterations > last.iterations
    np.testing.assert_allclose(three.forces, last.forces, atol=1e-9)


# -- the two backends -------------------------------------------------------------------
@settings(max_examples=15, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(PROBLEMS, st.sampled_from(CONES), st.booleans())
def test_clarabel_and_cvxpy_backends_agree_bit_for_bit(cvxpy_allocators, case, cone, warm):
    """Both hand Clarabel the same data, so every pass (cold or warm, with slacks or
    without) gives the same bits, and the passes stop at the same point."""
    problem, _ = case
    fast = SOCPAllocator(cone=cone)
    slow = cvxpy_allocators[cone]
    slow.reset()
    if cone == "linearized" and warm:  # the same linearisation point for both
        point = SOCPAllocator(cone="inscribed").solve(problem).forces
        fast.warm_start(point)
        slow.warm_start(point)
    a, b = fast.solve(problem), slow.solve(problem)
    assert a.status is b.status is AllocationStatus.OPTIMAL, (a.message, b.message)
    np.testing.assert_array_equal(a.forces, b.forces)
    assert a.iterations == b.iterations
    assert a.allocator != b.allocator


def test_clarabel_backend_builds_its_solver_once_per_size_and_kind():
    # the cold pass has slacks, the later ones not: two solvers per size
    alloc = SOCPAllocator(cone="linearized", passes=2)
    for k in range(6):
        tilt = 0.02 * k
        result = alloc.solve(paper_problem(force=(0.3 * k, 0.0, LOAD_WEIGHT), eta=(tilt, 0, 0)))
        assert result.found
    assert alloc.backend.setups == 2
    bounded = paper_problem(max_force=20.0, active=np.array([True, True, True, False]))
    assert alloc.solve(bounded).found  # bounds and the mask change numbers, not structure
    assert alloc.backend.setups == 2
    six = AllocationProblem(rectangle_tie_points(6), np.eye(3), [0, 0, LOAD_WEIGHT], [0, 0, 0],
                            4.0, 3.5)
    assert alloc.solve(six).found  # a new size: both kinds again
    assert alloc.backend.setups == 4
    assert alloc.solve(six).found
    assert alloc.backend.setups == 4
    alloc.reset()  # forgets the answer, keeps the workspaces
    alloc.solve(six)
    assert alloc.backend.setups == 4
    alloc.backend.reset()
    alloc.solve(six)  # warm: both passes without slacks
    assert alloc.backend.setups == 5
    inscribed = SOCPAllocator(cone="inscribed")
    for k in range(3):
        assert inscribed.solve(paper_problem(eta=(0.02 * k, 0, 0))).found
    assert inscribed.backend.setups == 1


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("cone", CONES)
def test_a_reset_allocator_answers_bit_for_bit_as_a_new_one(cvxpy_allocators, backend, cone):
    problems = [paper_problem(torque=(0.1 * k, -0.2, 0.05 * k), eta=(0.03 * k, 0.02, 0.4 * k))
                for k in range(4)]
    used = SOCPAllocator(cone=cone, backend=backend)
    for problem in problems:
        used.solve(problem)  # workspaces and a warm start from other problems
    for problem in problems:
        used.reset()
        again = used.solve(problem)
        fresh = SOCPAllocator(cone=cone, backend=backend).solve(problem)
        np.testing.assert_array_equal(again.forces, fresh.forces)
        assert again.iterations == fresh.iterations


@pytest.mark.parametrize("cone", CONES)
def test_a_kept_solver_answers_bit_for_bit_as_a_new_one(cone):
    """A sample's numbers written into the solver kept from earlier samples of the size (the
    bounds, the mask and a carrier cone among them) give the bits a solver built for that
    problem gives."""
    def problem(k, **kwargs):
        return paper_problem(force=(0.8 * k, -0.5, LOAD_WEIGHT), torque=(0.1 * k, -0.2, 0.0),
                             eta=(0.03 * k, 0.02, 0.4 * k), **kwargs)

    cases = [problem(0), problem(1, max_force=60.0),
             problem(2, active=np.array([True, False, True, True])),
             problem(3, carrier_tilt=0.5, carrier_lift=20.0),
             problem(4, max_force=60.0, carrier_tilt=0.4, carrier_lift=20.0,
                     active=np.array([True, True, True, False]))]
    kept = SOCPAllocator(cone=cone)
    for case in cases + cases:  # the second round: every kind of program already set up
        kept.reset()  # the same start as the new allocator's
        again = kept.solve(case)
        fresh = SOCPAllocator(cone=cone).solve(case)
        assert again.found, again.message
        np.testing.assert_array_equal(again.forces, fresh.forces)
        assert again.iterations == fresh.iterations


def test_cvxpy_backend_compiles_one_dpp_problem_per_size():
    alloc = SOCPAllocator(cone="inscribed", backend="cvxpy")
    for k in range(3):
        assert alloc.solve(paper_problem(eta=(0.05 * k, 0, 0))).found
    assert alloc.backend.builds == 1
    assert alloc.last_problem.is_dpp()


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


def test_a_linearisation_that_cannot_carry_the_wrench_is_pulled_back_by_the_slacks():
    problem = paper_problem(max_force=12.0)
    alloc = SOCPAllocator(cone="linearized")
    # forces turned half a turn around a_i from the inscribed axes: their tangent cones
    # lean inward and down, and cannot lift the load
    cones = inscribed_cones(problem)
    unit = problem.axes / problem.axis_norms[:, None]
    along = np.einsum("ij,ij->i", cones.axes, unit)[:, None] * unit
    alloc.warm_start(along - (cones.axes - along))
    result = alloc.solve(problem)
    assert result.status is AllocationStatus.OPTIMAL, result.message
    assert "converged after" in result.message and "after 1 passes" not in result.message
    inscribed = SOCPAllocator(cone="inscribed").solve(problem)
    assert result.objective <= inscribed.objective * (1 + 1e-7)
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


def test_tangent_rows_describe_the_tangent_cone_which_lies_inside_12():
    rng = np.random.default_rng(11)
    problem = paper_problem(eta=(0.1, 0.2, -0.4))
    point = SOCPAllocator().solve(problem).forces
    lin = linearization(problem, point, lambda: inscribed_cones(problem), 1e-3)
    rows = tangent_rows(problem, lin)
    inside = 0
    for _ in range(200):
        forces = point + rng.normal(size=(4, 3)) * 10.0
        gap = lin.gap(problem, forces)
        clear = np.abs(gap) > 1e-6
        assert np.array_equal((rows.slack(forces) >= 0)[clear], (gap >= 0)[clear])
        # whatever lies in a tangent cone meets (12)
        assert np.all(problem.sphere_miss(forces)[gap >= 0] <= 1e-9)
        inside += int((gap >= 0).sum())
    assert inside > 100
    # the point satisfies (12): its own tangent cone holds its whole ray, on the boundary
    for t in (0.1, 1.0, 7.0):
        assert np.all(lin.gap(problem, t * point) >= -1e-9)


def test_a_cold_tangent_cone_contains_the_inscribed_cone():
    problem = paper_problem(eta=(0.2, -0.1, 0.7))
    cones = inscribed_cones(problem)
    lin = linearization(problem, None, lambda: cones, 1e-3)
    assert not lin.from_previous.any()
    rays = __import__("allocation.cones", fromlist=["cone_generators"]).cone_generators(cones, 64)
    for k in range(rays.shape[1]):
        assert np.all(lin.gap(problem, rays[:, k, :]) >= -1e-12)


# -- options ----------------------------------------------------------------------------
@pytest.mark.parametrize("options", [
    dict(cone="exact"), dict(backend="osqp"), dict(margin=-0.1), dict(margin=1.0),
    dict(margin=float("nan")), dict(passes=0), dict(passes=1.5), dict(passes=True),
    dict(tolerance=0.0), dict(tolerance=0.1), dict(max_iterations=0),
    dict(max_iterations="many"), dict(slack_force=0.0), dict(passes="often"),
    dict(max_passes=0), dict(penalty=0.0), dict(penalty_growth=0.5),
    dict(penalty_cap=1.0), dict(decrease=0.0), dict(decrease=1.0),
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
    assert SOCPAllocator(cone="linearized").label == "socp:cone=linearized,backend=clarabel"
    assert SOCPAllocator(cone="linearized").config.passes == "auto"
    tuned = SOCPAllocator(cone="linearized", max_passes=9, decrease=1e-4)
    assert tuned.options() == {"cone": "linearized", "backend": "clarabel", "max_passes": 9,
                               "decrease": 1e-4}
    assert make_allocator(tuned.label).options() == tuned.options()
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


def test_a_cold_start_is_linearised_along_the_inscribed_axes():
    problem = paper_problem(torque=(0.3, 0.0, 0.1))
    alloc = SOCPAllocator(cone="linearized", passes=1)
    result = alloc.solve(problem)
    assert result.status is AllocationStatus.OPTIMAL, result.message
    lin = alloc.last_linearization
    axes = inscribed_cones(problem).axes
    unit = problem.axes / problem.axis_norms[:, None]
    perp = axes - np.einsum("ij,ij->i", axes, unit)[:, None] * unit
    np.testing.assert_allclose(lin.directions, perp / np.linalg.norm(perp, axis=1)[:, None])
    assert not lin.from_previous.any()
    assert _linearized_gap_ok(problem, lin, result.forces)
    _check_original(problem, result)
