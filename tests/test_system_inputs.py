"""The coupled system's state layout and the errors of bad states, inputs and attitudes: each
a ``ModelError`` naming the field (``GimbalLockError`` naming the body)."""

from __future__ import annotations

import numpy as np
import pytest

from dynamics import (
    CoupledSystem,
    ElasticRope,
    GimbalLockError,
    IdealRope,
    ModelError,
    PlantInput,
    RigidBody,
    SystemState,
)
from tests.coupled_systems import (
    PAPER_TIE_POINTS,
    REST,
    _close,
    _input,
    _quad,
    _reference,
    _state,
    _system,
)


def test_system_state_round_trips_and_pins_the_layout():
    rng = np.random.default_rng(14)
    x = rng.normal(size=12 * 4)
    state = SystemState.from_vector(x, 3)
    assert state.n == 3
    np.testing.assert_array_equal(state.to_vector(), x)
    np.testing.assert_array_equal(state.load_position, x[0:3])
    np.testing.assert_array_equal(state.load_attitude, x[3:6])
    np.testing.assert_array_equal(state.load_velocity, x[6:9])
    np.testing.assert_array_equal(state.load_rates, x[9:12])
    np.testing.assert_array_equal(state.quad_position[1], x[24:27])
    np.testing.assert_array_equal(state.quad_rates[2], x[45:48])
    again = SystemState(state.load_position, state.load_attitude, state.load_velocity,
                        state.load_rates, state.quad_position, state.quad_attitude,
                        state.quad_velocity, state.quad_rates)
    np.testing.assert_array_equal(again.to_vector(), x)
    with pytest.raises(ValueError):
        state.quad_position[0, 0] = 1.0  # frozen all the way down


def _good_state_fields(n=2):
    return {"load_position": np.zeros(3), "load_attitude": np.zeros(3),
            "load_velocity": np.zeros(3), "load_rates": np.zeros(3),
            "quad_position": np.zeros((n, 3)), "quad_attitude": np.zeros((n, 3)),
            "quad_velocity": np.zeros((n, 3)), "quad_rates": np.zeros((n, 3))}


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"load_position": np.zeros(2)}, "load_position"),
        ({"load_rates": [0.0, np.nan, 0.0]}, "load_rates"),
        ({"quad_position": np.zeros((0, 3))}, "quad_position"),
        ({"quad_velocity": np.zeros((3, 3))}, "quad_velocity"),
        ({"quad_attitude": np.zeros(3)}, "quad_attitude"),
    ],
)
def test_bad_system_state_raises_naming_the_field(change, field):
    with pytest.raises(ModelError) as info:
        SystemState(**(_good_state_fields() | change))
    assert info.value.field == field


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: SystemState.from_vector(np.zeros(30), 2), "x"),
        (lambda: SystemState.from_vector(np.zeros(36), 0), "n"),
        (lambda: PlantInput(np.zeros((2, 3))), "u.rotor_speeds_sq"),
        (lambda: PlantInput(np.zeros((2, 4)), np.zeros((3, 3))), "u.rope_forces"),
        (lambda: PlantInput(np.zeros((2, 4)), np.zeros((2, 3)), [1, 1]), "u.rope_intact"),
        (lambda: PlantInput(np.zeros((2, 4)), motor_ok=np.ones(3, bool)), "u.motor_ok"),
        (lambda: _system(4).derivative(0.0, np.zeros(59), PlantInput(np.zeros((4, 4)),
                                                                     np.zeros((4, 3)))), "x"),
        (lambda: _system(4).derivative(0.0, np.zeros(60), PlantInput(np.zeros((3, 4)),
                                                                     np.zeros((3, 3)))),
         "u.rotor_speeds_sq"),
        (lambda: _system(4).derivative(0.0, np.zeros(60), PlantInput(np.zeros((4, 4)))),
         "u.rope_forces"),
        (lambda: _system(2).derivative(np.nan, np.zeros(36), PlantInput(np.zeros((2, 4)),
                                                                        np.zeros((2, 3)))), "t"),
        (lambda: _system(2).step(0.0, np.zeros(36), 0.0, PlantInput(np.zeros((2, 4)),
                                                                    np.zeros((2, 3)))), "dt"),
        (lambda: _system(2).step(0.0, np.zeros(36), 0.01, PlantInput(np.zeros((2, 4)),
                                                                     np.zeros((2, 3))),
                                 substeps=0), "substeps"),
        (lambda: _system(2).derivative(0.0, np.zeros(36), "u"), "u"),
        (lambda: CoupledSystem(RigidBody(3.0, [1, 2, 2.5]), _quad(), np.zeros((4, 2)),
                               IdealRope()), "tie_points"),
        (lambda: CoupledSystem(RigidBody(3.0, [1, 2, 2.5]), [_quad()] * 3, PAPER_TIE_POINTS,
                               IdealRope()), "quads"),
        (lambda: CoupledSystem(RigidBody(3.0, [1, 2, 2.5]), [_quad(), "q", _quad(), _quad()],
                               PAPER_TIE_POINTS, IdealRope()), "quads[1]"),
        (lambda: CoupledSystem(RigidBody(3.0, [1, 2, 2.5]), _quad(), PAPER_TIE_POINTS,
                               ElasticRope(REST, [1.0, 2.0, 3.0])), "rope.stiffness"),
        (lambda: CoupledSystem(RigidBody(3.0, [1, 2, 2.5]), _quad(), PAPER_TIE_POINTS,
                               IdealRope([20.0, 20.0])), "rope.length"),
        (lambda: CoupledSystem(RigidBody(3.0, [1, 2, 2.5], gravity=9.8), _quad(),
                               PAPER_TIE_POINTS, IdealRope()), "quads[0].gravity"),
        (lambda: CoupledSystem(RigidBody(3.0, [1, 2, 2.5]), _quad(), PAPER_TIE_POINTS,
                               "rope"), "rope"),
        (lambda: CoupledSystem(RigidBody(3.0, [1, 2, 2.5]), _quad(), PAPER_TIE_POINTS,
                               IdealRope(), wind=3.0), "wind"),
        (lambda: CoupledSystem(RigidBody(3.0, [1, 2, 2.5]), _quad(), PAPER_TIE_POINTS,
                               IdealRope(), wind_on_load=1), "wind_on_load"),
        (lambda: CoupledSystem(_quad(), _quad(), PAPER_TIE_POINTS, IdealRope()), "load"),
    ],
)
def test_bad_input_raises_model_error_naming_the_field(make, field):
    with pytest.raises(ModelError) as info:
        make()
    assert info.value.field == field
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize(("body", "field"), [(0, "x.load_attitude"), (3, "x.quad_attitude[2]")])
def test_gimbal_lock_raises_naming_the_body(body, field):
    system = _system(4)
    rng = np.random.default_rng(15)
    x, u = _state(system, rng), _input(4, rng)
    x.reshape(5, 4, 3)[body, 1, 1] = np.pi / 2
    with pytest.raises(GimbalLockError) as info:
        system.derivative(0.0, x, u)
    assert info.value.field == field
    with pytest.raises(GimbalLockError):
        system.step(0.0, x, 0.01, u)


def test_near_but_not_at_gimbal_lock_still_integrates():
    system = _system(4)
    rng = np.random.default_rng(16)
    x, u = _state(system, rng), _input(4, rng)
    x.reshape(5, 4, 3)[2, 1, 1] = 1.5  # |cos theta| = 0.07
    _close(system.derivative(0.0, x, u), _reference(system, 0.0, x, u))


def test_a_diverging_step_raises_instead_of_returning_nan():
    system = CoupledSystem(RigidBody(3.0, [1, 2, 2.5]), _quad(), PAPER_TIE_POINTS,
                           ElasticRope(REST, 1e12))
    x = _state(system, np.random.default_rng(17))
    with np.errstate(all="ignore"), pytest.raises(ModelError) as info:
        for k in range(50):
            x = system.step(k * 1.0, x, 1.0, PlantInput(np.zeros((4, 4))))
    assert info.value.field == "x"
