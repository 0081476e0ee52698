"""The load controller (6)-(9) with NOTES 1-2, and the Section 7 helix reference."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from control.load import LoadCommand, LoadController, LoadGains
from control.trajectory import Helix, LoadReference
from dynamics.errors import GimbalLockError, ModelError
from dynamics.rigid_body import RigidBody, UnphysicalInertiaWarning
from dynamics.rotations import world_rate_map, world_rate_map_inverse_transpose

GAINS = LoadGains(kp_position=4.0, kd_position=4.0, kp_attitude=[9.0, 9.0, 4.0],
                  kd_attitude=6.0)


def paper_load() -> RigidBody:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnphysicalInertiaWarning)  # diag(1, 2, 4), NOTES 6
        return RigidBody(3.0, np.array([1.0, 2.0, 4.0]), name="load")


def tilted_body() -> RigidBody:
    inertia = np.array([[2.0, 0.3, -0.1], [0.3, 2.5, 0.2], [-0.1, 0.2, 3.0]])
    return RigidBody(4.0, inertia, name="load")


def random_state(rng):
    return (rng.normal(0, 2, 3), rng.uniform(-0.6, 0.6, 3), rng.normal(0, 1, 3),
            rng.normal(0, 0.5, 3))


def random_reference(rng) -> LoadReference:
    return LoadReference(*(rng.normal(0, 1, 3) for _ in range(6)))


# -- the helix ----------------------------------------------------------------------------
def test_helix_is_the_section_7_path():
    helix = Helix(radius=5.0, angular_rate=0.1, climb_rate=0.1, start_height=10.0)
    ref = helix(12.0)
    np.testing.assert_allclose(ref.position, [5 * np.sin(1.2), 5 * np.cos(1.2), 11.2])
    np.testing.assert_allclose(ref.attitude, [0.0, 0.0, 1.2])
    assert helix.period == pytest.approx(2 * np.pi / 0.1)


def test_helix_derivatives_are_exact():
    helix = Helix(radius=17.0, angular_rate=-0.3, climb_rate=0.2, start_height=4.0)
    h = 1e-5
    for t in (0.0, 3.3, 40.0):
        ref, up, down = helix(t), helix(t + h), helix(t - h)
        np.testing.assert_allclose((up.position - down.position) / (2 * h), ref.velocity,
                                   atol=1e-8)
        np.testing.assert_allclose((up.velocity - down.velocity) / (2 * h), ref.acceleration,
                                   atol=1e-8)
        np.testing.assert_allclose((up.attitude - down.attitude) / (2 * h), ref.rate,
                                   atol=1e-8)
        np.testing.assert_allclose((up.rate - down.rate) / (2 * h), ref.rate_dot, atol=1e-8)


def test_helix_yaw_is_not_wrapped():
    helix = Helix(radius=1.0, angular_rate=0.1, climb_rate=0.0, start_height=0.0)
    yaws = np.array([helix(t).attitude[2] for t in np.arange(0.0, 130.0, 0.5)])
    assert yaws[-1] > 4 * np.pi
    assert np.all(np.diff(yaws) > 0.0)


def test_reference_is_read_only_and_checked():
    ref = LoadReference.hold([1.0, 2.0, 3.0])
    with pytest.raises(ValueError):
        ref.position[0] = 5.0
    with pytest.raises(ModelError, match="reference.velocity"):
        LoadReference(np.zeros(3), [0.0, np.inf, 0.0], np.zeros(3), np.zeros(3),
                      np.zeros(3), np.zeros(3))
    with pytest.raises(ModelError, match="helix.radius"):
        Helix(-1.0, 0.1, 0.1, 0.0)


# -- the wrench ---------------------------------------------------------------------------
@pytest.mark.parametrize("make_body", [paper_load, tilted_body])
def test_wrench_linearises_the_exact_model(make_body):
    """Applied to the model itself, f and the WORLD torque give xi_ddot = v_xi and
    eta_ddot = v_eta exactly (8)."""
    body = make_body()
    ctl = LoadController(body, GAINS)
    rng = np.random.default_rng(0)
    for _ in range(20):
        state = random_state(rng)
        cmd = ctl.wrench(*state, random_reference(rng))
        xi_ddot, eta_ddot = body.accelerations(state[1], state[3], cmd.force, cmd.torque)
        np.testing.assert_allclose(xi_ddot, cmd.v_position, atol=1e-10)
        np.testing.assert_allclose(eta_ddot, cmd.v_attitude, atol=1e-9)


def test_torques_are_the_generalised_and_world_forms_of_9():
    body = tilted_body()
    ctl = LoadController(body, GAINS)
    rng = np.random.default_rng(1)
    for _ in range(10):
        xi, eta, xi_dot, eta_dot = random_state(rng)
        cmd = ctl.wrench(xi, eta, xi_dot, eta_dot, random_reference(rng))
        # (9) with NOTES 1-2: tau_eta = J_eta v_eta + C, and tau_w = Q^-T tau_eta
        want_eta = body.inertia_eta(eta) @ cmd.v_attitude + body.coriolis(eta, eta_dot)
        np.testing.assert_allclose(cmd.torque_eta, want_eta, atol=1e-10)
        np.testing.assert_allclose(cmd.torque, world_rate_map_inverse_transpose(eta)
                                   @ want_eta, atol=1e-10)
        np.testing.assert_allclose(world_rate_map(eta).T @ cmd.torque, cmd.torque_eta,
                                   atol=1e-10)


def test_pseudo_controls_and_force_follow_9():
    body = paper_load()
    ctl = LoadController(body, GAINS)
    ref = LoadReference([1.0, 2.0, 3.0], [0.1, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0, 0.0, 0.5],
                        [0.0, 0.0, 0.1], [0.0, 0.0, 0.0])
    cmd = ctl.wrench(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), ref)
    np.testing.assert_allclose(cmd.position_error, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(cmd.v_position, [4.0 * 1 + 4.0 * 0.1, 0.2 + 8.0, 12.0])
    np.testing.assert_allclose(cmd.v_attitude, [0.0, 0.0, 4.0 * 0.5 + 6.0 * 0.1])
    np.testing.assert_allclose(cmd.force, 3.0 * (cmd.v_position + [0.0, 0.0, 9.81]))
    assert isinstance(cmd, LoadCommand)


def test_external_force_is_subtracted_as_feed_forward():
    body = paper_load()
    ctl = LoadController(body, GAINS)
    rng = np.random.default_rng(2)
    state, ref = random_state(rng), random_reference(rng)
    wind = np.array([2.0, -1.0, 0.5])
    plain = ctl.wrench(*state, ref)
    fed = ctl.wrench(*state, ref, external_force=wind)
    np.testing.assert_allclose(fed.force, plain.force - wind)
    np.testing.assert_array_equal(fed.torque, plain.torque)
    # with the wind acting on the body, the sum still linearises it
    xi_ddot, _ = body.accelerations(state[1], state[3], fed.force + wind, fed.torque)
    np.testing.assert_allclose(xi_ddot, fed.v_position, atol=1e-12)


def test_yaw_error_is_wrapped():
    ctl = LoadController(paper_load(), GAINS)
    state = (np.zeros(3), np.array([0.0, 0.0, 0.2]), np.zeros(3), np.zeros(3))
    near = ctl.wrench(*state, LoadReference.hold(np.zeros(3), [0.0, 0.0, 0.3]))
    turned = ctl.wrench(*state, LoadReference.hold(np.zeros(3), [0.0, 0.0, 0.3 + 4 * np.pi]))
    np.testing.assert_allclose(turned.attitude_error, [0.0, 0.0, 0.1], atol=1e-12)
    np.testing.assert_allclose(turned.torque, near.torque, atol=1e-12)


def simulate(plant: RigidBody, ctl: LoadController, reference, t_end=6.0, dt=0.02, sub=2):
    """Sampled closed loop, RK4 on the rigid body with the wrench held over each sample."""
    state = np.concatenate([[0.5, -0.4, 0.3], [0.2, -0.15, 0.3], np.zeros(6)])
    errors = []

    def deriv(s, cmd):
        xi_ddot, eta_ddot = plant.accelerations(s[3:6], s[9:12], cmd.force, cmd.torque)
        return np.concatenate([s[6:12], xi_ddot, eta_ddot])

    for k in range(int(round(t_end / dt))):
        ref = reference(k * dt)
        cmd = ctl.wrench(state[0:3], state[3:6], state[6:9], state[9:12], ref)
        errors.append(np.concatenate([cmd.position_error, cmd.attitude_error]))
        h = dt / sub
        for _ in range(sub):
            k1 = deriv(state, cmd)
            k2 = deriv(state + 0.5 * h * k1, cmd)
            k3 = deriv(state + 0.5 * h * k2, cmd)
            k4 = deriv(state + h * k3, cmd)
            state = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(errors)


def test_closed_loop_errors_decay_like_the_chosen_error_dynamics():
    body = paper_load()
    gains = LoadGains(kp_position=4.0, kd_position=4.0, kp_attitude=4.0, kd_attitude=4.0)
    errors = simulate(body, LoadController(body, gains), lambda t: LoadReference.hold(
        np.zeros(3)))
    # critically damped, w = 2 rad/s: e(t) = e0 (1 + 2 t) exp(-2 t) from rest
    t = np.arange(errors.shape[0]) * 0.02
    want = errors[0][None, :] * ((1 + 2 * t) * np.exp(-2 * t))[:, None]
    assert np.max(np.abs(errors - want)) < 0.02 * np.abs(errors[0]).max()
    assert np.abs(errors[-1]).max() < 0.005


def test_closed_loop_tracks_the_helix_with_a_mismatched_model():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnphysicalInertiaWarning)
        model = RigidBody(3.0 * 0.9, np.array([1.0, 2.0, 4.0]) * 0.8)
    plant = paper_load()
    helix = Helix(radius=5.0, angular_rate=0.1, climb_rate=0.1, start_height=0.0)
    errors = simulate(plant, LoadController(model, GAINS), helix, t_end=10.0)
    # a 10 % light model sags: 0.9 (v + g) - g = 0 at rest in z, so v = kp e_z = g / 9
    assert errors[-1, 2] == pytest.approx(9.81 / 9.0 / 4.0, rel=0.01)
    assert np.abs(errors[-50:, [0, 1]]).max() < 5e-3  # the helix itself is tracked
    assert np.abs(errors[-50:, 3:]).max() < 1e-3


@pytest.mark.parametrize("name,value", [("kp_position", -1.0), ("kd_position", 0.0),
                                        ("kp_attitude", [1.0, 2.0]), ("kd_attitude", np.nan),
                                        ("kp_position", True)])
def test_bad_gains_raise_naming_the_field(name, value):
    kwargs = dict(kp_position=1.0, kd_position=1.0, kp_attitude=1.0, kd_attitude=1.0)
    kwargs[name] = value
    with pytest.raises(ModelError) as info:
        LoadGains(**kwargs)
    assert info.value.field == f"load_gains.{name}"


def test_bad_state_and_gimbal_lock_raise():
    ctl = LoadController(paper_load(), GAINS)
    ref = LoadReference.hold(np.zeros(3))
    with pytest.raises(ModelError) as info:
        ctl.wrench(np.zeros(3), np.zeros(3), [0.0, np.nan, 0.0], np.zeros(3), ref)
    assert info.value.field == "load_controller.velocity"
    with pytest.raises(ModelError, match="load_controller.rates"):
        ctl.wrench(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(2), ref)
    with pytest.raises(GimbalLockError):
        ctl.wrench(np.zeros(3), [0.0, np.pi / 2, 0.0], np.zeros(3), np.zeros(3), ref)
    with pytest.raises(ModelError, match="load_controller.model"):
        LoadController("load", GAINS)
