"""AllocationProblem (10)-(13): validation, measures, the exact infeasibility certificate,
the inscribed cones, and the batch form of the violations."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from allocation import AllocationError, AllocationProblem, inscribed_cones
from allocation.cones import cone_generators, polyhedral_faces
from allocation.problem import batch_violations
from dynamics.rotations import rotation
from tests.strategies import (
    PAPER_SPHERE_HEIGHT,
    PAPER_SPHERE_RADIUS,
    PAPER_TIE_POINTS,
    feasible_problems,
    paper_problem,
)


@pytest.mark.parametrize("field, kwargs", [
    ("tie_points", {"tie_points": np.zeros((4, 2))}),
    ("tie_points", {"tie_points": [[np.nan, 0, 0]] * 4}),
    ("rotation", {"rotation": np.diag([1.0, 1.0, -1.0])}),
    ("rotation", {"rotation": 2 * np.eye(3)}),
    ("force", {"force": [0.0, 1.0]}),
    ("torque", {"torque": [0.0, np.inf, 0.0]}),
    ("sphere_radius", {"sphere_radius": 0.0}),
    ("sphere_height", {"sphere_height": "high"}),
    ("max_force", {"max_force": -1.0}),
    ("max_force", {"max_force": [1.0, 2.0]}),
    ("active", {"active": [1, 1, 1, 1]}),
    ("tie_break", {"tie_break": -1e-3}),
    ("tie_points[0]", {"sphere_radius": 4.5}),
])
def test_malformed_problem_raises_allocation_error_naming_the_field(field, kwargs):
    args = dict(tie_points=PAPER_TIE_POINTS, rotation=np.eye(3), force=[0, 0, 30.0],
                torque=[0, 0, 0.0], sphere_height=PAPER_SPHERE_HEIGHT,
                sphere_radius=PAPER_SPHERE_RADIUS)
    args.update(kwargs)
    with pytest.raises(AllocationError) as info:
        AllocationProblem(**args)
    assert info.value.field == field
    assert isinstance(info.value, ValueError)


def test_sphere_miss_is_zero_exactly_on_the_cone_of_12():
    problem = paper_problem()
    a = problem.axes[0] / problem.axis_norms[0]
    beta = np.arcsin(problem.sphere_radius / problem.axis_norms[0])
    side = np.cross(a, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    on_cone = 5.0 * (np.cos(beta) * -a + np.sin(beta) * np.cross(side, -a))
    forces = np.zeros((4, 3))
    forces[0] = on_cone
    assert problem.sphere_miss(forces)[0] == pytest.approx(0.0, abs=1e-12)
    # (12) as printed, with the square: <a, F>^2 <= |F|^2 (|a|^2 - r^2)
    lhs = (problem.axes[0] @ on_cone) ** 2
    rhs = (on_cone @ on_cone) * problem.cone_slack[0]
    assert lhs == pytest.approx(rhs, rel=1e-12)
    vertical = forces.copy()
    vertical[0] = [0.0, 0.0, 5.0]  # straight up: the line crosses the sphere above the load
    assert problem.sphere_miss(vertical)[0] > 1.0
    assert problem.line_clearance(vertical)[0] < 0.0


def test_certificate_proves_a_downward_force_and_an_overloaded_squad_infeasible():
    assert paper_problem(force=(0, 0, -1.0)).infeasibility_certificate() is not None
    assert paper_problem(max_force=5.0).infeasibility_certificate() is not None  # 20 N < 29.4 N
    none = np.zeros(4, dtype=bool)
    assert paper_problem(active=none).infeasibility_certificate() is not None
    assert paper_problem().infeasibility_certificate() is None


@settings(max_examples=40, deadline=None)
@given(feasible_problems(n_choices=(4, 8), max_tilt=0.3))
def test_inscribed_cone_lies_inside_the_original_feasible_set(case):
    problem, _ = case
    cones = inscribed_cones(problem)
    rays = cone_generators(cones, 48)  # (n, 48, 3) on the cone's surface
    for k in range(rays.shape[1]):
        assert problem.sphere_miss(rays[:, k]).max() <= 1e-9
        assert rays[:, k, 2].min() >= -1e-12
    normals = polyhedral_faces(cones, 8)
    inner = cone_generators(cones, 8)
    assert np.einsum("ikj,imj->ikm", normals, inner).min() >= -1e-12


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31), st.booleans())
def test_batch_violations_match_the_problem_sample_by_sample(seed, bounded):
    rng = np.random.default_rng(seed)
    k = 5
    etas = rng.uniform(-0.2, 0.2, size=(k, 3))
    rots = rotation(etas)
    forces = rng.normal(size=(k, 4, 3)) * 5.0
    wrenches = rng.normal(size=(k, 6)) * 10.0
    active = rng.uniform(size=(k, 4)) > 0.2
    max_force = 6.0 if bounded else None
    batch = batch_violations(PAPER_TIE_POINTS, rots, forces, wrenches, PAPER_SPHERE_HEIGHT,
                             PAPER_SPHERE_RADIUS, active, max_force)
    for j in range(k):
        problem = AllocationProblem(PAPER_TIE_POINTS, rots[j], wrenches[j, :3], wrenches[j, 3:],
                                    PAPER_SPHERE_HEIGHT, PAPER_SPHERE_RADIUS, max_force,
                                    active[j])
        one = problem.violations(forces[j]).as_dict()
        for name, value in one.items():
            assert batch[name][j] == pytest.approx(value, abs=1e-12), name


def test_tie_break_is_part_of_the_cost_not_of_the_papers_objective():
    forces = np.tile([1.0, 0.0, 7.0], (4, 1))
    plain, tied = paper_problem(), paper_problem(tie_break=0.01)
    assert plain.objective(forces) == tied.objective(forces)
    assert tied.cost(forces) == pytest.approx(plain.objective(forces) + 0.005 * 4 * 50.0)


def _paper_problem(rot: np.ndarray, force, torque, active=None) -> AllocationProblem:
    return AllocationProblem(PAPER_TIE_POINTS, rot, force, torque, PAPER_SPHERE_HEIGHT,
                             PAPER_SPHERE_RADIUS, 40.0, active, 0.01)


def test_updated_problem_equals_a_freshly_built_one():
    first = _paper_problem(np.eye(3), [0, 0, 30.0], [0, 0, 0])
    rot = rotation(np.array([0.1, -0.2, 0.7]))
    active = np.array([True, False, True, True])
    fresh = _paper_problem(rot, [1.0, -2.0, 31.0], [0.5, 0.1, -0.2], active)
    updated = first.updated(rot, np.array([1.0, -2.0, 31.0]), np.array([0.5, 0.1, -0.2]),
                            active)
    for name in ("rotation", "force", "torque", "arms", "axes", "axis_norms", "cone_slack",
                 "bounds", "mask", "wrench", "equality_matrix"):
        np.testing.assert_allclose(getattr(updated, name), getattr(fresh, name), rtol=0,
                                   atol=1e-14, err_msg=name)
        assert not getattr(updated, name).flags.writeable, name  # data, as a fresh one
    assert updated.all_active is False and updated.bounded is True and updated.defect is None
    assert first.mask.all()  # the original is untouched


_FIELDS = ("rotation", "force", "torque", "arms", "axes", "axis_norms", "cone_slack", "bounds",
           "mask", "wrench", "equality_matrix")


def test_a_problem_updated_into_a_spent_one_is_that_one_rewritten_as_a_fresh_one():
    first = _paper_problem(np.eye(3), [0, 0, 30.0], [0, 0, 0])
    spent = first.updated(rotation(np.array([0.2, 0.1, -0.3])), np.array([0.0, 1.0, 29.0]),
                          np.zeros(3))
    _ = spent.equality_matrix, spent.bounded  # cached for the old numbers
    rot = rotation(np.array([0.1, -0.2, 0.7]))
    active = np.array([True, False, True, True])
    fresh = _paper_problem(rot, [1.0, -2.0, 31.0], [0.5, 0.1, -0.2], active)
    again = first.updated(rot, np.array([1.0, -2.0, 31.0]), np.array([0.5, 0.1, -0.2]),
                          active, into=spent)
    assert again is spent
    for name in _FIELDS:
        np.testing.assert_allclose(getattr(again, name), getattr(fresh, name), rtol=0,
                                   atol=1e-14, err_msg=name)
        assert not getattr(again, name).flags.writeable, name
    assert again.all_active is False and again.active is again.mask and again.defect is None
    back = first.updated(np.eye(3), np.array([0, 0, 30.0]), np.zeros(3), into=again)
    assert back is again and back.all_active and back.active is None
    np.testing.assert_array_equal(back.equality_matrix, first.equality_matrix)
    assert first.mask.all()  # the problem updated from is untouched


def test_updated_leaves_alone_a_problem_it_did_not_make_and_one_it_refuses():
    first = _paper_problem(np.eye(3), [0, 0, 30.0], [0, 0, 0])
    other = _paper_problem(np.eye(3), [0, 0, 30.0], [0, 0, 0])
    foreign = other.updated(np.eye(3), np.array([0, 0, 20.0]), np.zeros(3))
    rot = rotation(np.array([0.1, -0.2, 0.7]))
    new = first.updated(rot, np.array([0, 0, 31.0]), np.zeros(3), into=foreign)
    assert new is not foreign and foreign.force[2] == 20.0
    assert first.updated(rot, np.array([0, 0, 31.0]), np.zeros(3), into=first) is not first
    with pytest.raises(AllocationError):
        first.updated(np.full((3, 3), np.nan), np.array([0, 0, 32.0]), np.zeros(3), into=new)
    np.testing.assert_array_equal(new.rotation, rot)
    assert new.force[2] == 31.0


@pytest.mark.parametrize("duplicate", [copy.copy, copy.deepcopy,
                                       lambda p: pickle.loads(pickle.dumps(p))])
def test_a_copy_of_an_updated_problem_is_not_rewritten_in_place(duplicate):
    first = _paper_problem(np.eye(3), [0, 0, 30.0], [0, 0, 0])
    spent = first.updated(np.eye(3), np.array([0, 0, 20.0]), np.zeros(3))
    twin = duplicate(spent)
    np.testing.assert_array_equal(twin.wrench, spent.wrench)
    new = first.updated(np.eye(3), np.array([0, 0, 31.0]), np.zeros(3), into=twin)
    assert new is not twin and twin.force[2] == 20.0 and spent.force[2] == 20.0
    assert new.force[2] == 31.0


@pytest.mark.parametrize("field, args", [
    ("rotation", (np.diag([1.0, 1.0, -1.0]), [0, 0, 30.0], [0, 0, 0])),
    ("rotation", (np.full((3, 3), np.nan), [0, 0, 30.0], [0, 0, 0])),
    ("force", (np.eye(3), [0, np.inf, 30.0], [0, 0, 0])),
    ("torque", (np.eye(3), [0, 0, 30.0], [np.nan, 0, 0])),
    ("active", (np.eye(3), [0, 0, 30.0], [0, 0, 0], np.ones(3, dtype=bool))),
])
def test_updated_problem_checks_what_changes(field, args):
    first = _paper_problem(np.eye(3), [0, 0, 30.0], [0, 0, 0])
    with pytest.raises(AllocationError) as info:
        first.updated(*args)
    assert info.value.field == field


def test_a_rotation_that_puts_a_tie_point_in_the_sphere_is_an_ill_posed_status_not_an_error():
    from allocation import AllocationStatus, make_allocator

    first = _paper_problem(np.eye(3), [0, 0, 30.0], [0, 0, 0])
    tilted = rotation(np.array([0.0, -1.2, 0.0]))  # tie point 1 rises into the sphere
    with pytest.raises(AllocationError):
        _paper_problem(tilted, [0, 0, 30.0], [0, 0, 0])
    problem = first.updated(tilted, np.array([0, 0, 30.0]), np.zeros(3))
    assert problem.defect is not None and "ill-posed" in problem.defect
    solver = make_allocator("qp:backend=daqp")
    good = solver.solve(first)
    result = solver.solve(problem)
    assert result.status is AllocationStatus.ILL_POSED and not result.found
    np.testing.assert_array_equal(result.forces, good.forces)  # the allocator's fallback
