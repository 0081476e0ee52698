"""Every allocator behind the one interface, on the same problems: the cross checks between them."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from allocation import (
    AllocationError,
    AllocationProblem,
    AllocationStatus,
    available_allocators,
    make_allocator,
)
from tests.strategies import feasible_problems, paper_problem

SPECS = ("sqp", "socp:cone=inscribed,backend=clarabel", "socp:cone=inscribed,backend=cvxpy",
         "socp:cone=linearized", "qp:backend=osqp", "qp:backend=daqp",
         "qp:backend=proxqp", "pinv")
EQUALITY_TOL = {"qp:backend=osqp": 1e-4, "qp:backend=proxqp": 1e-4}
"""N / N m. First-order (ADMM, proximal) solvers stop at their own tolerance, about 1e-6
relative to the largest force; the interior-point, active-set and SQP ones near 1e-8."""
FAST = settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def test_the_registry_lists_the_four_allocators_and_refuses_others():
    assert available_allocators() == ["pinv", "qp", "socp", "sqp"]
    with pytest.raises(AllocationError, match="allocator"):
        make_allocator("lp")
    with pytest.raises(AllocationError):
        make_allocator("qp:faces")  # not key=value


@pytest.mark.parametrize("spec", SPECS)
@FAST
@given(case=feasible_problems(n_choices=(4, 8), with_bounds=True, with_inactive=True))
def test_every_allocator_meets_the_equality_and_its_own_constraints(spec, case):
    problem, _ = case
    result = make_allocator(spec).solve(problem)
    assert result.status is AllocationStatus.OPTIMAL, result.message
    v = result.violations
    assert v.equality <= EQUALITY_TOL.get(spec, 1e-6)
    assert v.inactive == 0.0  # ropes out of service carry exactly nothing
    assert np.isfinite(result.forces).all() and result.solve_time > 0
    if spec != "pinv":  # the convex sets are inner approximations of (12)-(13)
        assert max(v.sphere, v.upward, v.bound) <= EQUALITY_TOL.get(spec, 1e-5)


@FAST
@given(case=feasible_problems(n_choices=(4,)))
def test_sqp_is_never_worse_than_the_inscribed_socp(case):
    problem, _ = case
    sqp = make_allocator("sqp").solve(problem)
    socp = make_allocator("socp:cone=inscribed").solve(problem)
    assert sqp.objective <= socp.objective + 1e-5


@pytest.mark.parametrize("spec", SPECS)
def test_a_net_downward_force_is_infeasible_for_every_allocator(spec):
    result = make_allocator(spec).solve(paper_problem(force=(0.0, 0.0, -5.0)))
    assert result.status is AllocationStatus.INFEASIBLE
    assert not result.found and np.isfinite(result.forces).all()


@pytest.mark.parametrize("spec", [s for s in SPECS if s != "pinv"])
def test_a_yaw_torque_beyond_the_bounds_is_infeasible(spec):
    """Yaw torque needs horizontal force at the tie points' 2.24 m lever: with |F_i| <= 12 N,
    at most 4 x 2.24 x 12 = 107 N m, so 200 N m is infeasible; the cheap certificate does
    not see it, the solvers must."""
    problem = paper_problem(torque=(0.0, 0.0, 200.0), max_force=12.0)
    assert problem.infeasibility_certificate() is None
    result = make_allocator(spec).solve(problem)
    assert result.status is AllocationStatus.INFEASIBLE, result.message


def test_the_exact_program_carries_a_torque_the_inner_approximations_refuse():
    problem = paper_problem(torque=(0.0, 0.0, 60.0), max_force=12.0)
    exact = make_allocator("sqp").solve(problem)
    assert exact.status is AllocationStatus.OPTIMAL
    assert exact.violations.within(1e-6, 1e-6)
    for spec in ("socp:cone=inscribed", "qp:backend=daqp"):
        assert make_allocator(spec).solve(problem).status is AllocationStatus.INFEASIBLE


@pytest.mark.parametrize("spec", ["sqp", "socp:cone=inscribed", "socp:cone=linearized"])
def test_tie_break_splits_the_load_evenly_between_the_diagonal_pairs(spec):
    """(14) alone is degenerate for the paper's square layout: every split between the pairs
    (1, 3) and (2, 4) costs the same. The tie-break picks the balanced one."""
    plain = make_allocator(spec).solve(paper_problem(force=(0.2, 0.1, 29.43)))
    tied = make_allocator(spec).solve(paper_problem(force=(0.2, 0.1, 29.43), tie_break=0.01))
    spread = np.ptp(np.linalg.norm(tied.forces, axis=1))
    assert spread < 0.05
    assert np.ptp(np.linalg.norm(plain.forces, axis=1)) > 10 * spread
    assert tied.objective <= plain.objective * (1 + 1e-4)


def test_the_two_socp_backends_agree_with_the_tie_break():
    problem = paper_problem(force=(1.0, -0.5, 29.0), torque=(0.3, 0.2, 0.1), eta=(0.05, -0.1, 1),
                            tie_break=0.01)
    a = make_allocator("socp:backend=clarabel").solve(problem).forces
    b = make_allocator("socp:backend=cvxpy").solve(problem).forces
    np.testing.assert_allclose(a, b, atol=1e-6)


def test_iterating_the_linearized_socp_approaches_sqp():
    problem = paper_problem(force=(2.0, 1.0, 30.0), torque=(0.5, -0.3, 0.2), eta=(0.1, 0.05, 0.3))
    exact = make_allocator("sqp").solve(problem).objective
    lin = make_allocator("socp:cone=linearized")
    gaps = [lin.solve(problem).objective - exact for _ in range(6)]
    assert gaps[0] >= -1e-6 and all(b <= a + 1e-9 for a, b in zip(gaps, gaps[1:], strict=False))
    assert gaps[-1] <= 1e-3 * exact


def test_a_malformed_problem_never_reaches_an_allocator():
    with pytest.raises(AllocationError, match="rotation"):
        AllocationProblem(np.ones((4, 3)), np.zeros((3, 3)), [0, 0, 1], [0, 0, 0], 4.0, 3.5)
