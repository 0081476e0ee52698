"""The command generator C: quad-rotor references (16) and the exact second-order filter."""

from __future__ import annotations

import numpy as np
import pytest

from control.command import (
    CommandFilter,
    CommandGenerator,
    FilterSpec,
    quad_references,
    rope_directions,
)
from dynamics.errors import ModelError
from dynamics.rotations import rotation

TIE = np.array([[2.0, 1.0, 0.2], [2.0, -1.0, 0.2], [-2.0, -1.0, 0.2], [-2.0, 1.0, 0.2]])


def continuous_filter_rk4(spec: FilterSpec, dt: float, commands: np.ndarray,
                          fine: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """Value and rate at the sample instants of x'' = w^2 (u - x) - 2 zeta w x' from rest,
    ``u`` held over each sample, by RK4 with ``fine`` steps per sample."""
    w, z = spec.frequency, spec.damping
    h = dt / fine
    state = np.zeros(2)
    values, rates = [], []
    for u in commands:
        values.append(state[0])
        rates.append(state[1])

        def f(s, u=u):
            return np.array([s[1], w * w * (u - s[0]) - 2.0 * z * w * s[1]])

        for _ in range(fine):
            k1 = f(state)
            k2 = f(state + 0.5 * h * k1)
            k3 = f(state + 0.5 * h * k2)
            k4 = f(state + h * k3)
            state = state + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    values.append(state[0])
    rates.append(state[1])
    return np.array(values), np.array(rates)


# -- the filter -------------------------------------------------------------------------------
@pytest.mark.parametrize("frequency,damping", [(25.0, 1.0), (8.0, 0.5), (40.0, 0.7)])
def test_filter_steady_state_equals_the_command(frequency, damping):
    filt = CommandFilter(frequency, damping, 0.02, (2, 3))
    command = np.arange(6.0).reshape(2, 3) - 2.5
    for _ in range(2000):
        out = filt.update(command)
    np.testing.assert_allclose(out.value, command, atol=1e-9)
    np.testing.assert_allclose(out.rate, 0.0, atol=1e-9)
    np.testing.assert_allclose(out.acceleration, 0.0, atol=1e-9)


@pytest.mark.parametrize("frequency,damping,dt", [(20.0, 1.0, 0.02), (5.0, 0.5, 0.02),
                                                  (30.0, 0.7, 0.01)])
def test_filter_follows_a_ramp_with_the_second_order_lag(frequency, damping, dt):
    # continuous theory: x lags a ramp by 2 zeta / w; the sampled (held) ramp trails by a
    # further dt / 2 on average
    slope = 0.7
    filt = CommandFilter(frequency, damping, dt)
    steps = int(round(40.0 / (damping * frequency) / dt)) + 200
    for k in range(steps):
        out = filt.update(slope * k * dt)
    lag = (slope * (steps - 1) * dt - out.value) / slope
    assert lag == pytest.approx(2.0 * damping / frequency + dt / 2.0, abs=2e-5)
    assert out.acceleration == pytest.approx(0.0, abs=1e-9)  # the mean over a sample
    assert out.rate == pytest.approx(slope, rel=0.02)


def test_filter_rate_is_the_derivative_of_its_value():
    def run(dt):
        filt = CommandFilter(15.0, 0.8, dt)
        t = np.arange(int(round(12.0 / dt))) * dt
        outs = [filt.update(np.sin(1.3 * tk) + 0.5 * np.cos(0.4 * tk)) for tk in t]
        value = np.array([o.value for o in outs])
        rate = np.array([o.rate for o in outs])
        acc = np.array([o.acceleration for o in outs])
        settled = t[:-1] > 1.0
        gap = np.abs(np.diff(value) / dt - rate[:-1])[settled]
        # the reported acceleration is exactly the rate's increment per sample (its mean)
        np.testing.assert_allclose(np.diff(rate) / dt, acc[:-1], atol=1e-9)
        return gap.max(), np.abs(acc).max()

    coarse, acc_max = run(0.02)
    fine, _ = run(0.01)
    # forward difference - rate = (1/dt) int (x'(t) - x'_k) dt: bounded by dt max|x''| / 2
    assert coarse < 0.02 * acc_max
    assert 1.6 < coarse / fine < 2.4  # first order in dt


@pytest.mark.parametrize("frequency,damping", [(25.0, 1.0), (60.0, 0.3)])
def test_filter_discretisation_is_exact(frequency, damping):
    spec = FilterSpec(frequency, damping)
    dt = 0.02
    commands = np.random.default_rng(3).normal(0.0, 1.0, 40)
    filt = CommandFilter(frequency, damping, dt)
    outs = [filt.update(u) for u in commands]
    ref_value, ref_rate = continuous_filter_rk4(spec, dt, commands)
    np.testing.assert_allclose([o.value for o in outs], ref_value[:-1], atol=1e-9)
    np.testing.assert_allclose([o.rate for o in outs], ref_rate[:-1], atol=1e-7)
    np.testing.assert_allclose([o.acceleration for o in outs], np.diff(ref_rate) / dt,
                               atol=1e-6)


def test_filter_elements_are_independent_scalar_filters():
    dt = 0.01
    vec = CommandFilter(10.0, 0.9, dt, (3, 2))
    scalars = [[CommandFilter(10.0, 0.9, dt) for _ in range(2)] for _ in range(3)]
    rng = np.random.default_rng(0)
    start = rng.normal(size=(3, 2))
    vec.reset(start, rate=0.5)
    for i in range(3):
        for j in range(2):
            scalars[i][j].reset(start[i, j], rate=0.5)
    for _ in range(50):
        u = rng.normal(size=(3, 2))
        out = vec.update(u)
        for i in range(3):
            for j in range(2):
                one = scalars[i][j].update(u[i, j])
                assert out.value[i, j] == pytest.approx(float(one.value), abs=1e-14)
                assert out.acceleration[i, j] == pytest.approx(float(one.acceleration),
                                                               abs=1e-12)


def test_filter_reset_sets_value_and_rate():
    filt = CommandFilter(10.0, 1.0, 0.02, (2,))
    filt.reset([1.0, 2.0], rate=[0.5, -0.5])
    out = filt.update([1.0, 2.0])
    np.testing.assert_array_equal(out.value, [1.0, 2.0])
    np.testing.assert_array_equal(out.rate, [0.5, -0.5])
    # released at a rate it keeps moving the way it went
    assert filt.value[0] > 1.0 and filt.value[1] < 2.0


@pytest.mark.parametrize("kwargs,field", [
    (dict(frequency=0.0, damping=1.0, dt=0.02), "filter.frequency"),
    (dict(frequency=10.0, damping=-1.0, dt=0.02), "filter.damping"),
    (dict(frequency=10.0, damping=1.0, dt=0.0), "filter.dt"),
])
def test_filter_rejects_bad_parameters(kwargs, field):
    with pytest.raises(ModelError) as info:
        CommandFilter(**kwargs)
    assert info.value.field == field


def test_filter_rejects_bad_commands():
    filt = CommandFilter(10.0, 1.0, 0.02, (2,))
    with pytest.raises(ModelError, match="filter.command"):
        filt.update([1.0, np.nan])
    with pytest.raises(ModelError, match="filter.command"):
        filt.update(np.zeros(3))
    np.testing.assert_array_equal(filt.value, 0.0)  # a refused command leaves no trace


# -- (16) -------------------------------------------------------------------------------------
def test_references_put_each_quad_at_rope_length_along_its_force():
    rng = np.random.default_rng(1)
    eta = np.array([0.1, -0.2, 0.7])
    rot = rotation(eta)
    xi = np.array([3.0, -1.0, 12.0])
    forces = rng.normal(0.0, 2.0, (4, 3)) + [0.0, 0.0, 8.0]
    lengths = np.array([20.0, 18.0, 22.0, 20.0])
    refs = quad_references(xi, rot, TIE, forces, lengths)
    tie_world = TIE @ rot.T + xi
    rope = refs - tie_world
    np.testing.assert_allclose(np.linalg.norm(rope, axis=1), lengths, rtol=1e-12)
    unit = forces / np.linalg.norm(forces, axis=1)[:, None]
    np.testing.assert_allclose(rope / lengths[:, None], unit, atol=1e-12)


def test_slack_rope_falls_back_to_previous_direction_or_vertical():
    forces = np.array([[1.0, 0.0, 1.0], [0.0, 0.0, 1e-9], [0.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    previous = np.array([[0.0, 0.0, 1.0], [3.0, 0.0, 4.0], [0.0, 1.0, 1.0], [1.0, 0.0, 0.0]])
    dirs = rope_directions(forces, previous)
    np.testing.assert_allclose(dirs[0], [2**-0.5, 0.0, 2**-0.5])
    np.testing.assert_allclose(dirs[1], [0.6, 0.0, 0.8])  # slack: previous, normalised
    np.testing.assert_allclose(dirs[2], [0.0, 2**-0.5, 2**-0.5])
    np.testing.assert_allclose(dirs[3], [0.0, 1.0, 0.0])
    vertical = rope_directions(forces)
    np.testing.assert_allclose(vertical[1], [0.0, 0.0, 1.0])
    np.testing.assert_allclose(vertical[2], [0.0, 0.0, 1.0])


@pytest.mark.parametrize("lengths,field", [(np.array([20.0, 20.0, -1.0, 20.0]), "lengths"),
                                           (np.array([20.0, 20.0]), "lengths")])
def test_references_reject_bad_lengths(lengths, field):
    with pytest.raises(ModelError) as info:
        quad_references(np.zeros(3), np.eye(3), TIE, np.tile([0, 0, 1.0], (4, 1)), lengths)
    assert info.value.field == field


def test_generator_starts_at_rest_on_the_references_and_keeps_slack_directions():
    gen = CommandGenerator(TIE, 20.0, FilterSpec(4.0, 1.0), 0.02)
    xi, rot = np.array([0.0, 0.0, 5.0]), rotation(np.array([0.0, 0.0, 0.3]))
    forces = np.array([[1.0, 0.5, 7.0], [1.0, -0.5, 7.0], [-1.0, -0.5, 7.0], [-1.0, 0.5, 7.0]])
    gen.reset(xi, rot, forces)
    target = quad_references(xi, rot, TIE, forces, np.full(4, 20.0))
    out = gen.update(xi, rot, forces)
    np.testing.assert_allclose(out.value, target, atol=1e-12)
    np.testing.assert_allclose(out.rate, 0.0, atol=1e-12)
    slack = forces.copy()
    slack[2] = 0.0
    for _ in range(300):
        out = gen.update(xi, rot, slack)
    np.testing.assert_allclose(out.value, target, atol=1e-9)  # rope 3 kept its direction
    np.testing.assert_allclose(gen.directions[2], forces[2] / np.linalg.norm(forces[2]))
