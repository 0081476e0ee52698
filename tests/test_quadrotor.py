"""The quad-rotor (paper (19)-(22), NOTES section 4): mixer, saturation, hover, rope sign.

Parameters are plausible for a 2 kg quad-rotor (Section 7 gives m_q and J_q only): arm
0.25 m, B_o = 4e-5 N s^2, D_o = 8e-7 N m s^2, w_max = 800 rad/s. Linear identities are
checked to 1e-9 relative.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dynamics import ModelError, Quadrotor
from dynamics.rotations import E3, rotation

ARM, B, D, W_MAX = 0.25, 4e-5, 8e-7, 800.0


def _quad(**kwargs) -> Quadrotor:
    args = {"mass": 2.0, "inertia": [0.5, 0.5, 0.2], "arm_length": ARM, "thrust_factor": B,
            "drag_factor": D, "max_rotor_speed": W_MAX} | kwargs
    return Quadrotor(**args)


speeds_sq = st.lists(st.floats(0.0, W_MAX**2), min_size=4, max_size=4).map(np.array)
wrenches = st.tuples(st.floats(0.0, 100.0), st.floats(-5.0, 5.0), st.floats(-5.0, 5.0),
                     st.floats(-1.0, 1.0))


@given(wrenches)
def test_mixer_then_thrust_and_torque_round_trips(wrench):
    quad = _quad()
    thrust, torque = wrench[0], np.array(wrench[1:])
    back_thrust, back_torque = quad.thrust_and_torque(quad.mixer(thrust, torque))
    assert back_thrust == pytest.approx(thrust, abs=1e-9 * (1 + thrust))
    np.testing.assert_allclose(back_torque, torque, atol=1e-9 * (1 + thrust))


@given(speeds_sq)
def test_thrust_and_torque_then_mixer_round_trips(w_sq):
    quad = _quad()
    np.testing.assert_allclose(quad.mixer(*quad.thrust_and_torque(w_sq)), w_sq,
                               atol=1e-9 * W_MAX**2)


@given(speeds_sq)
def test_thrust_and_torque_match_21_as_printed(w_sq):
    """(21): u = sum f_j, tau_phi = l (f3 - f1), tau_theta = l (f4 - f2),
    tau_psi = (D_o / B_o)(f2 + f4 - f1 - f3), f_j = B_o w_j^2 (computed here by hand)."""
    f1, f2, f3, f4 = B * w_sq
    thrust, torque = _quad().thrust_and_torque(w_sq)
    assert thrust == pytest.approx(f1 + f2 + f3 + f4, rel=1e-12, abs=1e-12)
    expected = [ARM * (f3 - f1), ARM * (f4 - f2), (D / B) * (f2 + f4 - f1 - f3)]
    np.testing.assert_allclose(torque, expected, atol=1e-12 * (1 + thrust))


@given(wrenches)
def test_mixer_matches_22_as_printed(wrench):
    """(22): w_j^2 = (D l u -+ 2 D tau -+ B l tau_psi) / (4 B D l), row by row by hand."""
    u, t_phi, t_theta, t_psi = wrench
    k = 1.0 / (4 * B * D * ARM)
    expected = k * np.array([
        D * ARM * u - 2 * D * t_phi - B * ARM * t_psi,
        D * ARM * u - 2 * D * t_theta + B * ARM * t_psi,
        D * ARM * u + 2 * D * t_phi - B * ARM * t_psi,
        D * ARM * u + 2 * D * t_theta + B * ARM * t_psi,
    ])
    got = _quad().mixer(u, np.array([t_phi, t_theta, t_psi]))
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-9 * (1 + np.abs(expected).max()))


def test_mixer_is_vectorised():
    quad = _quad()
    thrust = np.array([10.0, 20.0, 30.0])
    torque = np.array([[0.1, 0.0, 0.0], [0.0, -0.2, 0.0], [0.0, 0.0, 0.05]])
    batch = quad.mixer(thrust, torque)
    assert batch.shape == (3, 4)
    np.testing.assert_allclose(batch[1], quad.mixer(thrust[1], torque[1]))


def test_saturation_clips_and_reports_exactly_the_clipped_rotors():
    quad = _quad()
    top = W_MAX**2
    clipped, saturated = quad.saturate(np.array([-1.0, 0.5 * top, 1.5 * top, top]))
    np.testing.assert_array_equal(clipped, [0.0, 0.5 * top, top, top])
    np.testing.assert_array_equal(saturated, [True, False, True, False])
    clipped, saturated = quad.saturate(np.array([[0.0, 1.0, 2.0, 3.0], [-5.0, 0.0, 0.0, 9e9]]))
    np.testing.assert_array_equal(saturated, [[False] * 4, [True, False, False, True]])


@given(st.floats(0.0, W_MAX**2))
def test_equal_rotor_speeds_hover_without_torque(w_sq):
    thrust, torque = _quad().thrust_and_torque(np.full(4, w_sq))
    assert thrust == pytest.approx(4 * B * w_sq)
    np.testing.assert_allclose(torque, 0.0, atol=1e-12 * (1 + w_sq))


def test_hover_and_max_thrust():
    quad = _quad()
    assert quad.hover_thrust == pytest.approx(2.0 * quad.gravity)
    assert quad.max_thrust == pytest.approx(4 * B * W_MAX**2)
    w_sq = quad.mixer(quad.hover_thrust, np.zeros(3))
    np.testing.assert_allclose(w_sq, quad.hover_thrust / (4 * B))


def test_a_rope_pulling_the_load_up_pulls_the_quad_down():
    """NOTES 4: m_q xi_ddot = -m_q g e3 + R u e3 - T, T the force on the LOAD."""
    quad = _quad()
    rope = np.array([0.0, 0.0, 10.0])  # the rope pulls the load upward with 10 N
    acc = quad.translational_acceleration(np.zeros(3), quad.hover_thrust, rope)
    np.testing.assert_allclose(acc, [0.0, 0.0, -10.0 / 2.0], atol=1e-12)
    # thrust that also carries the rope: equilibrium
    acc = quad.translational_acceleration(np.zeros(3), quad.hover_thrust + 10.0, rope)
    np.testing.assert_allclose(acc, 0.0, atol=1e-12)


@given(st.tuples(st.floats(-0.8, 0.8), st.floats(-0.8, 0.8), st.floats(-3.0, 3.0)),
       st.floats(0.0, 100.0), st.tuples(*[st.floats(-20.0, 20.0)] * 3),
       st.tuples(*[st.floats(-3.0, 3.0)] * 3))
def test_translational_acceleration_tilted(eta, thrust, rope, wind):
    eta, rope, wind = np.array(eta), np.array(rope), np.array(wind)
    quad = _quad()
    acc = quad.translational_acceleration(eta, thrust, rope, wind)
    expected = (rotation(eta) @ (thrust * E3) - rope + wind) / 2.0 - quad.gravity * E3
    np.testing.assert_allclose(acc, expected, atol=1e-12 * (1 + thrust + np.abs(rope).max()))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mass": 0.0}, "quad.mass"),
        ({"arm_length": -0.1}, "quad.arm_length"),
        ({"thrust_factor": float("nan")}, "quad.thrust_factor"),
        ({"drag_factor": 0.0}, "quad.drag_factor"),
        ({"max_rotor_speed": float("inf")}, "quad.max_rotor_speed"),
        ({"inertia": [0.5, 0.5]}, "quad.inertia"),
        ({"inertia": [0.5, -0.5, 0.2]}, "quad.inertia"),
    ],
)
def test_bad_parameters_raise_naming_the_field(kwargs, field):
    with pytest.raises(ModelError) as info:
        _quad(**kwargs)
    assert info.value.field == field


def test_bad_rope_force_shape_raises():
    with pytest.raises(ModelError) as info:
        _quad().translational_acceleration(np.zeros(3), 1.0, np.zeros(2))
    assert info.value.field == "quad.rope_force"
