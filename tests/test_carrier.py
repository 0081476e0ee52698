"""The carrier cone of ``AllocationProblem``: every allocator keeps each rope's force where
its quad-rotor can hold it within ``carrier_tilt`` of upright, leaves answers alone where the
cone is not binding, and names bad settings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from allocation import AllocationError, AllocationProblem, make_allocator
from studies.errors import ScenarioError
from studies.scenario import Scenario

TIE = np.array([[2.0, 1.0, 0.2], [2.0, -1.0, 0.2], [-2.0, -1.0, 0.2], [-2.0, 1.0, 0.2]])
LIFT = 2.0 * 9.81
ALLOCATORS = ["sqp", "socp:cone=inscribed", "socp:cone=linearized", "socp:backend=cvxpy",
              "qp:backend=osqp", "qp:backend=daqp"]


def _problem(force, torque, tilt=None, active=None, priority="force-first"):
    return AllocationProblem(TIE, np.eye(3), np.asarray(force, float), np.asarray(torque, float),
                             4.0, 3.0, 36.3, active, 0.01, priority, carrier_tilt=tilt,
                             carrier_lift=LIFT)


# a strong sideways pull: the plain program asks a tilted carrier for most of it
SIDEWAYS = ([14.0, 4.0, 29.4], [0.0, 0.0, 0.0])


@pytest.mark.parametrize("name", ALLOCATORS)
def test_every_allocator_keeps_each_force_inside_the_carrier_cone(name):
    plain = make_allocator(name).solve(_problem(*SIDEWAYS))
    assert plain.usable
    assert _problem(*SIDEWAYS, tilt=0.2).carrier_tilts(plain.forces).max() > 0.2  # binding
    problem = _problem(*SIDEWAYS, tilt=0.2)
    answer = make_allocator(name).solve(problem)
    assert answer.usable and np.all(np.isfinite(answer.forces))
    assert problem.carrier_miss(answer.forces).max() <= 1e-6
    assert problem.carrier_tilts(answer.forces).max() <= 0.2 + 1e-6
    assert problem.violations(answer.forces).inequality <= 1e-5  # (12), (13), the bound


@pytest.mark.parametrize("name", ALLOCATORS)
def test_a_cone_that_does_not_bind_leaves_the_answer_alone(name):
    plain = make_allocator(name).solve(_problem([1.0, 0.5, 29.4], [0.1, -0.2, 0.0]))
    wide = make_allocator(name).solve(_problem([1.0, 0.5, 29.4], [0.1, -0.2, 0.0], tilt=1.2))
    assert plain.status.found and wide.status.found
    np.testing.assert_allclose(wide.forces, plain.forces, atol=1e-4)


def test_an_unreachable_wrench_under_the_cone_is_degraded_with_the_force_first():
    """Three ropes, a cone of 0.2 rad and a sideways force: the force is still met (the
    vertical ropes can lean 0.2 rad each), the torque is what gives."""
    active = np.array([False, True, True, True])
    problem = _problem([3.0, 0.0, 29.4], [0.0, 0.5, 0.0], tilt=0.2, active=active)
    answer = make_allocator("sqp").solve(problem)
    assert answer.status.value == "degraded"
    assert np.abs(answer.residual_force).max() <= 1e-5
    assert problem.carrier_tilts(answer.forces)[active].max() <= 0.2 + 1e-6


def test_clarabel_and_cvxpy_agree_under_the_carrier_cone():
    problem = _problem(*SIDEWAYS, tilt=0.2)
    native = make_allocator("socp:cone=inscribed").solve(problem)
    modelled = make_allocator("socp:cone=inscribed,backend=cvxpy").solve(problem)
    np.testing.assert_allclose(native.forces, modelled.forces, atol=1e-6)


@pytest.mark.parametrize("values,field", [
    ({"carrier_tilt": 0.0}, "carrier_tilt"), ({"carrier_tilt": math.pi / 2}, "carrier_tilt"),
    ({"carrier_tilt": "0.4"}, "carrier_tilt"), ({"carrier_lift": -1.0}, "carrier_lift"),
])
def test_bad_carrier_settings_name_the_field(values, field):
    kwargs = {"carrier_tilt": 0.4, "carrier_lift": LIFT, **values}
    with pytest.raises(AllocationError, match=field):
        AllocationProblem(TIE, np.eye(3), np.zeros(3), np.zeros(3), 4.0, 3.0, **kwargs)


@pytest.mark.parametrize("field,value", [("failure_response.carrier_tilt", 2.0),
                                         ("failure_response.carrier_tilt", 0.0),
                                         ("failure_response.park_distance", 0.0),
                                         ("failure_response.swing_speed", -1.0)])
def test_bad_response_settings_raise_naming_the_field(field, value):
    with pytest.raises(ScenarioError, match=field.replace(".", r"\.")):
        Scenario.paper().with_values({field: value})


def test_a_cvxpy_plug_in_written_on_the_inscribed_program_keeps_the_carrier_cone():
    """``CvxpyAllocator``'s ``Parameters.inscribed_program`` carries the problem's carrier
    cone, so the example plug-in (written in a few lines on it) respects it unchanged."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).parents[1] / "examples" / "smooth-allocator" / "squadlift_smooth.py"
    spec = importlib.util.spec_from_file_location("squadlift_smooth_carrier", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    plain = module.SmoothAllocator().solve(_problem(*SIDEWAYS))
    problem = _problem(*SIDEWAYS, tilt=0.28)  # binding, and still within its inscribed set
    assert problem.carrier_tilts(plain.forces).max() > 0.28
    answer = module.SmoothAllocator().solve(problem)
    assert answer.status.found
    assert problem.carrier_tilts(answer.forces).max() <= 0.28 + 1e-5
