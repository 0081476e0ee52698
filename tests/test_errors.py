"""One error for bad input across the project: every package raises its own subclass of
``squadlift.errors.FieldError`` (a ``ValueError``) whose one-line message names the field and
the value, and the shared checks of ``squadlift.validation`` raise whichever class the caller
gives them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from allocation import AllocationError, AllocationProblem, make_allocator
from allocation.plugins import PluginError
from control import LoadGains, QuadGains
from dynamics import GimbalLockError, ModelError, RigidBody
from dynamics.ropes import ElasticRope
from squadlift import validation
from squadlift.errors import FieldError
from studies.errors import ScenarioError
from studies.scenario import Scenario

TIE = np.array([[2.0, 1.0, 0.2], [2.0, -1.0, 0.2], [-2.0, -1.0, 0.2], [-2.0, 1.0, 0.2]])


def _problem(**changes):
    kwargs = dict(tie_points=TIE, rotation=np.eye(3), force=[0.0, 0.0, 30.0],
                  torque=[0.0, 0.0, 0.0], sphere_height=4.0, sphere_radius=3.5)
    return AllocationProblem(**{**kwargs, **changes})


@pytest.mark.parametrize("error", [AllocationError, PluginError, ModelError, GimbalLockError,
                                   ScenarioError])
def test_every_package_error_is_the_one_field_error_and_a_value_error(error):
    assert issubclass(error, FieldError) and issubclass(error, ValueError)
    exc = error("rope.stiffness", -5.0, "must be > 0")
    assert (exc.field, exc.value, exc.reason) == ("rope.stiffness", -5.0, "must be > 0")
    assert str(exc) == "rope.stiffness=-5.0: must be > 0"


# (what raises, the package's error, the field it must name, the value's repr in the message)
BAD_INPUT = [
    pytest.param(lambda: _problem(force=[math.nan, 0.0, 0.0]), AllocationError, "force",
                 "[nan, 0.0, 0.0]", id="allocation-problem-array"),
    pytest.param(lambda: _problem(sphere_radius="3.5"), AllocationError, "sphere_radius",
                 "'3.5'", id="allocation-problem-number"),
    pytest.param(lambda: make_allocator("sqp", tolerance=-1.0), AllocationError, "tolerance",
                 "-1.0", id="allocation-option"),
    pytest.param(lambda: RigidBody(-3.0, [1.0, 2.0, 4.0]), ModelError, "mass", "-3.0",
                 id="dynamics-body"),
    pytest.param(lambda: ElasticRope(20.0, math.inf), ModelError, "stiffness", "inf",
                 id="dynamics-rope"),
    pytest.param(lambda: LoadGains(-1.0, 1.0, 1.0, 1.0), ModelError, "kp_position", "-1.0",
                 id="control-load-gains"),
    pytest.param(lambda: QuadGains(kp_attitude=math.nan), ModelError, "kp_attitude", "nan",
                 id="control-quad-gains"),
    pytest.param(lambda: Scenario.from_dict({"rope": {"stiffness": -5.0}}), ScenarioError,
                 "rope.stiffness", "-5.0", id="studies-scenario"),
    pytest.param(lambda: Scenario.paper().with_values({"load.mass": "x"}), ScenarioError,
                 "load.mass", "'x'", id="studies-with-values"),
]


@pytest.mark.parametrize(("make", "error", "field", "shown"), BAD_INPUT)
def test_each_package_names_the_field_and_the_value_of_bad_input(make, error, field, shown):
    with pytest.raises(error) as info:
        make()
    exc = info.value
    assert isinstance(exc, FieldError)
    assert field in exc.field
    message = str(exc)
    assert "\n" not in message
    assert message.startswith(f"{exc.field}={shown}: ")
    assert message.endswith(exc.reason) and exc.reason


def test_a_long_value_is_shown_on_one_line_and_cut():
    exc = ScenarioError("grid.rope.stiffness", list(range(200)), "repeats a value")
    text = str(exc)
    shown = text.split("=", 1)[1].split(": ", 1)[0]
    assert "\n" not in text and len(shown) == 120 and shown.endswith("...")
    exc = ModelError("x", np.ones((3, 3)), "is not symmetric")
    assert "\n" not in str(exc)


@pytest.mark.parametrize("error", [AllocationError, ModelError, ScenarioError])
def test_the_shared_checks_raise_the_callers_error_with_one_message(error):
    cases = [
        (lambda: validation.finite_array("force", [1.0, "a"], (3,), error), "is not numeric"),
        (lambda: validation.finite_array("force", [1.0, 2.0], (3,), error),
         "has shape (2,), expected (3)"),
        (lambda: validation.finite_array("points", np.zeros(3), 2, error),
         "has 1 dimensions, expected 2"),
        (lambda: validation.finite_array("force", [1.0, math.inf, 0.0], (3,), error),
         "contains NaN or infinity"),
        (lambda: validation.finite_scalar("mass", True, error), "must be a number, not a bool"),
        (lambda: validation.finite_scalar("mass", "3.5", error, strings=False),
         "must be a number, not a string"),
        (lambda: validation.positive("mass", 0.0, error), "must be > 0"),
        (lambda: validation.non_negative("damping", -1.0, error), "must be >= 0"),
        (lambda: validation.inertia_matrix("inertia", [1.0, -2.0, 4.0], error),
         "is not positive definite"),
        (lambda: validation.boolean_mask("active", [1, 0], 2, error),
         "must be booleans, got dtype int64"),
    ]
    for make, reason in cases:
        with pytest.raises(error) as info:
            make()
        assert info.value.reason == reason


def test_the_shared_checks_return_the_checked_value():
    assert validation.finite_scalar("t", "2.5") == 2.5  # numeric strings unless refused
    assert validation.positive("mass", 3) == 3.0
    source = np.array([1.0, 2.0, 3.0])
    assert validation.finite_array("force", source, (3,)) is source
    copied = validation.finite_array("force", source, 1, copy=True)
    assert copied is not source and np.array_equal(copied, source)
    np.testing.assert_array_equal(validation.inertia_matrix("inertia", [1.0, 2.0, 4.0]),
                                  np.diag([1.0, 2.0, 4.0]))
