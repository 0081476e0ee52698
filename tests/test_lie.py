"""The ropes' lie (``AllocationProblem.lying``, ``lie_weight``): the convex term that prices each
force's part across the direction its rope lies along. Every allocator that takes it (sqp, socp
on Clarabel, qp) minimises it with its own program, checked against a brute-force reference
where no constraint but (10) is active; without it nothing changes; bad inputs raise the
allocation error naming the field; a loop uses it when ``allocation.lie_weight`` is given."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from allocation import AllocationError, AllocationProblem, make_allocator
from studies.errors import ScenarioError
from studies.loop.closed_loop import simulate
from studies.scenario import Scenario
from tests.strategies import LOAD_WEIGHT, inner_forces, paper_problem

SIDEWAYS = dict(force=(1.5, -1.0, LOAD_WEIGHT + 2.0), torque=(0.4, -0.3, 0.2), tie_break=1.0)


def _lying(problem: AllocationProblem) -> np.ndarray:
    """Directions strictly inside every allocator's cone, unlike the ones (14) picks."""
    weights = np.zeros((problem.n, 9))
    weights[:, 0] = 1.0
    weights[np.arange(problem.n), 1 + 2 * np.arange(problem.n)] = 0.6
    return inner_forces(problem, weights, faces=8, shrink=0.5)


def _across(problem: AllocationProblem, forces: np.ndarray) -> float:
    u = problem.lying
    return float(np.linalg.norm(forces - np.einsum("ij,ij->i", forces, u)[:, None] * u))


def _reference(problem: AllocationProblem, quadratic: np.ndarray | None = None) -> np.ndarray:
    """argmin of the cost subject to (10) only, by SLSQP from many starts: (14) with the
    tie-break (``quadratic`` None), or ``sum_i quadratic_i |F_i|^2``, plus the lie term."""
    blocks = problem.lie_blocks()
    matrix, wrench = problem.equality_matrix, problem.wrench

    def cost(x):
        f = x.reshape(-1, 3)
        lie = 0.5 * np.einsum("ki,kij,kj->", f, blocks, f)
        sq = np.einsum("ij,ij->i", f, f)
        if quadratic is None:
            return np.sqrt(sq + 1e-12).sum() + 0.5 * problem.tie_break * sq.sum() + lie
        return float(quadratic @ sq) + lie

    best = None
    for seed in range(4):
        start = np.random.default_rng(seed).normal(size=3 * problem.n) + np.tile(
            [0.0, 0.0, 8.0], problem.n)
        got = minimize(cost, start, method="SLSQP", tol=1e-12, options={"maxiter": 500},
                       constraints=[{"type": "eq", "fun": lambda x: matrix @ x - wrench}])
        if best is None or got.fun < best.fun:
            best = got
    return best.x.reshape(-1, 3)


@pytest.mark.parametrize("spec", ["sqp", "socp:cone=inscribed", "socp:cone=linearized",
                                  "qp:backend=daqp", "qp:backend=osqp"])
def test_every_allocator_minimises_the_lie_term_with_its_own_cost(spec):
    plain = paper_problem(**SIDEWAYS)
    problem = paper_problem(**SIDEWAYS, lying=_lying(plain), lie_weight=5.0)
    allocator = make_allocator(spec)
    without = np.asarray(make_allocator(spec).solve(plain).forces)
    got = allocator.solve(problem)
    assert got.status.found, got.message
    forces = np.asarray(got.forces)
    quadratic = None
    if spec.startswith("qp"):
        quadratic = allocator.data(problem).weights
    reference = _reference(problem, quadratic)
    assert np.all(problem.sphere_miss(reference) < -1e-3)  # (12) is not active there
    assert np.allclose(forces, reference, atol=2e-3), (forces, reference)
    assert np.abs(problem.residual(forces)).max() < 1e-6
    assert _across(problem, forces) < 0.9 * _across(problem, without)


def test_a_problem_without_the_lie_term_is_unchanged():
    plain = paper_problem(**SIDEWAYS)
    zero = paper_problem(**SIDEWAYS, lying=_lying(plain), lie_weight=0.0)
    assert plain.lie_blocks() is None and zero.lie_blocks() is None
    forces = np.asarray(make_allocator("sqp").solve(plain).forces)
    assert zero.cost(forces) == plain.cost(forces)
    for spec in ("sqp", "socp", "qp:backend=daqp"):
        a = np.asarray(make_allocator(spec).solve(plain).forces)
        b = np.asarray(make_allocator(spec).solve(zero).forces)
        assert np.array_equal(a, b)


def test_the_lie_follows_the_update_path_and_is_zero_for_ropes_out_of_service():
    plain = paper_problem(**SIDEWAYS, lie_weight=2.0)
    assert plain.lie_blocks() is None  # a weight without directions: no term
    lying = _lying(plain)
    moved = plain.updated(plain.rotation, plain.force, plain.torque,
                          np.array([True, True, True, False]), 3.0 * lying)
    blocks = moved.lie_blocks()
    u = lying / np.linalg.norm(lying, axis=1)[:, None]
    assert np.allclose(moved.lying, u)
    assert np.allclose(blocks[:3], 2.0 * (np.eye(3) - np.einsum("ki,kj->kij", u, u))[:3])
    assert np.all(blocks[3] == 0.0)


@pytest.mark.parametrize("field, value", [("lie_weight", -1.0), ("lie_weight", float("nan")),
                                          ("lying", np.ones((3, 3))),
                                          ("lying", np.zeros((4, 3)))])
def test_bad_lie_inputs_raise_the_allocation_error_naming_the_field(field, value):
    kwargs = {"lying": np.tile([0.0, 0.0, 1.0], (4, 1)), "lie_weight": 1.0, field: value}
    with pytest.raises(AllocationError, match=field):
        paper_problem(**kwargs)
    if field == "lying":
        good = paper_problem(lie_weight=1.0)
        with pytest.raises(AllocationError, match="lying"):
            good.updated(good.rotation, good.force, good.torque, None, value)


def test_a_loop_allocates_with_the_ropes_lie_only_when_given_a_weight():
    paper = Scenario.paper()
    elastic = paper.with_values({"rope.model": "elastic", "simulation.duration": 2.0})
    assert paper.allocation.lie_weight == 0.0 and elastic.allocation.lie_weight == 0.0
    with pytest.raises(ScenarioError, match="allocation.lie_weight"):
        paper.with_values({"allocation.lie_weight": -1.0})
    runs = {}
    for weight in (0.0, 1.0):
        ts = simulate(elastic.with_values({"allocation.lie_weight": weight}), "sqp").timeseries
        runs[weight] = ts[[c for c in ts.columns if c.startswith("F")]].to_numpy()
    # the start places the ropes along its answer, so the first sample's lie costs nothing;
    # in intact flight the quad-rotors keep the ropes along the answers, and the lie moves
    # them by little (1.4e-4 N in 2 s here), but it does move them
    change = np.abs(runs[0.0] - runs[1.0])
    assert change[0].max() < 1e-8
    assert 1e-6 < change.max() < 1e-2
