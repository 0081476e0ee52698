"""The prioritised wrench: exact answers unchanged when feasible; when not, the force residual
is zero where the force alone is achievable and the torque residual is minimised, in every
allocator, against a brute-force multi-start reference over the same hard set."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from allocation import AllocationError, AllocationStatus, inscribed_cones, make_allocator
from allocation.qp import QPAllocator
from tests.strategies import LOAD_WEIGHT, feasible_problems, paper_problem

SPECS = ["sqp", "socp:cone=inscribed", "socp:cone=linearized", "qp:backend=osqp",
         "qp:backend=daqp", "pinv"]
CUT = np.array([False, True, True, True])

# (name, problem keywords) of wrenches the exact programs cannot meet
INFEASIBLE = {
    # rope 1 cut: the centre of mass lies over the p2-p4 diagonal; the weight is liftable,
    # a moment about that diagonal is not (within the bound)
    "cut_hover": dict(torque=(1.0, -0.5, 0.0), max_force=20.0, active=CUT),
    "cut_tilted": dict(force=(3.0, -2.0, LOAD_WEIGHT), torque=(0.5, 0.0, 0.2),
                       eta=(0.05, -0.03, 0.2), max_force=20.0, active=CUT),
    # more than the four bounds can lift: the force itself is out of reach
    "overload": dict(force=(10.0, 0.0, 100.0), torque=(1.0, -2.0, 0.0), max_force=20.0),
}


def hard_set(spec: str, problem):
    """``(ineq(F) >= 0 rows, description)`` of the allocator's hard constraints on the ropes in
    service ``F`` ``(k, 3)``, written independently of the allocators' code."""
    act = np.flatnonzero(problem.mask)
    bounds = problem.bounds[act]
    rows = []
    if spec in ("sqp", "socp:cone=linearized"):  # the penalty passes reach the exact set
        unit = problem.axes[act] / problem.axis_norms[act, None]
        keep = 1.0 - (problem.sphere_radius / problem.axis_norms[act]) ** 2
        rows.append(lambda f: keep * (f * f).sum(1) - ((f * unit).sum(1)) ** 2)  # (12)
        rows.append(lambda f: f[:, 2])  # (13)
    elif spec.startswith("socp"):
        cones = inscribed_cones(problem)
        d, cos_g = cones.axes[act], np.cos(cones.half_angles[act])
        rows.append(lambda f: (f * d).sum(1))
        rows.append(lambda f: ((f * d).sum(1)) ** 2 - cos_g**2 * (f * f).sum(1))
        rows.append(lambda f: f[:, 2])
    elif spec.startswith("qp"):
        data = QPAllocator(backend=spec.split("=")[1]).data(problem)
        faces, caps, tops = data.faces[act], data.caps[act], data.cap_bounds[act]
        rows.append(lambda f: np.einsum("kfj,kj->kf", faces, f).ravel())
        if caps.shape[1]:
            rows.append(lambda f: (tops - np.einsum("kcj,kj->kc", caps, f)).ravel())
        bounds = np.full(act.size, np.inf)  # the caps are the qp's bound
    finite = np.isfinite(bounds)
    if finite.any():
        rows.append(lambda f: bounds[finite] ** 2 - (f[finite] ** 2).sum(1))

    def ineq(x):
        f = x.reshape(-1, 3)
        return np.concatenate([np.atleast_1d(r(f)) for r in rows])

    return ineq


def reference(spec: str, problem, starts: int = 12, seed: int = 0):
    """Lexicographic least residuals ``(|force miss|, |torque miss|)`` by SLSQP from many
    random starts (scipy's public ``minimize``)."""
    rng = np.random.default_rng(seed)
    act = np.flatnonzero(problem.mask)
    k = act.size
    arms = problem.arms[act]
    ineq = hard_set(spec, problem)
    axes = inscribed_cones(problem).axes[act]
    cap = float(np.where(np.isfinite(problem.bounds[act]), problem.bounds[act], 60.0).min())

    def force_res(x):
        return x.reshape(k, 3).sum(0) - problem.force

    def torque_res(x):
        return np.cross(arms, x.reshape(k, 3)).sum(0) - problem.torque

    cons = [{"type": "ineq", "fun": ineq}]
    best1 = []
    for _ in range(starts):
        dirs = axes + 0.3 * rng.standard_normal((k, 3))
        x0 = (dirs / np.linalg.norm(dirs, axis=1)[:, None]
              * rng.uniform(0.05, 0.9, (k, 1)) * cap).ravel()
        res = minimize(lambda x: force_res(x) @ force_res(x), x0, method="SLSQP",
                       constraints=cons, options={"ftol": 1e-14, "maxiter": 500})
        if ineq(res.x).min() > -1e-6:
            best1.append((float(np.linalg.norm(force_res(res.x))), res.x))
    best1.sort(key=lambda item: item[0])
    force_miss = best1[0][0]
    target = problem.force if force_miss < 1e-5 * max(1.0, np.abs(problem.force).max()) \
        else best1[0][1].reshape(k, 3).sum(0)
    cons2 = cons + [{"type": "eq", "fun": lambda x: x.reshape(k, 3).sum(0) - target}]
    torque_miss = np.inf
    for _, x0 in best1[:6]:
        res = minimize(lambda x: torque_res(x) @ torque_res(x), x0, method="SLSQP",
                       constraints=cons2, options={"ftol": 1e-14, "maxiter": 500})
        ok = ineq(res.x).min() > -1e-6 and np.abs(
            res.x.reshape(k, 3).sum(0) - target).max() < 1e-6
        if ok:
            torque_miss = min(torque_miss, float(np.linalg.norm(torque_res(res.x))))
    return force_miss, torque_miss


@functools.cache
def _reference(kind: str, case: str) -> tuple[float, float]:
    """``reference`` once per hard set (both socp cones start on the inscribed set; both qp
    backends share the polyhedral one) and case."""
    spec = {"qp": "qp:backend=daqp"}.get(kind, kind)
    problem = paper_problem(**INFEASIBLE[case], tie_break=0.01, priority="force-first")
    return reference(spec, problem)


@pytest.mark.parametrize("case", sorted(INFEASIBLE))
@pytest.mark.parametrize("spec", SPECS)
def test_prioritised_wrench_matches_a_brute_force_reference(spec, case):
    problem = paper_problem(**INFEASIBLE[case], tie_break=0.01, priority="force-first")
    answer = make_allocator(spec).solve(problem)
    # the penalty passes of socp:cone=linearized reach the exact set
    kind = "sqp" if spec == "socp:cone=linearized" else spec.split(":")[0]
    ref_force, ref_torque = _reference(kind, case)
    force_miss = float(np.linalg.norm(answer.residual_force))
    torque_miss = float(np.linalg.norm(answer.residual_torque))
    tol = 2e-3 * max(1.0, float(np.abs(problem.wrench).max()))
    assert answer.usable
    if case == "overload" or spec.startswith(("socp:cone=inscribed", "qp")):  # out of reach
        assert ref_force > tol or ref_torque > tol
    if ref_force <= tol and ref_torque <= tol:  # this allocator's set can meet it exactly
        assert answer.found, answer.message
        assert np.abs(answer.residual).max() <= tol
        return
    assert answer.status is AllocationStatus.DEGRADED, answer.message
    assert not answer.found
    if spec == "socp:cone=linearized":
        # its residual phases solve one program over the tangent cones at its start: no
        # better than the exact set, no worse than the inscribed cones inside them
        low_force, low_torque = ref_force, ref_torque
        ref_force, ref_torque = reference("socp:cone=inscribed", problem)
        assert force_miss >= low_force - tol
        assert force_miss <= ref_force + tol, (force_miss, ref_force)
        if force_miss >= ref_force - tol:  # the same force phase: compare the torques
            assert torque_miss <= ref_torque + tol, (torque_miss, ref_torque)
        assert torque_miss >= low_torque - tol or force_miss > low_force + tol
        assert hard_set("sqp", problem)(answer.forces[problem.mask].ravel()).min() >= -tol
        return
    if ref_force <= tol:
        assert force_miss <= 1e-6 * max(1.0, np.abs(problem.force).max()), answer.message
    else:
        assert force_miss == pytest.approx(ref_force, rel=1e-3, abs=tol)
    assert torque_miss <= ref_torque + tol, (torque_miss, ref_torque)
    assert torque_miss >= ref_torque - tol, (torque_miss, ref_torque)
    # every hard constraint holds
    assert hard_set(spec, problem)(answer.forces[problem.mask].ravel()).min() >= -tol
    assert np.all(answer.forces[~problem.mask] == 0.0)


FEASIBLE = {
    "hover": dict(),
    "tilted": dict(force=(2.0, -1.0, LOAD_WEIGHT), torque=(0.3, -0.2, 0.1),
                   eta=(0.05, 0.02, 0.4), max_force=30.0),
}


@pytest.mark.parametrize("case", sorted(FEASIBLE))
@pytest.mark.parametrize("spec", SPECS)
def test_a_feasible_wrench_gets_the_same_answer_with_or_without_priority(spec, case):
    exact = make_allocator(spec).solve(paper_problem(**FEASIBLE[case], tie_break=0.01))
    prior = make_allocator(spec).solve(paper_problem(**FEASIBLE[case], tie_break=0.01,
                                                     priority="force-first"))
    assert exact.found and prior.status is exact.status
    np.testing.assert_array_equal(prior.forces, exact.forces)


@pytest.mark.parametrize("spec", SPECS)
def test_without_priority_an_infeasible_wrench_stays_infeasible(spec):
    problem = paper_problem(**INFEASIBLE["overload"])
    answer = make_allocator(spec).solve(problem)
    assert answer.status is AllocationStatus.INFEASIBLE
    assert not answer.usable


def test_degraded_status_reports_the_residual_wrench_and_becomes_the_warm_start():
    problem = paper_problem(**INFEASIBLE["cut_hover"], priority="force-first")
    allocator = make_allocator("socp")
    answer = allocator.solve(problem)
    assert answer.status is AllocationStatus.DEGRADED
    assert answer.status.value == "degraded" and answer.usable and not answer.found
    np.testing.assert_allclose(answer.residual, problem.residual(answer.forces))
    np.testing.assert_allclose(np.r_[answer.residual_force, answer.residual_torque],
                               answer.residual)
    assert np.linalg.norm(answer.residual_torque) > 0.1  # the nominal attitude is out of reach
    assert "degraded" in answer.message
    np.testing.assert_array_equal(allocator.previous, answer.forces)


@pytest.mark.parametrize("value", ["torque-first", "", None, 1])
def test_a_bad_priority_raises_the_allocation_error_naming_the_field(value):
    with pytest.raises(AllocationError, match="priority") as info:
        paper_problem(priority=value)
    assert info.value.field == "priority"


# a sample of a failure run (rope 1 cut, 12 N bound, the load tilted): the force is out of
# reach and the closest force lies on the edge of what the three ropes can produce
EDGE = dict(
    rotation=[[0.9540027649691445, -0.1374541019985766, 0.266430280326753],
              [0.046662873216659254, 0.9459493419252286, 0.32093989900664116],
              [-0.2961440539575179, -0.2937451486492874, 0.90885229105208]],
    force=[0.08176172176261123, -0.2961078157024154, 29.52457978800128],
    torque=[9.677503629616336, -3.726704328960254, 7.545588740578353])


@pytest.mark.parametrize("spec", SPECS)
def test_a_closest_force_on_the_edge_of_reach_gives_bounded_forces(spec):
    from allocation import AllocationProblem
    from tests.strategies import PAPER_SPHERE_HEIGHT, PAPER_SPHERE_RADIUS, PAPER_TIE_POINTS

    problem = AllocationProblem(PAPER_TIE_POINTS, EDGE["rotation"], EDGE["force"],
                                EDGE["torque"], PAPER_SPHERE_HEIGHT, PAPER_SPHERE_RADIUS,
                                max_force=12.0, active=CUT, tie_break=0.01,
                                priority="force-first")
    answer = make_allocator(spec).solve(problem)
    assert answer.status is AllocationStatus.DEGRADED, answer.message
    assert np.linalg.norm(answer.forces, axis=1).max() <= 12.0 * (1 + 1e-4)
    if spec != "pinv":  # within (12)-(13) the force is about 4 N short; pinv ignores them
        assert 1.0 < np.linalg.norm(answer.residual_force) < 10.0


@pytest.mark.parametrize("spec", ["sqp", "socp:cone=linearized", "qp:backend=daqp", "pinv"])
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=feasible_problems(n_choices=(4, 6), with_bounds=True, with_inactive=True))
def test_random_feasible_wrenches_get_the_exact_answer_under_either_priority(spec, case):
    problem, _ = case
    prior = dataclasses.replace(problem, priority="force-first")
    exact = make_allocator(spec).solve(problem)
    answer = make_allocator(spec).solve(prior)
    assert answer.status is exact.status
    np.testing.assert_array_equal(answer.forces, exact.forces)


@pytest.mark.parametrize("spec", SPECS)
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1))
def test_any_wrench_gets_a_usable_answer_within_the_hard_set(spec, seed):
    """Random attitudes, wrenches (net downward ones too), bounds and ropes out of service."""
    from allocation import AllocationProblem
    from dynamics.rotations import rotation
    from tests.strategies import PAPER_SPHERE_HEIGHT, PAPER_SPHERE_RADIUS, PAPER_TIE_POINTS

    rng = np.random.default_rng(seed)
    eta = np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(-np.pi, np.pi)]
    force = np.r_[rng.normal(0.0, 8.0, 2), rng.uniform(-5.0, 80.0)]
    try:
        problem = AllocationProblem(PAPER_TIE_POINTS, rotation(eta), force,
                                    rng.normal(0.0, 5.0, 3), PAPER_SPHERE_HEIGHT,
                                    PAPER_SPHERE_RADIUS, float(rng.choice([10.0, 20.0, 40.0])),
                                    rng.random(4) > 0.3, 0.01, priority="force-first")
    except AllocationError:  # a tie point inside the sphere at this attitude
        return
    answer = make_allocator(spec).solve(problem)
    assert answer.usable, answer.message
    viol = answer.violations
    worst = max(viol.bound, viol.inactive) if spec == "pinv" else viol.inequality
    assert worst <= 1e-3 * max(1.0, float(np.abs(problem.wrench).max()))
    # never further from the force asked than no force at all
    assert np.linalg.norm(answer.residual_force) <= np.linalg.norm(force) * (1 + 1e-5) + 1e-6


def random_degraded_problem(seed: int):
    """The random wrench of ``test_any_wrench_gets_a_usable_answer_within_the_hard_set``."""
    from allocation import AllocationProblem
    from dynamics.rotations import rotation
    from tests.strategies import PAPER_SPHERE_HEIGHT, PAPER_SPHERE_RADIUS, PAPER_TIE_POINTS

    rng = np.random.default_rng(seed)
    eta = np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(-np.pi, np.pi)]
    force = np.r_[rng.normal(0.0, 8.0, 2), rng.uniform(-5.0, 80.0)]
    return AllocationProblem(PAPER_TIE_POINTS, rotation(eta), force, rng.normal(0.0, 5.0, 3),
                             PAPER_SPHERE_HEIGHT, PAPER_SPHERE_RADIUS,
                             float(rng.choice([10.0, 20.0, 40.0])), rng.random(4) > 0.3, 0.01,
                             priority="force-first")


def test_a_residual_phase_osqp_cannot_finish_is_finished_by_the_active_set_solver():
    """One of 8000 random cases of the test above, where OSQP ran out of iterations in the
    force phase and the answer was lost; the phase is retried with DAQP."""
    problem = random_degraded_problem(4571)
    answer = make_allocator("qp:backend=osqp").solve(problem)
    assert answer.usable, answer.message
    assert "force residual (after force residual by qpsolvers/osqp" in answer.message
    assert "by qpsolvers/daqp: solved" in answer.message
    assert answer.violations.inequality <= 1e-3 * max(1.0, float(np.abs(problem.wrench).max()))


@pytest.mark.parametrize("seed", [0, 25, 36])
def test_a_torque_phase_daqp_calls_infeasible_is_finished_by_the_interior_point_solver(seed):
    """Random cases of the test above (about 1 in 20) where DAQP called the torque phase
    infeasible from the force phase's own (feasible) answer, and the answer left the torque
    residual where the force phase had it: the phase is retried with Clarabel, and the torque
    residual is the brute-force reference's."""
    problem = random_degraded_problem(seed)
    answer = make_allocator("qp:backend=daqp").solve(problem)
    assert answer.status is AllocationStatus.DEGRADED, answer.message
    assert "torque residual (after torque residual by qpsolvers/daqp" in answer.message
    assert "by qpsolvers/clarabel" in answer.message
    ref_force, ref_torque = reference("qp:backend=daqp", problem)
    tol = 2e-3 * max(1.0, float(np.abs(problem.wrench).max()))
    assert float(np.linalg.norm(answer.residual_force)) == pytest.approx(ref_force, abs=tol)
    assert float(np.linalg.norm(answer.residual_torque)) <= ref_torque + tol
    assert hard_set("qp:backend=daqp", problem)(answer.forces[problem.mask].ravel()).min() >= -tol
