"""The lie cone of ``AllocationProblem``: every allocator that keeps cones keeps each rope's
force within ``lie_angle`` of the direction its rope lies along, leaves answers alone where
the cone does not bind, keeps it in a prioritised (degraded) answer, and names bad settings;
the flyable failure response puts the survivors' ropes in it on elastic ropes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from allocation import AllocationError, AllocationProblem, make_allocator
from allocation.priority import RESIDUAL_TOLERANCE
from dynamics.rotations import rotation
from studies.errors import ScenarioError
from studies.failure.metrics import failure_metrics
from studies.loop.closed_loop import simulate
from studies.scenario import PAPER_TIE_POINTS, Scenario

TIE = np.array(PAPER_TIE_POINTS)
ALLOCATORS = ["sqp", "socp:cone=inscribed", "socp:cone=linearized", "qp:backend=osqp",
              "qp:backend=daqp"]
HOVER = ([0.0, 0.0, 29.4], [0.0, 0.0, 0.0])


def _problem(force, torque, lying=None, angle=None, active=None, priority="force-first"):
    return AllocationProblem(TIE, np.eye(3), np.asarray(force, float), np.asarray(torque, float),
                             4.0, 3.0, 36.3, active, 0.01, priority, lying=lying,
                             lie_angle=angle)


def _angles(forces: np.ndarray, lying: np.ndarray) -> np.ndarray:
    """Each rope's angle (rad) to its lie; 0 for a slack rope."""
    sizes = np.linalg.norm(forces, axis=1)
    cos = np.einsum("ij,ij->i", forces, lying) / np.where(sizes > 1e-6, sizes, 1.0)
    cos /= np.linalg.norm(lying, axis=1)
    return np.where(sizes > 1e-6, np.arccos(np.clip(cos, -1.0, 1.0)), 0.0)


def _leaning(forces: np.ndarray, lean: float) -> np.ndarray:
    """The directions of ``forces`` turned ``lean`` rad further out, away from the load."""
    out = np.empty_like(forces)
    for i, force in enumerate(forces):
        outward = np.array([TIE[i, 0], TIE[i, 1], 0.0]) / np.hypot(TIE[i, 0], TIE[i, 1])
        unit = force / np.linalg.norm(force)
        side = outward - (outward @ unit) * unit
        side /= np.linalg.norm(side)
        out[i] = math.cos(lean) * unit + math.sin(lean) * side
    return out


@pytest.mark.parametrize("name", ALLOCATORS)
def test_every_allocator_keeps_each_force_inside_the_lie_cone(name):
    plain = make_allocator(name).solve(_problem(*HOVER))
    assert plain.status.found
    lying = _leaning(plain.forces, 0.3)
    assert _angles(plain.forces, lying).min() > 0.25  # the plain answer is outside: binding
    problem = _problem(*HOVER, lying=lying, angle=0.1)
    assert problem.has_lie_cone
    answer = make_allocator(name).solve(problem)
    assert answer.status.found, answer.message
    assert problem.lie_miss(answer.forces).max() <= 1e-6
    assert _angles(answer.forces, lying).max() <= 0.1 + 1e-6
    assert np.abs(answer.residual).max() <= 1e-5  # (10) still holds: the lean is free here
    assert problem.violations(answer.forces).inequality <= 1e-5


@pytest.mark.parametrize("name", ALLOCATORS)
def test_a_lie_cone_that_does_not_bind_leaves_the_answer_alone(name):
    wrench = ([1.0, 0.5, 29.4], [0.1, -0.2, 0.0])
    plain = make_allocator(name).solve(_problem(*wrench))
    coned = make_allocator(name).solve(_problem(*wrench, lying=plain.forces, angle=0.3))
    assert plain.status.found and coned.status.found
    np.testing.assert_allclose(coned.forces, plain.forces, atol=1e-4)


@pytest.mark.parametrize("name", ALLOCATORS)
def test_a_wrench_out_of_the_lie_cones_reach_is_degraded_and_keeps_the_cone(name):
    """Directions held within 0.02 rad of the hover answer's: the ropes' sizes give the
    force, not the torque too (four sizes for six equations)."""
    plain = make_allocator(name).solve(_problem(*HOVER))
    lying = np.array(plain.forces)
    problem = _problem([1.0, 0.0, 29.4], [0.5, 0.8, 0.3], lying=lying, angle=0.02)
    answer = make_allocator(name).solve(problem)
    assert answer.status.value == "degraded", answer.message
    # "force residual zero" as the prioritised wrench defines it
    zero = RESIDUAL_TOLERANCE * max(1.0, float(np.abs(problem.wrench).max()))
    assert np.abs(answer.residual_force).max() <= zero
    assert _angles(answer.forces, lying).max() <= 0.02 + 1e-6


def test_a_lie_angle_without_lying_directions_is_no_cone():
    plain = make_allocator("sqp").solve(_problem(*HOVER))
    unlaid = _problem(*HOVER, angle=0.1)
    assert not unlaid.has_lie_cone
    assert np.all(unlaid.lie_miss(plain.forces) == 0.0)
    np.testing.assert_array_equal(make_allocator("sqp").solve(unlaid).forces, plain.forces)


def test_the_update_path_keeps_the_lie_angle_and_takes_the_new_lie():
    plain = make_allocator("sqp").solve(_problem(*HOVER))
    base = _problem(*HOVER, angle=0.1)
    lying = _leaning(plain.forces, 0.3)
    problem = base.updated(rotation(np.zeros(3)), np.array(HOVER[0]), np.array(HOVER[1]),
                           lying=lying)
    assert problem.has_lie_cone and problem.lie_angle == 0.1
    answer = make_allocator("socp:cone=inscribed").solve(problem)
    assert _angles(answer.forces, lying).max() <= 0.1 + 1e-6


@pytest.mark.parametrize("value", [0.0, -0.1, math.pi / 2, "0.1", float("nan")])
def test_a_bad_lie_angle_is_refused_naming_the_field(value):
    with pytest.raises(AllocationError, match="lie_angle"):
        _problem(*HOVER, lying=np.tile([0.0, 0.0, 1.0], (4, 1)), angle=value)


@pytest.mark.parametrize("value", [0.0, -0.1, 2.0])
def test_a_bad_follow_angle_is_refused_naming_the_field(value):
    good = Scenario.paper().with_values({"failure_response.follow_angle": 0.2})
    assert good.failure_response.follow_angle == 0.2  # the field exists and takes a value
    with pytest.raises(ScenarioError, match="failure_response.follow_angle") as info:
        Scenario.paper().with_values({"failure_response.follow_angle": value})
    assert "unknown" not in str(info.value)


@pytest.mark.slow
def test_after_a_cut_on_elastic_ropes_each_survivor_is_allocated_along_its_rope():
    """Rope 1 of the paper layout cut at 4 s on elastic ropes, detected 0.1 s late (sqp, 8 s
    flown after it): with ``follow`` every survivor's allocated force stays within
    ``follow_angle`` of its rope (tie point to quad-rotor) and the load's peak error is
    smaller; without it a near-slack rope is allocated far across its rope."""
    cut = Scenario.paper().with_values({
        "rope.model": "elastic", "rope.stiffness": 100.0, "allocation.force_limit": "thrust",
        "simulation.duration": 12.0,
        "failures": [{"agent": 0, "time": 4.0, "detection_delay": 0.1}]})
    assert cut.failure_response.uses("follow")
    worst, peak = {}, {}
    for on in (True, False):
        ts = simulate(cut.with_values({"failure_response.follow": on}), "sqp").timeseries
        peak[on] = failure_metrics(ts, cut.failures, cut.n, scenario=cut)["pos_err_peak"]
        after = ts[ts.t >= 4.1]
        angles = []
        for row in after.itertuples():
            rot = rotation(np.array([row.load_phi, row.load_theta, row.load_psi]))
            ties = np.array([row.load_x, row.load_y, row.load_z]) + TIE @ rot.T
            for i in (2, 3, 4):
                force = np.array([getattr(row, f"F{i}_{a}") for a in "xyz"])
                if np.linalg.norm(force) > 1e-3:  # a slack rope has no direction
                    quad = np.array([getattr(row, f"q{i}_{a}") for a in "xyz"])
                    angles.append(_angles(force[None], (quad - ties[i - 1])[None])[0])
        worst[on] = max(angles)
    assert worst[True] <= cut.failure_response.follow_angle + 1e-3, worst
    assert worst[False] > 0.5, worst
    assert peak[True] < peak[False], peak
