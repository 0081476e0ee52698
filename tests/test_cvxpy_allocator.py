"""``CvxpyAllocator``: a formulation in a few lines of cvxpy gets DPP compilation once, the
parameter updates, the status mapping, the certificate, finite forces, timing and the
residual check of (10); the built-in ``socp:backend=cvxpy`` is one subclass and answers as it
did before (to 1e-9 N); ``allocation.testing`` passes on every built-in allocator and fails
on a broken one."""

from __future__ import annotations

import numpy as np
import pytest

from allocation import AllocationError, AllocationStatus, make_allocator
from allocation.cvxpy_allocator import CvxpyAllocator
from allocation.socp import SOCPAllocator
from allocation.testing import (
    CHECKS,
    AllocatorCheckError,
    check_allocator,
    feasible_problem,
    paper_problem,
)
from tests import socp_reference
from tests.plugin_classes import (
    IgnoresTheMask,
    MinimumForce,
    NoCarrierCone,
    NoEquality,
    NotDPP,
    WrongShape,
)


# -- the built-in subclass ------------------------------------------------------------------
@pytest.mark.parametrize("cone", ["inscribed", "linearized"])
def test_the_cvxpy_socp_subclass_answers_as_before(cone):
    stored = np.load(socp_reference.FILE)
    spec = f"socp:cone={cone},backend=cvxpy"
    single = [make_allocator(spec).solve(p) for p in socp_reference.single_problems()]
    alloc = make_allocator(spec)
    sequence = [alloc.solve(p) for p in socp_reference.sequence()]
    for kind, results in (("single", single), ("sequence", sequence)):
        forces = np.array([r.forces for r in results])
        np.testing.assert_allclose(forces, stored[f"{cone}_{kind}_forces"], rtol=0, atol=1e-9)
        assert [str(r.status) for r in results] == list(stored[f"{cone}_{kind}_status"])


def test_the_cvxpy_socp_is_a_cvxpy_allocator_compiled_once_per_size_and_kind():
    alloc = make_allocator("socp:cone=linearized,backend=cvxpy")
    assert isinstance(alloc, CvxpyAllocator) and isinstance(alloc, SOCPAllocator)
    assert alloc.label == "socp:cone=linearized,backend=cvxpy"
    for problem in socp_reference.sequence()[:6]:
        assert alloc.solve(problem).found
    assert alloc.builds == 2  # the cold pass has slacks, the warm ones not
    assert alloc.last_problem.is_dpp()
    assert type(SOCPAllocator()).__name__ == "SOCPAllocator"


# -- a subclass in a few lines ----------------------------------------------------------------
def test_a_few_lines_of_cvxpy_give_the_inscribed_socp_optimum():
    mine, socp = MinimumForce(), make_allocator("socp:cone=inscribed")
    rng = np.random.default_rng(3)
    for _ in range(6):
        problem = feasible_problem(rng, n=4, bounded=True)
        a, b = mine.solve(problem), socp.solve(problem)
        assert a.status is AllocationStatus.OPTIMAL, a.message
        assert a.objective == pytest.approx(b.objective, rel=1e-6)
        assert a.violations.equality < 1e-6 and a.violations.sphere < 1e-6
        assert "cvxpy/CLARABEL Solved" in a.message and a.solve_time > 0
    assert mine.builds == 1  # one compilation for every sample of a size
    timing = mine.last_timing
    assert timing["build"] == 0.0 and timing["solve"] > 0 and timing["parameters"] > 0
    mine.solve(feasible_problem(rng, n=8))
    assert mine.builds == 2


def test_the_certificate_answers_before_any_compilation():
    alloc = MinimumForce()
    result = alloc.solve(paper_problem((0.0, 0.0, -5.0)))
    assert result.status is AllocationStatus.INFEASIBLE and "downward" in result.message
    assert alloc.builds == 0 and np.all(result.forces == 0.0)


def test_solver_statuses_are_read():
    infeasible = MinimumForce().solve(paper_problem(torque=(0, 0, 200.0), max_force=12.0))
    assert infeasible.status is AllocationStatus.INFEASIBLE
    assert "PrimalInfeasible" in infeasible.message
    short = MinimumForce(solver_options={"max_iter": 1}).solve(paper_problem(torque=(0.3, 0, 0)))
    assert short.status is AllocationStatus.FAILED and "MaxIterations" in short.message
    assert np.all(np.isfinite(short.forces))
    scs = MinimumForce(solver="scs", equality_tolerance=1e-3).solve(paper_problem())
    assert scs.found and "cvxpy/SCS optimal" in scs.message


def test_the_residual_check_refuses_an_answer_that_misses_the_wrench():
    result = NoEquality().solve(paper_problem())
    assert result.status is AllocationStatus.FAILED
    assert "misses (10) by" in result.message


def test_malformed_formulations_and_options_are_named():
    with pytest.raises(AllocationError, match="NotDPP.formulate.*not DPP"):
        NotDPP().solve(paper_problem())
    with pytest.raises(AllocationError, match=r"forces.*shape \(4, 3\)"):
        WrongShape().solve(paper_problem())
    with pytest.raises(AllocationError, match="solver='nope': must be an installed cvxpy solver"):
        MinimumForce(solver="nope")
    with pytest.raises(AllocationError, match="equality_tolerance"):
        MinimumForce(equality_tolerance=0)


def test_labels_list_the_options_that_differ_from_their_defaults():
    assert MinimumForce().label == "minimum-force"
    assert MinimumForce(solver="clarabel").label == "minimum-force"
    assert MinimumForce(solver="SCS", equality_tolerance=1e-4).label == (
        "minimum-force:solver=scs,equality_tolerance=0.0001")


def test_reset_drops_the_warm_start_and_keeps_the_compilation():
    alloc = MinimumForce()
    first = [alloc.solve(p).forces for p in socp_reference.sequence()[:5]]
    alloc.reset()
    again = [alloc.solve(p).forces for p in socp_reference.sequence()[:5]]
    assert alloc.builds == 1
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)


# -- allocation.testing ---------------------------------------------------------------------
BUILT_IN = {
    "sqp": {},
    "socp:cone=inscribed,backend=clarabel": {},
    "socp:cone=inscribed,backend=cvxpy": {},
    "socp:cone=linearized": {},
    "qp:backend=osqp": {"equality_tolerance": 1e-4, "constraint_tolerance": 1e-4},
    "qp:backend=daqp": {},
    "qp:backend=qpsolvers.proxqp": {"equality_tolerance": 1e-4, "constraint_tolerance": 1e-4},
    "pinv": {},
}
"""Every built-in allocator; the first-order solvers stop at their own ~1e-6 relative."""


@pytest.mark.parametrize("spec", sorted(BUILT_IN))
def test_every_built_in_allocator_passes_allocation_testing(spec):
    assert check_allocator(spec, **BUILT_IN[spec]) == list(CHECKS)


def test_allocation_testing_runs_on_a_class_and_fails_a_broken_one():
    assert check_allocator(MinimumForce) == list(CHECKS)
    with pytest.raises(AllocatorCheckError, match=r"^active_mask \[problem 0"):
        check_allocator(IgnoresTheMask, checks=["active_mask"])
    with pytest.raises(AllocatorCheckError, match=r"^cones"):
        check_allocator(IgnoresTheMask, checks=["cones"])
    with pytest.raises(AllocatorCheckError, match=r"^equality"):
        check_allocator(NoEquality, checks=["equality"])
    with pytest.raises(AllocatorCheckError, match=r"^carrier_cone \[carrier_tilt=0.12\]: a force"):
        check_allocator(NoCarrierCone, checks=["carrier_cone"])


def test_the_base_carries_the_carrier_cone_in_its_parameters():
    plain = paper_problem((3.0, 1.0, 29.43), (0.1, -0.1, 0.05))
    coned = paper_problem((3.0, 1.0, 29.43), (0.1, -0.1, 0.05), carrier_tilt=0.15,
                          carrier_lift=2.0 * 9.81)
    alloc = MinimumForce()
    free = alloc.solve(plain)
    assert coned.carrier_tilts(free.forces).max() > 0.155  # the cone binds
    held = alloc.solve(coned)
    assert held.status is AllocationStatus.OPTIMAL
    assert coned.carrier_miss(held.forces).max() <= 1e-6
    assert alloc.builds == 1  # the same Problem: the cone is vacuous without a carrier_tilt
    clarabel = make_allocator("socp:cone=inscribed").solve(coned)
    assert held.objective == pytest.approx(clarabel.objective, rel=1e-6)
