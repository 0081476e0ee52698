"""The "qp" allocator: polyhedral inner cones, linear caps, OSQP / DAQP / qpsolvers backends.

Tolerances. Equality (10) and every inequality are checked against OSQP's own primal
criterion ``eps_abs + eps_rel * max(|wrench|_inf, max_i |F_i|)`` (with the defaults
``eps_abs = eps_rel = 1e-6``); with polishing OSQP is usually exact to ~1e-12, and DAQP
(an active-set method) always is. Constraint sets nest: polyhedral cone inside the
inscribed cone inside the ORIGINAL (12)/(13) set, so the original constraints hold to the
same tolerance.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from allocation import AllocationError, AllocationProblem, AllocationStatus, make_allocator
from allocation.cones import cone_generators, inscribed_cones, polyhedral_faces
from allocation.qp import QPAllocator, cone_table
from allocation.qp_osqp import OSQPBackend
from dynamics.rotations import rotation
from tests.strategies import (
    LOAD_WEIGHT,
    PAPER_SPHERE_HEIGHT,
    PAPER_SPHERE_RADIUS,
    feasible_problems,
    paper_problem,
    rectangle_tie_points,
)

DIRECT = ("osqp", "daqp")
EPS = 1e-6
FAST = settings(max_examples=25, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])


def tolerance(problem: AllocationProblem, forces: np.ndarray) -> float:
    """OSQP's primal residual criterion for the default tolerances."""
    scale = max(float(np.abs(problem.wrench).max()), float(np.linalg.norm(forces, axis=1).max()))
    return EPS + EPS * scale


def random_problem(rng: np.random.Generator, n: int, spread: float = 6.0) -> AllocationProblem:
    """Tie points anywhere around (and far from) the sphere, a random attitude."""
    while True:
        tie = rng.uniform(-spread, spread, size=(n, 3))
        tie[:, 2] = rng.uniform(-1.0, spread, size=n)
        eta = np.r_[rng.uniform(-0.5, 0.5, 2), rng.uniform(-np.pi, np.pi)]
        special = rng.uniform()
        if special < 0.15:
            tie[0] = (0.0, 0.0, 0.2)  # a_0 vertical: inscribed_cones' fallback direction
            eta[:2] = 0.0
        elif special < 0.3:
            tie[0] = (20.0, 0.0, 4.0)  # a_0 horizontal, far: a nearly vertical cone axis
            eta[:2] = 0.0
        try:
            problem = AllocationProblem(tie, rotation(eta), [0, 0, 1.0], [0, 0, 0],
                                        PAPER_SPHERE_HEIGHT, PAPER_SPHERE_RADIUS)
            inscribed_cones(problem)
        except AllocationError:
            continue
        return problem


def polytope(allocator: QPAllocator, problem: AllocationProblem):
    """The QP's own constraint rows: ``faces (n, F, 3)``, ``caps (n, c, 3)``, ``(n, c)``."""
    data = allocator.data(problem)
    return data.faces, data.caps, data.cap_bounds


def in_polytope(allocator: QPAllocator, problem: AllocationProblem, forces: np.ndarray,
                tol: float) -> bool:
    faces, caps, bounds = polytope(allocator, problem)
    face_ok = np.einsum("ikj,ij->ik", faces, forces) >= -tol
    cap_ok = np.einsum("ikj,ij->ik", caps, forces) <= bounds + tol
    return bool(face_ok.all() and cap_ok.all())


# -- geometry ------------------------------------------------------------------------------
@pytest.mark.parametrize("faces", [3, 8, 13])
@pytest.mark.parametrize("n", [1, 4, 8, 12])  # n <= 8: Python-float path, n > 8: numpy path
def test_closed_form_faces_equal_the_cones_module(faces, n):
    rng = np.random.default_rng(100 * faces + n)
    allocator = QPAllocator(faces=faces)
    vertical_axes = 0
    for _ in range(40):
        problem = random_problem(rng, n)
        cones = inscribed_cones(problem)
        vertical_axes += int(np.any(np.hypot(cones.axes[:, 0], cones.axes[:, 1]) <= 1e-9))
        table = cone_table(problem, np.cos(np.pi / faces))
        np.testing.assert_allclose(table[:, :3], cones.axes, atol=1e-12)
        np.testing.assert_allclose(table[:, 15], cones.half_angles, atol=1e-12)
        np.testing.assert_allclose(allocator.data(problem).faces,
                                   polyhedral_faces(cones, faces), atol=1e-12)
    assert vertical_axes > 0  # the frame built from e1 rather than e3 was exercised


@pytest.mark.parametrize("faces", [3, 8, 13])
def test_a_face_not_a_ray_is_centred_on_the_cones_most_vertical_ray(faces):
    rng = np.random.default_rng(faces)
    leaning = 0
    for _ in range(40):
        problem = random_problem(rng, 4)
        cones = inscribed_cones(problem)
        rays = cone_generators(cones, faces)  # (n, faces, 3)
        d, gamma = cones.axes, cones.half_angles
        lean = np.hypot(d[:, 0], d[:, 1]) > 1e-6
        leaning += int(lean.sum())
        # the most vertical ray on each cone's surface: d turned by gamma toward e3
        up = np.array([0.0, 0.0, 1.0]) - d[:, 2:3] * d
        up /= np.maximum(np.linalg.norm(up, axis=1), 1e-300)[:, None]
        top = np.cos(gamma)[:, None] * d + np.sin(gamma)[:, None] * up
        middle = rays[:, 0] + rays[:, 1]
        middle /= np.linalg.norm(middle, axis=1)[:, None]
        # face 0's bisector lies in the plane of the axis and that ray, on its side
        np.testing.assert_allclose(np.einsum("ij,ij->i", np.cross(d, top), middle)[lean], 0.0,
                                   atol=1e-12)
        assert np.all(np.einsum("ij,ij->i", middle, top)[lean] > np.cos(gamma[lean]))
        # and no ray is as vertical as that ray (only the two of face 0 come closest)
        assert np.all(rays[lean, :, 2] < top[lean, None, 2] - 1e-12)
    assert leaning > 0


def test_qp_rope_directions_turn_smoothly_through_a_sign_change_of_the_wrench():
    """A rope that spends the least force sits mid-face on its polygon, so a small sideways
    force slides it along that face: its direction changes linearly through zero, with no
    kink (a ray there would hold the rope and let it off to one face or the other)."""
    base = paper_problem()
    allocator = make_allocator("qp:backend=daqp")
    sideways = np.linspace(-0.2, 0.2, 9)
    directions = []
    for fy in sideways:
        problem = AllocationProblem(base.tie_points, base.rotation,
                                    base.force + np.array([0.0, fy, 0.0]), base.torque,
                                    base.sphere_height, base.sphere_radius)
        forces = np.asarray(allocator.solve(problem).forces)
        directions.append(forces / np.linalg.norm(forces, axis=1)[:, None])
    step = np.diff(np.array(directions), axis=0)  # (8, n, 3): equal sideways steps
    moved = np.linalg.norm(step, axis=2)
    assert np.all(moved.max(axis=0) > 1e-5)  # every rope turns with the sideways force
    # ... at the same rate on both sides of zero (a kink would change the step there)
    np.testing.assert_allclose(step, np.broadcast_to(step[0], step.shape), atol=0.02 * moved.max())


@pytest.mark.parametrize("cap", ["plane", "tent"])
def test_cap_implies_the_bound_inside_the_polyhedral_cone(cap):
    rng = np.random.default_rng(7)
    allocator = QPAllocator(cap=cap, faces=8)
    bound = 10.0
    for _ in range(5):
        base = random_problem(rng, 3)
        problem = AllocationProblem(base.tie_points, base.rotation, [0, 0, 1.0], [0, 0, 0],
                                    PAPER_SPHERE_HEIGHT, PAPER_SPHERE_RADIUS, max_force=bound)
        faces, caps, bounds = polytope(allocator, problem)
        points = rng.uniform(-1.2 * bound, 1.2 * bound, size=(40000, 3))
        for i in range(problem.n):
            inside = np.all(points @ faces[i].T >= 0, axis=1) & np.all(
                points @ caps[i].T <= bounds[i], axis=1)
            assert inside.sum() > 50
            assert np.linalg.norm(points[inside], axis=1).max() <= bound * (1 + 1e-12)
        # the cap is not needlessly conservative: the rays, scaled to the bound, touch it
        rays = bound * cone_generators(inscribed_cones(problem), 8)  # (n, 8, 3)
        worst = np.einsum("ikj,ilj->ikl", caps, rays).max(axis=2) - bounds
        np.testing.assert_allclose(worst, 0.0, atol=1e-9)


def test_tent_reaches_the_bound_along_the_axis_and_the_plane_does_not():
    problem = paper_problem(max_force=10.0)
    cones = inscribed_cones(problem)
    along_axis = 10.0 * cones.axes
    tent = QPAllocator(cap="tent")
    plane = QPAllocator(cap="plane")
    assert in_polytope(tent, problem, along_axis, 1e-9)
    assert not in_polytope(plane, problem, along_axis, 1e-9)
    assert in_polytope(plane, problem, along_axis * np.cos(cones.half_angles)[:, None], 1e-9)


# -- feasible wrenches ---------------------------------------------------------------------
@pytest.mark.parametrize("backend", DIRECT)
@pytest.mark.parametrize("cap", ["plane", "tent"])
@FAST
@given(case=feasible_problems(n_choices=(4, 8), with_bounds=True, with_inactive=True),
       faces=st.sampled_from([8, 12, 16]))
def test_feasible_wrench_solved_inside_every_constraint_set(backend, cap, case, faces):
    problem, known = case
    allocator = QPAllocator(backend=backend, faces=faces, cap=cap)
    # the strategy's forces lie in a cone 0.9 times narrower than the inscribed one, so inside
    # any polygon with cos(pi / faces) >= 0.9 (faces >= 7); the linear cap may cut them off
    faces_rows, _, _ = polytope(allocator, problem)
    assert np.all(np.einsum("ikj,ij->ik", faces_rows, known) >= -1e-9)
    assume(in_polytope(allocator, problem, known, 0.0))

    result = allocator.solve(problem)
    forces = result.forces
    tol = tolerance(problem, forces)
    assert result.status is AllocationStatus.OPTIMAL, result.message
    assert np.abs(problem.residual(forces)).max() <= tol
    assert in_polytope(allocator, problem, forces, tol)
    viol = result.violations
    assert viol.sphere <= tol and viol.upward <= tol  # the ORIGINAL (12), (13)
    assert viol.bound <= tol
    assert np.all(forces[~problem.mask] == 0.0)
    assert result.cost == pytest.approx(float(np.sum(forces**2)), rel=1e-6, abs=1e-9)
    # the known forces are feasible, so the optimum costs no more than they do
    assert result.cost <= float(np.sum(known**2)) * (1 + 1e-6) + 1e-6


@FAST
@given(case=feasible_problems(n_choices=(4, 8), with_bounds=True, with_inactive=True),
       cap=st.sampled_from(["plane", "tent"]))
def test_osqp_and_daqp_agree(case, cap):
    problem, _ = case
    osqp_result = QPAllocator(backend="osqp", cap=cap).solve(problem)
    daqp_result = QPAllocator(backend="daqp", cap=cap).solve(problem)
    assert osqp_result.status is daqp_result.status
    assume(daqp_result.found)
    scale = max(1.0, float(np.abs(problem.wrench).max()))
    np.testing.assert_allclose(osqp_result.forces, daqp_result.forces, atol=1e-4 * scale)
    assert osqp_result.cost == pytest.approx(daqp_result.cost, rel=1e-5)


@FAST
@given(case=feasible_problems(n_choices=(4, 8), with_bounds=True),
       pair=st.sampled_from([(3, 6), (4, 8), (8, 16), (6, 18)]),
       cap=st.sampled_from(["plane", "tent"]))
def test_nested_polygons_more_faces_never_cost_more(case, pair, cap):
    problem, _ = case
    few, many = (QPAllocator(backend="daqp", faces=f, cap=cap).solve(problem) for f in pair)
    if few.found:
        assert many.found
        assert many.cost <= few.cost * (1 + 1e-9) + 1e-9


@pytest.mark.parametrize("backend", [*DIRECT, "clarabel"])
def test_weights_shift_force_away_from_heavily_weighted_ropes(backend):
    problem = paper_problem(force=(1.0, 0.5, LOAD_WEIGHT), torque=(0.3, -0.2, 0.1))
    plain = QPAllocator(backend=backend).solve(problem)
    heavy = QPAllocator(backend=backend, weights=[5.0, 1.0, 1.0, 1.0]).solve(problem)
    assert plain.found and heavy.found
    norms_plain = np.linalg.norm(plain.forces, axis=1)
    norms_heavy = np.linalg.norm(heavy.forces, axis=1)
    assert norms_heavy[0] < norms_plain[0]
    assert heavy.cost == pytest.approx(float(np.sum([5, 1, 1, 1] * norms_heavy**2)), rel=1e-6)
    assert np.abs(problem.residual(heavy.forces)).max() <= tolerance(problem, heavy.forces)


# -- infeasible wrenches and robustness ----------------------------------------------------
@pytest.mark.parametrize("backend", DIRECT)
def test_net_downward_force_is_infeasible(backend):
    result = QPAllocator(backend=backend).solve(paper_problem(force=(0.0, 0.0, -5.0)))
    assert result.status is AllocationStatus.INFEASIBLE
    assert np.all(np.isfinite(result.forces))


@pytest.mark.parametrize("backend", DIRECT)
@pytest.mark.parametrize("case", ["sideways", "torque"])
def test_solver_certifies_infeasibility_the_exact_test_misses(backend, case):
    if case == "sideways":  # 60 N sideways on 1 N of lift: no rope leans that far
        problem = paper_problem(force=(60.0, 0.0, 1.0))
        relaxed = None
    else:  # 80 N m of yaw with 12 N per rope
        problem = paper_problem(torque=(0.0, 0.0, 80.0), max_force=12.0)
        relaxed = paper_problem(torque=(0.0, 0.0, 80.0))
    assert problem.infeasibility_certificate() is None
    allocator = QPAllocator(backend=backend)
    result = allocator.solve(problem)
    assert result.status is AllocationStatus.INFEASIBLE, result.message
    assert result.message.startswith(backend)
    assert np.all(np.isfinite(result.forces))
    if relaxed is not None:  # the bound is what makes it infeasible
        assert allocator.solve(relaxed).status is AllocationStatus.OPTIMAL
    # and the allocator recovers on the next feasible sample
    assert allocator.solve(paper_problem()).status is AllocationStatus.OPTIMAL


@pytest.mark.parametrize("backend", DIRECT)
@settings(max_examples=30, deadline=None, derandomize=True)
@given(force=st.tuples(*[st.floats(-100, 100)] * 3), torque=st.tuples(*[st.floats(-60, 60)] * 3),
       eta=st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(-np.pi, np.pi)),
       bound=st.one_of(st.none(), st.floats(1.0, 50.0)))
def test_never_nan_whatever_the_wrench(backend, force, torque, eta, bound):
    try:
        problem = paper_problem(force=force, torque=torque, eta=eta, max_force=bound)
        inscribed_cones(problem)
    except AllocationError:
        assume(False)  # a tie point too close to the sphere: not a wrench question
    allocator = QPAllocator(backend=backend)
    for _ in range(2):  # twice: the second solve starts from the first one's state
        result = allocator.solve(problem)
        assert np.all(np.isfinite(result.forces))
        assert isinstance(result.status, AllocationStatus)
        assert np.isfinite(result.objective)


@pytest.mark.parametrize("backend", DIRECT)
def test_no_rope_in_service_and_no_wrench_gives_zero_forces(backend):
    problem = paper_problem(force=(0.0, 0.0, 0.0), active=np.zeros(4, dtype=bool))
    result = QPAllocator(backend=backend).solve(problem)
    assert result.status is AllocationStatus.OPTIMAL
    assert np.all(result.forces == 0.0)


# -- workspace -----------------------------------------------------------------------------
def slowly_varying(count: int, **kwargs) -> list[AllocationProblem]:
    return [paper_problem(force=(0.3 * np.sin(k / 5), 0.2, LOAD_WEIGHT),
                          torque=(0.1, 0.2 * np.cos(k / 7), 0.05),
                          eta=(0.05 * np.sin(k / 9), 0.03, 0.01 * k), **kwargs)
            for k in range(count)]


@pytest.mark.parametrize("backend", DIRECT)
def test_workspace_set_up_once_per_size_and_updated_across_samples(backend):
    allocator = QPAllocator(backend=backend)
    mask = np.array([True, True, True, False])
    for k, problem in enumerate(slowly_varying(12)):
        if backend == "osqp" and k == 6:  # a rope out of service keeps OSQP's pattern
            problem = paper_problem(active=mask)
        assert allocator.solve(problem).status is AllocationStatus.OPTIMAL
    if backend == "osqp":
        workspace = allocator._backend._workspace
        solver = workspace.solver
    assert allocator.setups == 1
    if backend == "osqp":
        allocator.solve(paper_problem(eta=(0.02, 0.0, 0.0)))
        assert allocator._backend._workspace is workspace
        assert workspace.solver is solver
    eight = AllocationProblem(rectangle_tie_points(8), np.eye(3), [0, 0, LOAD_WEIGHT],
                              [0, 0, 0], PAPER_SPHERE_HEIGHT, PAPER_SPHERE_RADIUS)
    assert allocator.solve(eight).found
    assert allocator.setups == 2
    allocator.reset()
    assert allocator.solve(eight).found
    assert allocator.setups == 3


@pytest.mark.parametrize("backend", DIRECT)
def test_rope_out_of_service_and_back_matches_fresh_solves(backend):
    mask = np.array([True, False, True, True])
    sequence = [paper_problem(active=mask), paper_problem(eta=(0.02, 0, 0)),
                paper_problem(eta=(0.0, 0.03, 0.1)), paper_problem(active=mask, max_force=30.0),
                paper_problem(max_force=30.0)]
    # a rope out of service leaves the opposite one slack, at its cone's apex, where all
    # its faces are active: OSQP's polishing fails there and the answer is ADMM's, accurate
    # to ~1e-4 of the wrench (residuals within eps); DAQP's active set is exact
    atol = 1e-4 * LOAD_WEIGHT if backend == "osqp" else 1e-9
    allocator = QPAllocator(backend=backend)
    for problem in sequence:
        kept = allocator.solve(problem)
        fresh = QPAllocator(backend=backend).solve(problem)
        assert kept.status is fresh.status is AllocationStatus.OPTIMAL
        np.testing.assert_allclose(kept.forces, fresh.forces, atol=atol)
        assert np.all(kept.forces[~problem.mask] == 0.0)


@pytest.mark.parametrize("bound", [None, 20.0])
def test_osqp_pattern_keeps_explicit_zeros(bound):
    # set up on a sample with a rope out of service: its entries are zero but stay in the
    # pattern, so later samples with the rope back fit the same workspace
    allocator = QPAllocator(backend="osqp", cap="tent")
    allocator.solve(paper_problem(active=np.array([False, True, True, True]), max_force=bound))
    workspace = allocator._backend._workspace
    n, faces = 4, 8
    caps = 0 if bound is None else faces
    assert workspace.nonzeros == 3 * n * (3 + faces + caps)
    back = paper_problem(eta=(0.01, 0.0, 0.0), max_force=bound)
    kept = allocator.solve(back)
    assert allocator._backend._workspace is workspace
    fresh = QPAllocator(backend="osqp", cap="tent").solve(back)
    np.testing.assert_allclose(kept.forces, fresh.forces, atol=1e-6)


def test_osqp_direct_calls_match_the_public_wrapper():
    allocator = QPAllocator(backend="osqp")
    direct, public = OSQPBackend(allocator.settings), OSQPBackend(allocator.settings, False)
    mask = np.array([True, True, False, True])
    problems = slowly_varying(6) + [paper_problem(active=mask), paper_problem(),
                                    paper_problem(force=(60.0, 0.0, 1.0)), paper_problem()]
    for problem in problems:
        data = allocator.data(problem)
        one, two = direct.solve(data, None), public.solve(data, None)
        assert one.status is two.status
        assert one.iterations == two.iterations
        if one.forces is not None:
            np.testing.assert_allclose(one.forces, two.forces, atol=1e-12)
            assert one.cost == pytest.approx(two.cost, rel=1e-12)
    assert direct._workspace.direct and not public._workspace.direct
    assert direct.setups == public.setups == 1


# -- options -------------------------------------------------------------------------------
@pytest.mark.parametrize(("option", "value"), [
    ("backend", "nope"), ("backend", 3), ("faces", 2), ("faces", 8.5), ("faces", True),
    ("weights", [1.0, -1.0]), ("weights", "1/x"), ("weights", [[1.0]]), ("weights", []),
    ("weights", [1.0, np.nan]), ("cap", "dome"), ("eps_abs", 0.0), ("eps_rel", float("nan")),
    ("eps_abs", True), ("max_iterations", 0), ("max_iterations", 10.5), ("polish", "yes"),
])
def test_bad_option_raises_naming_it(option, value):
    with pytest.raises(AllocationError) as info:
        QPAllocator(**{option: value})
    assert info.value.field == option


def test_weights_of_the_wrong_length_raise_at_solve():
    with pytest.raises(AllocationError) as info:
        QPAllocator(weights=[1.0, 2.0]).solve(paper_problem())
    assert info.value.field == "weights"


def test_labels_name_the_variant_and_rebuild_it():
    assert QPAllocator().label == "qp:backend=osqp,faces=8"
    custom = QPAllocator(backend="daqp", faces=6, weights=[1, 2.5, 1, 1], cap="tent",
                         eps_abs=1e-7, polish=False)
    assert custom.label == ("qp:backend=daqp,faces=6,weights=1/2.5/1/1,cap=tent,"
                            "eps_abs=1e-07,polish=False")
    rebuilt = make_allocator(custom.label)
    assert isinstance(rebuilt, QPAllocator)
    assert rebuilt.settings == custom.settings
    assert make_allocator("qp", backend="daqp").label == "qp:backend=daqp,faces=8"


# -- qpsolvers backends --------------------------------------------------------------------
@pytest.mark.parametrize("backend", ["proxqp", "clarabel", "highs", "scs", "qpsolvers.daqp",
                                     "qpsolvers.osqp"])
def test_qpsolvers_backends_agree_with_daqp(backend):
    problem = paper_problem(force=(1.0, -0.5, LOAD_WEIGHT), torque=(0.4, 0.2, -0.3),
                            eta=(0.1, -0.05, 0.4), max_force=12.0)
    reference = QPAllocator(backend="daqp").solve(problem)
    result = QPAllocator(backend=backend).solve(problem)
    assert result.status is AllocationStatus.OPTIMAL, result.message
    np.testing.assert_allclose(result.forces, reference.forces, atol=1e-3)
    assert result.violations.equality <= 1e-4


@pytest.mark.parametrize("backend", ["clarabel", "proxqp", "scs"])
def test_qpsolvers_backends_read_infeasibility_from_the_solver(backend):
    result = QPAllocator(backend=backend).solve(paper_problem(force=(60.0, 0.0, 1.0)))
    assert result.status is AllocationStatus.INFEASIBLE, result.message


def test_qpsolvers_rope_out_of_service_is_zero():
    mask = np.array([True, True, False, True])
    result = QPAllocator(backend="clarabel").solve(paper_problem(active=mask))
    reference = QPAllocator(backend="daqp").solve(paper_problem(active=mask))
    assert result.status is AllocationStatus.OPTIMAL
    assert np.all(result.forces[2] == 0.0)
    np.testing.assert_allclose(result.forces, reference.forces, atol=1e-4)


def test_paper_hover_is_symmetric():
    result = QPAllocator().solve(paper_problem())
    assert result.status is AllocationStatus.OPTIMAL
    np.testing.assert_allclose(result.forces[:, 2], LOAD_WEIGHT / 4, atol=1e-6)
    mags = np.linalg.norm(result.forces, axis=1)
    np.testing.assert_allclose(mags, mags[0], rtol=1e-6)
