"""The "sqp" allocator: the paper's exact program (10)-(15) by SLSQP (allocation/sqp*.py)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from allocation import AllocationError, AllocationProblem, AllocationStatus, make_allocator
from allocation.sqp import SQPAllocator
from allocation.sqp_driver import DIRECT_AVAILABLE, SLSQPDriver
from allocation.sqp_layout import RopeLayout
from allocation.sqp_program import PhaseOne, RopeProgram
from allocation.sqp_start import cone_start
from dynamics.rotations import rotation
from tests.strategies import (
    LOAD_WEIGHT,
    PAPER_SPHERE_HEIGHT,
    PAPER_SPHERE_RADIUS,
    PAPER_TIE_POINTS,
    feasible_problems,
    paper_problem,
    rectangle_tie_points,
)

TOL = 1e-6
OPTIMAL = AllocationStatus.OPTIMAL
INFEASIBLE = AllocationStatus.INFEASIBLE
SETTINGS = settings(max_examples=40, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])


def smoothed(problem: AllocationProblem, forces: np.ndarray, eps: float) -> float:
    """The objective SLSQP minimises, sum sqrt(|F|^2 + eps^2) over the ropes in service."""
    mags2 = np.einsum("ij,ij->i", forces, forces)[problem.mask]
    return float(np.sqrt(mags2 + eps * eps).sum())


def two_diagonal_ropes_optimum() -> float:
    """Ropes 1 and 3 of the paper (opposite corners) holding the load level: each carries
    half the weight and must lean outward just enough for (12): by theta = beta - delta,
    beta = asin(r/|a|) the excluded half-angle, delta the upper nappe's angle from vertical."""
    a = PAPER_TIE_POINTS[0] - PAPER_SPHERE_HEIGHT * np.array([0.0, 0.0, 1.0])
    beta = np.arcsin(PAPER_SPHERE_RADIUS / np.linalg.norm(a))
    delta = np.arccos(-a[2] / np.linalg.norm(a))
    return 2 * (LOAD_WEIGHT / 2) / np.cos(beta - delta)


def assert_solved(result, problem: AllocationProblem) -> None:
    assert result.status is OPTIMAL, result.message
    viol = result.violations
    assert viol.equality <= TOL
    assert viol.sphere <= TOL and viol.upward <= TOL and viol.bound <= TOL
    assert np.all(result.forces[~problem.mask] == 0.0)


# -- random feasible wrenches --------------------------------------------------------------
@SETTINGS
@given(feasible_problems(n_choices=(4, 8), with_bounds=True, with_inactive=True))
def test_random_feasible_wrench_is_solved_to_tolerance_and_beats_the_known_forces(case):
    problem, known = case
    result = SQPAllocator().solve(problem)
    assert_solved(result, problem)
    assert result.objective == pytest.approx(problem.objective(result.forces), abs=1e-12)
    # a local optimum; the strategy's forces are strictly interior mixtures, far from it
    assert result.objective <= problem.objective(known) + TOL


@SETTINGS
@given(feasible_problems(n_choices=(4, 8), with_bounds=True, with_inactive=True))
def test_started_from_known_feasible_forces_never_ends_worse(case):
    problem, known = case
    allocator = SQPAllocator()
    allocator.seed(known)
    result = allocator.solve(problem)
    assert_solved(result, problem)
    assert result.cost <= smoothed(problem, known, allocator.smoothing) + TOL
    assert result.objective <= result.cost  # exact norm <= smoothed norm


@settings(max_examples=30, deadline=None, derandomize=True)
@given(st.lists(st.floats(-80.0, 80.0), min_size=6, max_size=6),
       st.sampled_from([None, 5.0, 20.0]), st.integers(0, 4))
def test_any_wrench_gives_finite_forces_and_a_status(wrench, max_force, dropped):
    active = np.ones(4, dtype=bool)
    active[:dropped] = False
    problem = paper_problem(force=wrench[:3], torque=wrench[3:], max_force=max_force,
                            active=active)
    result = SQPAllocator(max_iterations=60).solve(problem)
    assert np.all(np.isfinite(result.forces))
    assert result.status in AllocationStatus
    if result.status is OPTIMAL:
        assert result.violations.within(TOL, TOL)


# -- warm starts ---------------------------------------------------------------------------
@pytest.mark.parametrize("problem", [
    paper_problem(),
    paper_problem(force=(1.0, -0.5, LOAD_WEIGHT), torque=(0.3, 0.2, 0.1), eta=(0.1, -0.05, 0.7)),
    AllocationProblem(rectangle_tie_points(8), rotation(np.array([0.05, 0.1, -0.3])),
                      [0.5, 0.2, LOAD_WEIGHT], [0.1, -0.2, 0.05], PAPER_SPHERE_HEIGHT,
                      PAPER_SPHERE_RADIUS),
], ids=["paper-hover", "paper-tilted", "eight-ropes"])
def test_warm_second_solve_of_the_same_problem_takes_fewer_iterations(problem):
    allocator = SQPAllocator()
    first = allocator.solve(problem)
    second = allocator.solve(problem)
    assert first.status is OPTIMAL and second.status is OPTIMAL
    assert second.iterations < first.iterations
    assert second.objective == pytest.approx(first.objective, abs=1e-6)


def slowly_varying(n: int, count: int) -> list[AllocationProblem]:
    tie = PAPER_TIE_POINTS if n == 4 else rectangle_tie_points(n)
    out = []
    for t in 0.02 * np.arange(count):
        eta = np.array([0.05 * np.sin(0.5 * t), 0.04 * np.sin(0.3 * t + 1), 0.1 * t])
        force = [0.5 * np.sin(0.7 * t), 0.4 * np.cos(0.5 * t), LOAD_WEIGHT + 0.5 * np.sin(t)]
        torque = [0.2 * np.sin(0.4 * t), 0.2 * np.cos(0.6 * t), 0.1 * np.sin(0.2 * t)]
        out.append(AllocationProblem(tie, rotation(eta), force, torque, PAPER_SPHERE_HEIGHT,
                                     PAPER_SPHERE_RADIUS))
    return out


@pytest.mark.parametrize("n", [4, 8])
def test_warm_starts_along_a_slowly_varying_sequence_save_iterations(n):
    problems = slowly_varying(n, 15)
    warm, cold = SQPAllocator(), SQPAllocator(warm_start=False)
    warm_runs = [warm.solve(p) for p in problems]
    cold_runs = [cold.solve(p) for p in problems]
    for result, problem in zip(warm_runs + cold_runs, problems + problems, strict=True):
        assert_solved(result, problem)
    assert sum(r.iterations for r in warm_runs[1:]) < sum(r.iterations for r in cold_runs[1:])
    for w, c in zip(warm_runs, cold_runs, strict=True):
        assert w.objective == pytest.approx(c.objective, abs=1e-4)


def test_warm_start_false_solves_like_a_fresh_allocator():
    problems = slowly_varying(4, 3)
    reused = SQPAllocator(warm_start=False)
    for problem in problems:
        again = reused.solve(problem)
        fresh = SQPAllocator().solve(problem)
        assert again.iterations == fresh.iterations
        np.testing.assert_array_equal(again.forces, fresh.forces)


def test_reset_forgets_the_warm_start():
    problem = slowly_varying(4, 2)[1]
    allocator = SQPAllocator()
    first = allocator.solve(problem)
    allocator.reset()
    assert allocator.previous is None
    again = allocator.solve(problem)
    assert again.iterations == first.iterations
    np.testing.assert_array_equal(again.forces, first.forces)


def test_rope_leaving_and_returning_service_is_followed_by_the_warm_start():
    eta = (0.05, -0.04, 0.3)
    allocator = SQPAllocator()
    for active in ([True] * 4, [True, True, True, False], [True] * 4):
        problem = paper_problem(force=(0.3, 0.2, LOAD_WEIGHT), eta=eta, active=np.array(active))
        assert_solved(allocator.solve(problem), problem)


def test_a_new_rope_count_rebuilds_the_workspace():
    allocator = SQPAllocator()
    for problem in (slowly_varying(4, 1)[0], slowly_varying(8, 1)[0], slowly_varying(4, 1)[0]):
        assert_solved(allocator.solve(problem), problem)


def test_zero_wrench_leaves_every_rope_slack():
    problem = paper_problem(force=(0.0, 0.0, 0.0))
    result = SQPAllocator().solve(problem)
    assert result.status is OPTIMAL
    np.testing.assert_array_equal(result.forces, np.zeros((4, 3)))


# -- infeasible wrenches -------------------------------------------------------------------
def test_net_downward_force_is_infeasible():
    result = SQPAllocator().solve(paper_problem(force=(0.0, 0.0, -5.0)))
    assert result.status is INFEASIBLE
    assert np.all(np.isfinite(result.forces))


def test_no_rope_in_service_is_infeasible():
    result = SQPAllocator().solve(paper_problem(active=np.zeros(4, dtype=bool)))
    assert result.status is INFEASIBLE


def test_torque_too_large_for_the_bounds_is_infeasible_by_phase_one():
    # |tau_z| <= sum_i |arm_i,xy| max_force = 4 * sqrt(5) * 20 = 179 N m < 200 N m
    problem = paper_problem(torque=(0.0, 0.0, 200.0), max_force=20.0)
    assert problem.infeasibility_certificate() is None  # the cheap test cannot tell
    result = SQPAllocator().solve(problem)
    assert result.status is INFEASIBLE, result.message
    assert "phase one" in result.message and "LOCAL" in result.message


@pytest.mark.parametrize("roll, status", [(28.0, OPTIMAL), (31.0, INFEASIBLE)])
def test_roll_torque_beyond_what_upward_ropes_produce_is_infeasible(roll, status):
    # the tie points share z, so tau_x = sum_i y_i F_iz <= max|y| f_z = 29.43 N m with
    # F_iz >= 0 (13), whatever the bounds; the cheap certificate does not see it
    problem = paper_problem(torque=(roll, 0.0, 0.0))
    assert problem.infeasibility_certificate() is None
    result = SQPAllocator().solve(problem)
    assert result.status is status, result.message
    if status is OPTIMAL:
        assert_solved(result, problem)


def test_two_ropes_on_one_side_cannot_hold_the_load_exactly():
    # (10) has rank 5 for two ropes; the hover wrench has a pitch moment they cannot make
    problem = paper_problem(active=np.array([True, True, False, False]))
    result = SQPAllocator().solve(problem)
    assert result.status is INFEASIBLE
    assert "rank 5" in result.message


def test_two_diagonal_ropes_reach_the_cone_boundary_optimum():
    # (10) is rank-deficient; SLSQP stalls on dependent rows unless they are reduced
    problem = paper_problem(active=np.array([True, False, True, False]))
    result = SQPAllocator().solve(problem)
    assert_solved(result, problem)
    assert result.objective == pytest.approx(two_diagonal_ropes_optimum(), abs=1e-4)


def test_a_non_stationary_stop_is_not_reported_optimal():
    # three ropes with two on a diagonal, level: the optimum leaves rope 2 slack and equals
    # the two-rope optimum; SLSQP can stop well above it after a failed line search
    problem = paper_problem(active=np.array([True, True, True, False]))
    result = SQPAllocator().solve(problem)
    assert result.found and result.violations.within(TOL, TOL)
    if result.status is OPTIMAL:
        assert result.objective <= two_diagonal_ropes_optimum() + 1e-3
    else:
        assert "KKT" in result.message


# -- SLSQP's exit in the result ------------------------------------------------------------
def test_result_reports_the_slsqp_mode_and_its_iterations():
    result = SQPAllocator().solve(paper_problem())
    assert result.status is OPTIMAL
    assert "SLSQP mode 0" in result.message
    assert result.iterations > 0
    assert result.allocator == "sqp"


def test_iteration_limit_is_never_reported_optimal():
    problem = slowly_varying(8, 1)[0]
    result = SQPAllocator(max_iterations=3).solve(problem)
    assert result.status is not OPTIMAL
    assert "mode 9" in result.message


# -- the program and its driver ------------------------------------------------------------
def finite_difference(fun, y, h=1e-6):
    cols = []
    for j in range(y.size):
        step = np.zeros_like(y)
        step[j] = h
        cols.append((fun(y + step) - fun(y - step)) / (2 * h))
    return np.array(cols).T


@pytest.mark.parametrize("phase_one", [False, True])
def test_analytic_derivatives_match_finite_differences(phase_one):
    problem = AllocationProblem(PAPER_TIE_POINTS, rotation(np.array([0.1, -0.2, 0.4])),
                                [0.5, 0.2, LOAD_WEIGHT], [0.1, 0.3, -0.2], PAPER_SPHERE_HEIGHT,
                                PAPER_SPHERE_RADIUS, max_force=np.array([30.0, np.inf, 25, 40]))
    layout = RopeLayout.of(problem)
    program = RopeProgram(problem, layout, 1e-2)
    rng = np.random.default_rng(7)
    y = program.scale_at(rng.normal(0.0, 5.0, layout.nv))
    target = PhaseOne(program) if phase_one else program
    rows = target.meq + target.mineq

    def values(point):
        out = np.zeros(rows)
        return np.concatenate([[target.value(point, out)], out])

    grad, jac = np.zeros(layout.nv), np.zeros((rows, layout.nv))
    target.gradient(y, grad, jac)
    numeric = finite_difference(values, y)
    np.testing.assert_allclose(grad, numeric[0], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(jac, numeric[1:], rtol=1e-6, atol=1e-6)


def test_scaled_variables_map_back_to_the_start():
    problem = slowly_varying(8, 1)[0]
    layout = RopeLayout.of(problem)
    program = RopeProgram(problem, layout, 1e-3)
    x0 = cone_start(problem, program, 0.1)
    np.testing.assert_allclose(program.unscale(program.scale_at(x0)), x0, atol=1e-12)


@pytest.mark.skipif(not DIRECT_AVAILABLE, reason="scipy has no compiled SLSQP step to call")
def test_direct_driver_reproduces_scipy_minimize():
    problem = slowly_varying(4, 1)[0]
    layout = RopeLayout.of(problem)
    program = RopeProgram(problem, layout, 1e-3)
    y0 = program.scale_at(cone_start(problem, program, 0.1))
    runs = [SLSQPDriver(layout.nv, layout.meq, layout.mineq, direct=direct).run(
        program, y0, -program.free, program.free, 1e-8, 100) for direct in (True, False)]
    assert runs[0].mode == runs[1].mode == 0
    assert runs[0].iterations == runs[1].iterations
    np.testing.assert_allclose(runs[0].x, runs[1].x, atol=1e-10)


# -- options -------------------------------------------------------------------------------
@pytest.mark.parametrize("field, value", [
    ("tolerance", 0.0), ("tolerance", -1e-8), ("tolerance", float("nan")), ("tolerance", 0.5),
    ("tolerance", "tight"), ("tolerance", True),
    ("max_iterations", 0), ("max_iterations", 2.5), ("max_iterations", True),
    ("smoothing", 0.0), ("smoothing", float("inf")), ("smoothing", 2.0),
    ("warm_start", "yes"), ("warm_start", 1),
])
def test_bad_option_raises_allocation_error_naming_it(field, value):
    with pytest.raises(AllocationError) as info:
        SQPAllocator(**{field: value})
    assert info.value.field == field


def test_bad_seed_raises_allocation_error():
    with pytest.raises(AllocationError):
        SQPAllocator().seed(np.full((4, 3), np.nan))


def test_options_define_the_label_and_round_trip_through_the_registry():
    allocator = make_allocator("sqp:tolerance=1e-9,max_iterations=50,warm_start=false")
    assert isinstance(allocator, SQPAllocator)
    assert allocator.options() == {"tolerance": 1e-9, "max_iterations": 50,
                                   "warm_start": False}
    assert allocator.label == "sqp:tolerance=1e-09,max_iterations=50,warm_start=False"
    assert SQPAllocator().label == "sqp"
    assert make_allocator(allocator.label).options() == allocator.options()
    with pytest.raises(AllocationError):
        make_allocator("sqp", backend="osqp")
