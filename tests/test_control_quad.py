"""The quad-rotor controller (23)-(32) with NOTES 1, 2, 4 and its adaptive augmentation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from control.adaptive import AdaptiveParams
from control.command import FilteredCommand
from control.quad import (
    ATTITUDE_ADAPTIVE,
    POSITION_ADAPTIVE,
    QuadController,
    QuadGains,
    ThrustEnvelope,
)
from dynamics.errors import GimbalLockError, ModelError
from dynamics.rotations import (
    E3,
    body_rate_map_inverse,
    rotation,
    thrust_attitude,
)
from tests.quad_plant import QuadPlant, gust, paper_quad, plant_accelerations

DT = 0.02
OFF = AdaptiveParams(enabled=False)
ROPE = np.array([3.0, 1.5, 7.4])  # the Section 7 order of magnitude, N, on the LOAD


def hold(position: np.ndarray) -> FilteredCommand:
    position = np.atleast_2d(np.asarray(position, dtype=float))
    return FilteredCommand(position, np.zeros_like(position), np.zeros_like(position))


def trim_attitude(mass: float, force: np.ndarray, yaw: float = 0.0) -> np.ndarray:
    """The attitude that holds a quad of ``mass`` still against rope force ``force``."""
    eta, _ = thrust_attitude(mass * 9.81 * E3 + force, yaw)
    return eta


def fly(controller: QuadController, plant: QuadPlant, reference, forces, yaw, steps: int,
        external=None):
    """Closed loop for ``steps`` samples; ``reference``/``forces``/``yaw`` are functions of
    time. Returns per-sample position errors (steps, n, 3) and the commands."""
    controller.reset(plant.position, plant.attitude, plant.velocity, plant.rates)
    errors, commands = [], []
    for k in range(steps):
        t = k * DT
        ref, force = reference(t), forces(t)
        cmd = controller.update(plant.position, plant.attitude, plant.velocity, plant.rates,
                                ref, force, yaw(t))
        errors.append(ref.value - plant.position)
        commands.append(cmd)
        plant.step(DT, cmd.rotor_speeds_sq, force, external)
    return np.array(errors), commands


# -- the test plant is the dynamics package's model ----------------------------------------
def test_quad_plant_matches_quadrotor_and_rigid_body():
    quad = paper_quad()
    rng = np.random.default_rng(0)
    eta = rng.normal(0.0, 0.4, (5, 3))
    eta_dot = rng.normal(0.0, 1.0, (5, 3))
    speeds = rng.uniform(1e5, 6e5, (5, 4))
    rope = rng.normal(0.0, 3.0, (5, 3))
    wind = rng.normal(0.0, 1.0, (5, 3))
    xi_ddot, eta_ddot = plant_accelerations(quad, eta, eta_dot, speeds, rope, wind)
    for i in range(5):
        thrust, tau_b = quad.thrust_and_torque(speeds[i])
        want_xi = quad.translational_acceleration(eta[i], thrust, rope[i], wind[i])
        _, want_eta = quad.body.accelerations(eta[i], eta_dot[i], np.zeros(3),
                                              rotation(eta[i]) @ tau_b)
        np.testing.assert_allclose(xi_ddot[i], want_xi, atol=1e-12)
        np.testing.assert_allclose(eta_ddot[i], want_eta, atol=1e-10)


# -- the law, one sample at a time -----------------------------------------------------------
def one_sample(n=4, seed=1, model=None, **kwargs):
    model = model or paper_quad()
    ctl = QuadController(model, QuadGains(), n, DT, **kwargs)
    rng = np.random.default_rng(seed)
    pos = rng.normal(0.0, 0.05, (n, 3)) + [0.0, 0.0, 10.0]
    att = rng.normal(0.0, 0.05, (n, 3))
    vel = rng.normal(0.0, 0.1, (n, 3))
    rates = rng.normal(0.0, 0.1, (n, 3))
    ctl.reset(pos, att, vel, rates)
    ref = FilteredCommand(pos + rng.normal(0.0, 0.02, (n, 3)), rng.normal(0.0, 0.1, (n, 3)),
                          rng.normal(0.0, 0.1, (n, 3)))
    force = np.tile(ROPE, (n, 1))
    yaw = rng.normal(0.0, 0.1, n)
    cmd = ctl.update(pos, att, vel, rates, ref, force, yaw)
    return ctl, (pos, att, vel, rates, ref, force, yaw), cmd


def test_thrust_vector_and_attitude_command_follow_notes_4():
    model = paper_quad(0.8, 0.7)
    ctl, (pos, att, vel, rates, ref, force, yaw), cmd = one_sample(model=model,
                                                                   adaptive_params=OFF)
    # v_xi = xi_r_ddot + k_d e_dot + k_p e (v_a = 0), Phi = m_q (v_xi + g e3) + F_i
    v_xi = ref.acceleration + 4.0 * (ref.rate - vel) + 16.0 * (ref.value - pos)
    np.testing.assert_allclose(cmd.v_position, v_xi, atol=1e-12)
    np.testing.assert_allclose(cmd.thrust_vector, model.mass * (v_xi + 9.81 * E3) + force,
                               atol=1e-12)
    # R(phi_o, theta_o, psi_r) u e3 = Phi
    eta_o, u = thrust_attitude(cmd.thrust_vector, yaw)
    np.testing.assert_allclose(cmd.attitude_command, eta_o, atol=1e-12)
    np.testing.assert_allclose(cmd.thrust, u, atol=1e-12)
    for i in range(4):
        np.testing.assert_allclose(rotation(cmd.attitude_command[i]) @ (cmd.thrust[i] * E3),
                                   cmd.thrust_vector[i], atol=1e-10)


def test_torque_is_the_computed_torque_of_32():
    model = paper_quad(1.0, 0.7)
    _, (pos, att, vel, rates, ref, force, yaw), cmd = one_sample(model=model)
    for i in range(4):
        body = model.body
        tau_eta = body.inertia_eta(att[i]) @ cmd.v_attitude[i] + body.coriolis(att[i], rates[i])
        tau_b = body_rate_map_inverse(att[i]).T @ tau_eta  # W^-T tau_eta
        np.testing.assert_allclose(cmd.torque_body[i], tau_b, atol=1e-10)


def test_rotor_speeds_deliver_the_commanded_thrust_and_torque():
    model = paper_quad()
    ctl = QuadController(model, QuadGains(), 2, DT)
    pos = np.array([[0.0, 0.0, 10.0], [1.0, 2.0, 12.0]])
    att = np.array([trim_attitude(2.0, ROPE, 0.3), trim_attitude(2.0, ROPE, -0.2)])
    att[:, :2] += 0.01
    vel, rates = np.full((2, 3), 0.05), np.full((2, 3), 0.01)
    ctl.reset(pos, att, vel, rates)
    cmd = ctl.update(pos, att, vel, rates, hold(pos + 0.01), np.tile(ROPE, (2, 1)),
                     [0.3, -0.2])
    assert not cmd.saturated.any()
    thrust, torque = model.thrust_and_torque(cmd.rotor_speeds_sq)
    np.testing.assert_allclose(thrust, cmd.thrust, rtol=1e-12)
    np.testing.assert_allclose(torque, cmd.torque_body, atol=1e-10)
    np.testing.assert_array_equal(cmd.torque_scale, 1.0)


def test_quads_are_independent():
    _, (pos, att, vel, rates, ref, force, yaw), batch = one_sample(n=3, seed=7)
    for i in range(3):
        ctl = QuadController(paper_quad(), QuadGains(), 1, DT)
        ctl.reset(pos[i:i + 1], att[i:i + 1], vel[i:i + 1], rates[i:i + 1])
        one = ctl.update(pos[i:i + 1], att[i:i + 1], vel[i:i + 1], rates[i:i + 1],
                         FilteredCommand(ref.value[i:i + 1], ref.rate[i:i + 1],
                                         ref.acceleration[i:i + 1]),
                         force[i:i + 1], yaw[i:i + 1])
        np.testing.assert_allclose(one.rotor_speeds_sq[0], batch.rotor_speeds_sq[i], rtol=1e-12)


def test_yaw_command_is_unwrapped_next_to_the_filter():
    _, (pos, att, vel, rates, ref, force, yaw), cmd = one_sample(n=2, seed=3)
    ctl = QuadController(paper_quad(), QuadGains(), 2, DT)
    ctl.reset(pos, att, vel, rates)
    turned = ctl.update(pos, att, vel, rates, ref, force, yaw + 2.0 * np.pi)
    np.testing.assert_allclose(turned.rotor_speeds_sq, cmd.rotor_speeds_sq, rtol=1e-10,
                               atol=1e-6)


# -- closed loop ------------------------------------------------------------------------------
def test_hover_with_the_exact_model_and_rope_feed_forward_holds_position():
    quad = paper_quad()
    n, where = 2, np.array([[0.0, 0.0, 10.0], [5.0, -3.0, 12.0]])
    yaw = np.array([0.0, 0.7])
    force = np.tile(ROPE, (n, 1))
    trimmed = QuadPlant(quad, n)
    trimmed.set_state(where, np.array([trim_attitude(2.0, ROPE, y) for y in yaw]))
    errors, _ = fly(QuadController(quad, QuadGains(), n, DT), trimmed, lambda t: hold(where),
                    lambda t: force, lambda t: yaw, 250)
    assert np.abs(errors).max() < 1e-9  # trimmed: nothing moves at all
    level = QuadPlant(quad, n)  # from level the quads tilt into the rope and come back
    level.set_state(where)
    errors, _ = fly(QuadController(quad, QuadGains(), n, DT, adaptive_params=OFF), level,
                    lambda t: hold(where), lambda t: force, lambda t: yaw, 500)
    assert np.abs(errors).max() < 0.1
    assert np.abs(errors[-1]).max() < 1e-5


@pytest.mark.parametrize("kp,kd", [(16.0, 4.0), (9.0, 3.0), (25.0, 10.0)])
def test_vertical_step_has_the_damping_the_gains_imply(kp, kd):
    """The thrust acts on z without attitude lag, so z obeys (23): e'' + k_d e' + k_p e = 0."""
    quad = paper_quad()
    plant = QuadPlant(quad, 1)
    plant.set_state([[0.0, 0.0, 10.0]])
    gains = QuadGains(kp_position=kp, kd_position=kd)
    step = 0.3
    errors, cmds = fly(QuadController(quad, gains, 1, DT, adaptive_params=OFF), plant,
                       lambda t: hold([0.0, 0.0, 10.0 + step]), lambda t: np.zeros((1, 3)),
                       lambda t: 0.0, 250)
    assert not any(c.saturated.any() for c in cmds)
    z = 1.0 - errors[:, 0, 2] / step  # normalised response
    zeta, wn = kd / (2.0 * math.sqrt(kp)), math.sqrt(kp)
    overshoot = math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)) if zeta < 1 else 0.0
    assert z.max() - 1.0 == pytest.approx(overshoot, abs=0.015)
    if zeta < 1:
        peak_time = math.pi / (wn * math.sqrt(1 - zeta**2))
        assert np.argmax(z) * DT == pytest.approx(peak_time, abs=0.06)
    assert abs(z[-1] - 1.0) < 1e-3
    np.testing.assert_allclose(errors[:, 0, :2], 0.0, atol=1e-9)  # no sideways motion


def test_small_horizontal_step_is_tracked():
    quad = paper_quad()
    plant = QuadPlant(quad, 1)
    plant.set_state([[0.0, 0.0, 10.0]])
    errors, _ = fly(QuadController(quad, QuadGains(), 1, DT, adaptive_params=OFF), plant,
                    lambda t: hold([0.05, 0.0, 10.0]), lambda t: np.zeros((1, 3)),
                    lambda t: 0.0, 300)
    x = 1.0 - errors[:, 0, 0] / 0.05
    assert 0.1 < x.max() - 1.0 < 0.5  # the attitude loop adds lag to the k_p, k_d loop
    assert abs(x[-1] - 1.0) < 0.01
    assert np.abs(errors[:, 0, 2]).max() < 2e-3


def test_saturation_is_reported_and_thrust_kept():
    quad = paper_quad()
    plant = QuadPlant(quad, 1)
    plant.set_state([[0.0, 0.0, 10.0]])
    ctl = QuadController(quad, QuadGains(), 1, DT, adaptive_params=OFF)
    _, cmds = fly(ctl, plant, lambda t: hold([0.0, 0.0, 40.0]), lambda t: np.zeros((1, 3)),
                  lambda t: 0.0, 20)
    first = cmds[0]
    assert first.thrust[0] > quad.max_thrust and first.saturated.all()
    np.testing.assert_allclose(first.rotor_speeds_sq, quad.max_rotor_speed**2)
    for cmd in cmds:
        assert (cmd.rotor_speeds_sq >= 0.0).all()
        assert (cmd.rotor_speeds_sq <= quad.max_rotor_speed**2 * (1 + 1e-12)).all()
    # a torque the rotors cannot give: the thrust is kept, the torque scaled, same direction
    ctl = QuadController(quad, QuadGains(), 1, DT, adaptive_params=OFF)
    ctl.reset(plant.position, np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)))
    cmd = ctl.update(plant.position, np.zeros((1, 3)), np.zeros((1, 3)),
                     np.array([[3.0, -2.0, 0.0]]), hold(plant.position), np.zeros((1, 3)),
                     0.0)
    assert cmd.saturated.any() and 0.0 < cmd.torque_scale[0, 0] < 1.0
    thrust, torque = quad.thrust_and_torque(cmd.rotor_speeds_sq)
    assert thrust[0] == pytest.approx(cmd.thrust[0], rel=1e-9)
    np.testing.assert_allclose(torque[0], cmd.torque_scale[0] * cmd.torque_body[0], atol=1e-9)
    assert (cmd.torque_scale[0, 0] == cmd.torque_scale[0, 1]  # roll-pitch keeps its direction
            and cmd.torque_scale[0, 2] <= cmd.torque_scale[0, 0])  # yaw gives way first
    # a pure roll demand: yaw untouched (its share is zero), nothing undefined
    ctl.reset(plant.position, np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)))
    cmd = ctl.update(plant.position, np.zeros((1, 3)), np.zeros((1, 3)),
                     np.array([[3.0, 0.0, 0.0]]), hold(plant.position), np.zeros((1, 3)), 0.0)
    assert cmd.saturated.any() and np.all(np.isfinite(cmd.rotor_speeds_sq))
    assert cmd.torque_scale[0, 2] == 1.0 and cmd.torque_body[0, 2] == 0.0
    thrust, torque = quad.thrust_and_torque(cmd.rotor_speeds_sq)
    assert thrust[0] == pytest.approx(cmd.thrust[0], rel=1e-9)
    assert torque[0, 0] == pytest.approx(cmd.torque_scale[0, 0] * cmd.torque_body[0, 0])


def test_downward_thrust_is_clamped_and_counted():
    quad = paper_quad()
    ctl = QuadController(quad, QuadGains(), 2, DT, adaptive_params=OFF)
    pos = np.array([[0.0, 0.0, 10.0], [0.0, 0.0, 10.0]])
    zero = np.zeros((2, 3))
    ctl.reset(pos, zero, zero, zero)
    ref = hold([[0.0, 0.0, -20.0], [0.0, 0.0, 10.0]])  # quad 0 asked to dive: Phi_z < 0
    cmd = ctl.update(pos, zero, zero, zero, ref, zero, 0.0)
    assert cmd.envelope_clamped.tolist() == [True, False]
    assert cmd.thrust_vector[0, 2] == pytest.approx(0.1 * quad.mass * quad.gravity)
    assert cmd.thrust_vector[1, 2] == pytest.approx(quad.mass * quad.gravity)
    assert (cmd.rotor_speeds_sq >= 0.0).all()
    ctl.update(pos, zero, zero, zero, ref, zero, 0.0)
    assert ctl.envelope_count.tolist() == [2, 0]
    ctl.reset(pos, zero, zero, zero)
    assert ctl.envelope_count.tolist() == [0, 0]


def test_tilt_is_limited_by_the_envelope():
    quad = paper_quad()
    envelope = ThrustEnvelope(max_tilt=0.5)
    ctl = QuadController(quad, QuadGains(), 1, DT, adaptive_params=OFF, envelope=envelope)
    pos, zero = np.array([[0.0, 0.0, 10.0]]), np.zeros((1, 3))
    ctl.reset(pos, zero, zero, zero)
    cmd = ctl.update(pos, zero, zero, zero, hold([[30.0, 0.0, 10.0]]), zero, 0.0)
    phi = cmd.thrust_vector[0]
    assert cmd.envelope_clamped[0]
    assert math.atan2(math.hypot(phi[0], phi[1]), phi[2]) == pytest.approx(0.5)
    assert phi[2] == pytest.approx(quad.mass * quad.gravity)


def helix_references(phases: np.ndarray, radius=17.0, rate=0.1, climb=0.1, height=20.0):
    def reference(t: float) -> FilteredCommand:
        a = rate * t + phases
        s, c = np.sin(a), np.cos(a)
        ones = np.ones_like(a)
        return FilteredCommand(
            np.stack([radius * s, radius * c, (climb * t + height) * ones], axis=1),
            np.stack([radius * rate * c, -radius * rate * s, climb * ones], axis=1),
            np.stack([-radius * rate**2 * s, -radius * rate**2 * c, 0.0 * ones], axis=1))
    return reference


def turning_rope(phases: np.ndarray, rate=0.1):
    def forces(t: float) -> np.ndarray:
        a = rate * t + phases
        c, s = np.cos(a), np.sin(a)
        return np.stack([c * ROPE[0] - s * ROPE[1], s * ROPE[0] + c * ROPE[1],
                         np.full_like(a, ROPE[2])], axis=1)
    return forces


def test_adaptive_element_cuts_the_tracking_error_of_a_mismatched_model():
    """THE claim of Section 6.1: controller model mass 0.8x, inertia 0.7x the plant's, the
    paper's gusts on every quad-rotor, a 62.8 s helix with a rope pulling on each quad: the
    adaptive element lowers the RMS position error by at least 30 % (same seed), and its
    weights stay bounded."""
    n = 4
    phases = np.arange(n) * np.pi / 2
    reference, forces = helix_references(phases), turning_rope(phases)
    yaw = lambda t: 0.1 * t + phases  # noqa: E731 - the quads turn with the helix
    start = reference(0.0)
    trim = np.array([trim_attitude(2.0, f + 2.0 * a, y) for f, a, y in
                     zip(forces(0.0), start.acceleration, yaw(0.0), strict=True)])
    steps = int(round(62.8 / DT))

    def rms(adaptive):
        plant = QuadPlant(paper_quad(), n)
        plant.set_state(start.value, trim, start.rate, np.tile([0.0, 0.0, 0.1], (n, 1)))
        ctl = QuadController(paper_quad(0.8, 0.7), QuadGains(), n, DT,
                             adaptive_params=adaptive)
        errors, cmds = fly(ctl, plant, reference, forces, yaw, steps,
                           external=lambda t: gust(t))
        norms = np.array([ctl.adaptive_position.weight_norms()[0],
                          ctl.adaptive_attitude.weight_norms()[0]])
        adaptive_out = np.array([np.abs(c.adaptive_output).max() for c in cmds])
        return np.sqrt((np.linalg.norm(errors, axis=2) ** 2).mean()), norms, adaptive_out

    off, _, off_out = rms(OFF)
    on, norms, on_out = rms(None)
    assert np.all(off_out == 0.0)
    assert on <= 0.7 * off, f"RMS with adaptation {on:.4f} m, without {off:.4f} m"
    assert np.all(np.isfinite(norms)) and norms.max() < 10.0
    assert on_out.max() < 10.0  # the adaptive term stays a correction, m/s^2 or rad/s^2


def test_disabled_adaptation_gives_exactly_zero_and_pairs_select_channels():
    _, _, cmd = one_sample(adaptive_params=OFF)
    np.testing.assert_array_equal(cmd.adaptive_output, 0.0)
    ctl, _, cmd = one_sample(adaptive_params=(POSITION_ADAPTIVE, OFF))
    assert ctl.adaptive_position.enabled and not ctl.adaptive_attitude.enabled
    np.testing.assert_array_equal(cmd.adaptive_output[:, 3:], 0.0)
    ctl, args, _ = one_sample(adaptive_params=(POSITION_ADAPTIVE, ATTITUDE_ADAPTIVE))
    for _ in range(5):
        cmd = ctl.update(*args)
    assert np.abs(cmd.adaptive_output[:, :3]).max() > 0.0  # it learnt from the errors
    assert np.abs(cmd.adaptive_output[:, 3:]).max() > 0.0


def test_the_adaptive_elements_are_the_networks_the_controller_flies():
    """Weights set on a channel's element give the controller's next adaptive output (the
    outputs come from the weights as they are, then both channels learn), and what the
    controller learns is what the element holds."""
    ctl, args, _ = one_sample()
    n, rows = ctl.n, POSITION_ADAPTIVE.hidden + 1
    bias = np.array([0.3, -0.2, 0.5])
    w_xi = np.zeros((n, rows, 3))
    w_xi[:, 0] = bias  # sigma_bar's first entry is 1: v_a is the bias row
    ctl.adaptive_position.set_weights(W=w_xi)
    ctl.adaptive_attitude.set_weights(W=np.zeros((n, ATTITUDE_ADAPTIVE.hidden + 1, 3)))
    cmd = ctl.update(*args)
    np.testing.assert_array_equal(cmd.adaptive_output[:, :3], np.tile(bias, (n, 1)))
    np.testing.assert_array_equal(cmd.adaptive_output[:, 3:], 0.0)
    learnt = ctl.adaptive_position.W
    assert not np.array_equal(learnt, w_xi)  # one step of (38)
    np.testing.assert_array_equal(learnt, ctl.output_weights[0])
    ctl.adaptive_position.reset()
    np.testing.assert_array_equal(ctl.output_weights[0], 0.0)  # W starts at zero


def test_bad_input_raises_naming_the_field():
    ctl, (pos, att, vel, rates, ref, force, yaw), _ = one_sample(n=2)
    bad = force.copy()
    bad[1, 2] = np.nan
    with pytest.raises(ModelError) as info:
        ctl.update(pos, att, vel, rates, ref, bad, yaw)
    assert info.value.field == "quad_controller.rope_forces"
    with pytest.raises(ModelError, match="quad_controller.velocity"):
        ctl.update(pos, att, vel[:1], rates, ref, force, yaw)
    with pytest.raises(ModelError, match="quad_controller.yaw"):
        ctl.update(pos, att, vel, rates, ref, force, np.zeros(3))
    with pytest.raises(ModelError, match="quad_controller.reference"):
        ctl.update(pos, att, vel, rates, ref.value, force, yaw)
    locked = att.copy()
    locked[0, 1] = np.pi / 2
    with pytest.raises(GimbalLockError):
        ctl.update(pos, locked, vel, rates, ref, force, yaw)
    fresh = QuadController(paper_quad(), QuadGains(), 2, DT)
    with pytest.raises(ModelError, match="quad_controller.reset"):
        fresh.update(pos, att, vel, rates, ref, force, yaw)


@pytest.mark.parametrize("kwargs,field", [
    (dict(n=0), "quad_controller.n"),
    (dict(dt=-0.02), "quad_controller.dt"),
    (dict(attitude_filter=(0.0, 1.0)), "filter.frequency"),
    (dict(adaptive_params="on"), "quad_controller.adaptive_params"),
])
def test_bad_settings_raise_naming_the_field(kwargs, field):
    with pytest.raises(ModelError) as info:
        QuadController(paper_quad(), **kwargs)
    assert info.value.field == field


@pytest.mark.parametrize("name,value", [("kp_position", 0.0), ("kd_attitude", [1.0, -1.0, 1.0]),
                                        ("kp_attitude", "high")])
def test_bad_gains_raise_naming_the_field(name, value):
    with pytest.raises(ModelError) as info:
        QuadGains(**{name: value})
    assert info.value.field == f"quad_gains.{name}"


def test_bad_envelope_raises():
    with pytest.raises(ModelError, match="envelope.max_tilt"):
        ThrustEnvelope(max_tilt=2.0)
