"""The coupled system: vectorised derivative, rope and failure semantics, RK4, state layout.

The reference for every body is the single-body code (``RigidBody.accelerations``,
``Quadrotor.translational_acceleration``), which the vectorised derivative must match to
1e-9 relative. Random states are drawn from seeded generators; attitudes keep
``|theta| <= 0.6`` rad.
"""

from __future__ import annotations

import numpy as np
import pytest

from dynamics import (
    CoupledSystem,
    ElasticRope,
    GaussianGust,
    PlantInput,
    RigidBody,
    SteadyWind,
    SumOfWinds,
    SystemState,
)
from dynamics.rotations import E3, rotation
from tests.coupled_systems import (
    PAPER_TIE_POINTS,
    REST,
    W_MAX,
    _close,
    _input,
    _quad,
    _reference,
    _state,
    _system,
)


@pytest.mark.parametrize("rope", ["ideal", "elastic"])
@pytest.mark.parametrize("full_inertia", [False, True])
@pytest.mark.parametrize("n", [1, 4, 7])
def test_derivative_matches_single_body_code(rope, full_inertia, n):
    system = _system(n, rope, full_inertia, wind=GaussianGust.paper(), mixed_quads=n == 7)
    rng = np.random.default_rng(100 + n)
    for t in (0.0, 24.0, 36.5):
        x = _state(system, rng)
        u = _input(n, rng)
        _close(system.derivative(t, x, u), _reference(system, t, x, u))


@pytest.mark.parametrize("rope", ["ideal", "elastic"])
def test_derivative_with_paper_inertia_and_saturated_rotors(rope):
    """diag(1, 2, 4) and rotor commands outside [0, w_max^2] (the plant clips them)."""
    system = _system(4, rope, paper_inertia=True)
    rng = np.random.default_rng(7)
    x = _state(system, rng)
    speeds = rng.uniform(-0.5, 1.5, size=(4, 4)) * W_MAX**2
    u = PlantInput(speeds, rng.normal(size=(4, 3)))
    _close(system.derivative(1.0, x, u), _reference(system, 1.0, x, u))
    clipped = PlantInput(np.clip(speeds, 0.0, W_MAX**2), u.rope_forces)
    np.testing.assert_array_equal(system.derivative(1.0, x, u),
                                  system.derivative(1.0, x, clipped))


@pytest.mark.parametrize(("on_load", "on_quads"), [(True, False), (False, True), (False, False)])
def test_wind_reaches_only_the_chosen_bodies(on_load, on_quads):
    system = _system(3, "elastic", wind=SteadyWind([3.0, -1.0, 0.5]), wind_on_load=on_load,
                     wind_on_quads=on_quads)
    calm = _system(3, "elastic")
    rng = np.random.default_rng(3)
    x, u = _state(system, rng), _input(3, rng)
    diff = (system.derivative(0.0, x, u) - calm.derivative(0.0, x, u)).reshape(4, 4, 3)
    expected_load = np.array([3.0, -1.0, 0.5]) / 3.0 if on_load else np.zeros(3)
    expected_quad = np.array([3.0, -1.0, 0.5]) / 2.0 if on_quads else np.zeros(3)
    _close(diff[0, 2], expected_load, 1e-12)
    for i in range(3):
        _close(diff[i + 1, 2], expected_quad, 1e-12)
    np.testing.assert_allclose(diff[:, 3], 0.0, atol=1e-12)  # wind acts at the CoM


def test_derivative_accepts_a_system_state():
    system = _system(2)
    rng = np.random.default_rng(4)
    x, u = _state(system, rng), _input(2, rng)
    state = SystemState.from_vector(x, 2)
    np.testing.assert_array_equal(system.derivative(0.0, state, u), system.derivative(0.0, x, u))


# -- ideal ropes, elastic ropes, momentum ---------------------------------------------------
def test_ideal_ropes_give_the_load_the_forces_and_the_quads_their_opposite():
    """Whatever the quads' positions (the geometry is only a reference)."""
    system = _system(4, "ideal")
    rng = np.random.default_rng(5)
    x = _state(system, rng, spread=0.0)
    bodies = x.reshape(5, 4, 3)
    bodies[0, 1] = 0.0  # level load: world torque = body torque
    bodies[:, 3] = 0.0  # no rates: no gyroscopic terms
    forces = np.array([[1.0, 2.0, 9.0], [-1.0, 2.0, 7.0], [0.0, -3.0, 8.0], [2.0, 0.0, 6.0]])
    u = PlantInput(np.zeros((4, 4)), forces)  # no thrust
    acc = system.derivative(0.0, x, u).reshape(5, 4, 3)
    _close(3.0 * (acc[0, 2] + system.load.gravity * E3), forces.sum(axis=0), 1e-12)
    for i in range(4):
        _close(2.0 * (acc[i + 1, 2] + system.load.gravity * E3), -forces[i], 1e-12)
    torque = np.cross(PAPER_TIE_POINTS, forces).sum(axis=0)
    _close(acc[0, 3], torque / np.array([1.0, 2.0, 2.5]), 1e-12)
    moved = x.copy().reshape(5, 4, 3)
    moved[1:, 0] += rng.normal(size=(4, 3)) * 5.0
    np.testing.assert_array_equal(system.derivative(0.0, moved.ravel(), u)[:24], acc.ravel()[:24])


def _external_force(system: CoupledSystem, t: float, x: np.ndarray, u: PlantInput):
    """Gravity + wind on every body + each quad's thrust R u e3 (the only external forces)."""
    bodies = x.reshape(system.n + 1, 4, 3)
    total = -(system.load.mass + sum(q.mass for q in system.quads)) * system.load.gravity * E3
    total = total + (system.n + 1) * system.wind.force(t)
    for i, quad in enumerate(system.quads):
        thrust, _ = quad.thrust_and_torque(quad.saturate(u.rotor_speeds_sq[i])[0])
        total = total + u.motor_ok[i] * rotation(bodies[i + 1, 1]) @ (thrust * E3)
    return total


@pytest.mark.parametrize("rope", ["ideal", "elastic"])
def test_rope_forces_are_internal_total_force_is_gravity_wind_and_thrust(rope):
    system = _system(5, rope, wind=SumOfWinds(GaussianGust.paper(), SteadyWind([1.0, 0, 0])),
                     mixed_quads=True)
    rng = np.random.default_rng(6)
    for t in (0.0, 25.0, 40.0):
        x, u = _state(system, rng), _input(5, rng, motor_ok=np.array([1, 1, 0, 1, 1], bool))
        acc = system.derivative(t, x, u).reshape(6, 4, 3)[:, 2]
        masses = np.array([system.load.mass] + [q.mass for q in system.quads])
        momentum_rate = (masses[:, None] * acc).sum(axis=0)
        _close(momentum_rate, _external_force(system, t, x, u), 1e-11)
        assert np.abs(system.rope_forces(x, u)).max() > 1.0  # the ropes did pull


def test_elastic_rope_forces_follow_the_geometry():
    system = _system(4, "elastic")
    rng = np.random.default_rng(8)
    x, u = _state(system, rng), _input(4, rng)
    tie_pos, tie_vel = system.tie_points_world(x)
    bodies = x.reshape(5, 4, 3)
    expected = system.rope.force_on_load(tie_pos, tie_vel, bodies[1:, 0], bodies[1:, 2])
    np.testing.assert_array_equal(system.rope_forces(x, u), expected)
    # the allocated forces in u are ignored by elastic ropes
    other = PlantInput(u.rotor_speeds_sq, None)
    np.testing.assert_array_equal(system.derivative(0.0, x, u), system.derivative(0.0, x, other))


def test_slack_elastic_rope_transmits_nothing_even_while_stretching():
    """Quad 0 is 0.1 m inside the rest length and flies away from its tie point at 5 m/s
    (k s + c s_dot = -40 + 125 > 0): its rope must still pull nothing."""
    system = _system(4, "elastic")
    rng = np.random.default_rng(18)
    x, u = _state(system, rng), _input(4, rng)
    bodies = x.reshape(5, 4, 3)
    tie_pos, tie_vel = system.tie_points_world(x)
    away = (bodies[1, 0] - tie_pos[0]) / np.linalg.norm(bodies[1, 0] - tie_pos[0])
    bodies[1, 0] = tie_pos[0] + (REST - 0.1) * away
    bodies[1, 2] = tie_vel[0] + 5.0 * away
    forces = system.rope_forces(x, u)
    np.testing.assert_array_equal(forces[0], 0.0)
    assert np.abs(forces[1:]).min() > 0.0
    _close(system.derivative(0.0, x, u), _reference(system, 0.0, x, u))


def test_tie_points_world_velocity_is_the_time_derivative_of_position():
    """Central difference along the state's own rates, h = 1e-6 s, tolerance 1e-7."""
    system = _system(4, "elastic")
    x = _state(system, np.random.default_rng(9))
    bodies = x.reshape(5, 4, 3)
    h = 1e-6
    ahead, behind = bodies.copy(), bodies.copy()
    ahead[:, :2] += h * bodies[:, 2:]
    behind[:, :2] -= h * bodies[:, 2:]
    numeric = (system.tie_points_world(ahead.ravel())[0]
               - system.tie_points_world(behind.ravel())[0]) / (2 * h)
    positions, velocities = system.tie_points_world(x)
    np.testing.assert_allclose(velocities, numeric, atol=1e-7)
    np.testing.assert_allclose(positions, bodies[0, 0] + PAPER_TIE_POINTS
                               @ rotation(bodies[0, 1]).T, atol=1e-12)


# -- failures --------------------------------------------------------------------------------
@pytest.mark.parametrize("rope", ["ideal", "elastic"])
def test_a_cut_rope_transmits_nothing(rope):
    system = _system(4, rope)
    rng = np.random.default_rng(10)
    x, u = _state(system, rng), _input(4, rng)
    intact = np.array([True, False, True, True])
    cut = PlantInput(u.rotor_speeds_sq, u.rope_forces, rope_intact=intact)
    forces = system.rope_forces(x, cut)
    np.testing.assert_array_equal(forces[1], 0.0)
    assert np.abs(forces[[0, 2, 3]]).min() > 0.0
    _close(system.derivative(0.0, x, cut), _reference(system, 0.0, x, cut))
    # the cut quad feels only gravity and its thrust; the load loses exactly that rope
    full = system.rope_forces(x, u)
    diff = (system.derivative(0.0, x, cut) - system.derivative(0.0, x, u)).reshape(5, 4, 3)
    _close(diff[0, 2], -full[1] / 3.0, 1e-12)
    _close(diff[2, 2], full[1] / 2.0, 1e-12)
    np.testing.assert_allclose(diff[[1, 3, 4], 2], 0.0, atol=1e-12)


def test_a_failed_motor_set_produces_no_thrust_and_no_torque():
    system = _system(4, "ideal")
    rng = np.random.default_rng(11)
    x, u = _state(system, rng), _input(4, rng)
    failed = PlantInput(u.rotor_speeds_sq, u.rope_forces,
                        motor_ok=np.array([True, True, True, False]))
    acc = system.derivative(0.0, x, failed).reshape(5, 4, 3)
    bodies = x.reshape(5, 4, 3)
    quad = system.quads[3]
    _close(acc[4, 2], quad.translational_acceleration(bodies[4, 1], 0.0, u.rope_forces[3]),
           1e-12)
    _, free = quad.body.accelerations(bodies[4, 1], bodies[4, 3], np.zeros(3), np.zeros(3))
    _close(acc[4, 3], free, 1e-12)
    healthy = system.derivative(0.0, x, u).reshape(5, 4, 3)
    np.testing.assert_array_equal(acc[:4], healthy[:4])
    assert np.abs(acc[4, 2] - healthy[4, 2]).max() > 1.0


# -- integration ------------------------------------------------------------------------------
def _smooth_case():
    """Ideal ropes (no kinks), constant inputs, and a short gust inside the interval."""
    gust = GaussianGust([3.0, -2.0, 1.0], [0.4, 0.5, 0.6], [0.2, 0.3, 0.25])
    system = _system(4, "ideal", wind=gust)
    rng = np.random.default_rng(12)
    x0 = _state(system, rng)
    x0.reshape(5, 4, 3)[:, 3] *= 0.5
    u = PlantInput(np.full((4, 4), 0.4 * W_MAX**2) + rng.normal(size=(4, 4)) * 2e3,
                   np.tile([0.0, 0.0, 8.0], (4, 1)) + rng.normal(size=(4, 3)))
    return system, x0, u


def _integrate(system, x, u, dt, duration):
    steps = int(round(duration / dt))
    for k in range(steps):
        x = system.step(k * dt, x, dt, u)
    return x


def test_rk4_converges_at_fourth_order():
    """Over 1 s: errors at dt = 0.1 and 0.05 s against dt = 0.05 / 16 s; halving dt must
    divide the error by 16 +- 25% (12 to 20). The gust makes the right-hand side depend on
    time, so a wind evaluated at the wrong stage times would drop the order."""
    system, x0, u = _smooth_case()
    reference = _integrate(system, x0, u, 0.05 / 16, 1.0)
    coarse = np.abs(_integrate(system, x0, u, 0.1, 1.0) - reference).max()
    fine = np.abs(_integrate(system, x0, u, 0.05, 1.0) - reference).max()
    assert fine > 1e-11  # still far above round-off: the ratio means something
    assert 12.0 < coarse / fine < 20.0


def test_substeps_equal_repeated_steps():
    system, x0, u = _smooth_case()
    one = system.step(0.3, x0, 0.02, u, substeps=4)
    many = x0
    for k in range(4):
        many = system.step(0.3 + k * 0.005, many, 0.005, u)
    np.testing.assert_allclose(one, many, rtol=0.0, atol=1e-13)


SPIN = 1.5
"""rad/s: the spinning squadron of the energy test."""


def _spinning_squadron(damping: float):
    """Load level at the origin spinning at SPIN about z; each quad on the horizontal radial
    line through its tie point, orbiting with the load, its rope stretched to supply the
    centripetal force (m SPIN^2 r = k s), then perturbed (+-0.1 m, +-0.5 m/s): the ropes
    stay taut (no slack kink), the load is pulled off-axis and rocks."""
    load = RigidBody(3.0, [1.0, 2.0, 2.5], name="load")
    system = CoupledSystem(load, _quad(), PAPER_TIE_POINTS, ElasticRope(REST, 400.0, damping))
    rng = np.random.default_rng(13)
    bodies = np.zeros((5, 4, 3))
    bodies[0, 3] = [0.0, 0.0, SPIN]
    for i, tie in enumerate(PAPER_TIE_POINTS):
        radial = np.array([tie[0], tie[1], 0.0]) / np.hypot(tie[0], tie[1])
        stretch = 2.0 * SPIN**2 * (np.hypot(tie[0], tie[1]) + REST) / (400.0 - 2.0 * SPIN**2)
        bodies[i + 1, 0] = tie + (REST + stretch + rng.uniform(-0.1, 0.1)) * radial
        bodies[i + 1, 2] = np.cross([0.0, 0.0, SPIN], bodies[i + 1, 0])
        bodies[i + 1, 2] += rng.uniform(-0.5, 0.5, size=3)
    return system, bodies.ravel()


def _energy_run(damping: float, steps=1000, dt=0.002):
    """No thrust, no wind: energy and stored rope energy along the run."""
    system, x = _spinning_squadron(damping)
    u = PlantInput(np.zeros((4, 4)))
    energy, stored, stretch = [system.mechanical_energy(x)], [], []
    for k in range(steps):
        x = system.step(k * dt, x, dt, u)
        energy.append(system.mechanical_energy(x))
        tie, _ = system.tie_points_world(x)
        quads = x.reshape(5, 4, 3)[1:, 0]
        stored.append(system.rope.potential_energy(tie, quads).sum())
        stretch.append(np.linalg.norm(quads - tie, axis=1).min() - REST)
    return np.array(energy), np.array(stored), min(stretch), x


def test_undamped_elastic_ropes_conserve_mechanical_energy():
    """Kinetic + gravity (m g z) + elastic energy over 2 s at dt = 2 ms (the rope mode,
    400 N/m on 2 kg, has a ~0.44 s period) with the ropes taut throughout (a slack rope's
    tension kink would lower RK4's order). The ropes exchange joules with the bodies; the
    total must stay within 1e-6 of that exchange. The same run with damping 5 N s/m must lose
    at least 10% of it and never gain, so the check can tell dissipation from conservation."""
    energy, stored, min_stretch, x = _energy_run(0.0)
    assert min_stretch > 0.0  # taut throughout
    exchanged = stored.max() - stored.min()
    assert exchanged > 1.0  # the ropes did work back and forth
    assert np.abs(x.reshape(5, 4, 3)[0, 1, :2]).max() > 1e-3  # the load was rocked
    assert np.abs(energy - energy[0]).max() < 1e-6 * exchanged
    damped, _, _, _ = _energy_run(5.0)
    assert damped[-1] < damped[0] - 0.1 * exchanged
    assert np.all(np.diff(damped) < 1e-6 * exchanged)


# -- state layout and bad input ---------------------------------------------------------------
