"""The rigid body (paper (1)-(5), NOTES sections 1-2): Coriolis forms, invariants, inputs."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dynamics import ModelError, RigidBody, UnphysicalInertiaWarning, require_physical
from dynamics.rotations import E3, body_rate_map, body_rate_map_dot, rotation, world_rate_map

PHYSICAL = np.diag([1.0, 2.0, 2.5])
rate = st.floats(-3.0, 3.0)
states = st.tuples(
    st.tuples(st.floats(-np.pi, np.pi), st.floats(-1.3, 1.3), st.floats(-np.pi, np.pi)),
    st.tuples(rate, rate, rate),
).map(lambda pair: (np.array(pair[0]), np.array(pair[1])))


@st.composite
def inertias(draw):
    """A random symmetric positive-definite inertia (principal moments in [0.5, 3])."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q @ np.diag(rng.uniform(0.5, 3.0, size=3)) @ q.T


def _body(inertia=PHYSICAL, mass=3.0) -> RigidBody:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnphysicalInertiaWarning)
        return RigidBody(mass, inertia)


@given(states, inertias())
def test_the_two_coriolis_forms_agree(state, inertia):
    """NOTES 2: J_eta_dot eta_dot - 1/2 d/deta(eta_dot^T J_eta eta_dot)
    == W^T (J W_dot eta_dot + omega x J omega), to 1e-9 relative."""
    eta, eta_dot = state
    body = _body(inertia)
    newton = body.coriolis(eta, eta_dot)
    lagrange = body.coriolis_lagrange(eta, eta_dot)
    np.testing.assert_allclose(lagrange, newton, atol=1e-9 * (1 + np.abs(newton).max()))


@given(states, inertias(), st.tuples(rate, rate, rate).map(np.array))
def test_accelerations_satisfy_euler_equations_in_the_body_frame(state, inertia, torque_world):
    """The corrected (5) is Newton-Euler pre-multiplied by W^T: with omega = W eta_dot,
    J (W eta_ddot + W_dot eta_dot) + omega x J omega == R^T tau_world (to 1e-9)."""
    eta, eta_dot = state
    body = _body(inertia)
    _, eta_ddot = body.accelerations(eta, eta_dot, np.zeros(3), torque_world)
    w = body_rate_map(eta)
    omega = w @ eta_dot
    omega_dot = w @ eta_ddot + body_rate_map_dot(eta, eta_dot) @ eta_dot
    lhs = inertia @ omega_dot + np.cross(omega, inertia @ omega)
    np.testing.assert_allclose(lhs, rotation(eta).T @ torque_world,
                               atol=1e-9 * (1 + np.abs(lhs).max()))


def _rk4_free(body: RigidBody, state: np.ndarray, dt: float) -> np.ndarray:
    """One RK4 step of a body under zero net force (gravity cancelled) and zero torque."""
    def f(s):
        xi_ddot, eta_ddot = body.accelerations(s[3:6], s[9:12], body.mass * body.gravity * E3,
                                               np.zeros(3))
        return np.concatenate([s[6:9], s[9:12], xi_ddot, eta_ddot])
    k1 = f(state)
    k2 = f(state + 0.5 * dt * k1)
    k3 = f(state + 0.5 * dt * k2)
    k4 = f(state + dt * k3)
    return state + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_torque_free_body_keeps_energy_and_world_angular_momentum():
    """10 s of RK4 at dt = 0.01 s, inertia diag(1, 2, 2.5), spin mostly about the major axis
    (omega_b = (0.3, -0.2, 1.5) rad/s from eta = (0.1, 0.2, 0.3)): theta stays within
    +-0.5 rad. Kinetic energy and world angular momentum drift < 1e-7 relative."""
    body = _body()
    eta0 = np.array([0.1, 0.2, 0.3])
    eta_dot0 = np.linalg.solve(body_rate_map(eta0), np.array([0.3, -0.2, 1.5]))
    state = np.concatenate([np.zeros(3), eta0, [0.4, -0.1, 0.2], eta_dot0])
    energy0 = body.kinetic_energy(state[6:9], state[3:6], state[9:12])
    momentum0 = body.angular_momentum_world(state[3:6], state[9:12])
    max_pitch = 0.0
    for _ in range(1000):
        state = _rk4_free(body, state, 0.01)
        max_pitch = max(max_pitch, abs(state[4]))
    assert max_pitch < 0.5  # the case never approaches gimbal lock
    energy = body.kinetic_energy(state[6:9], state[3:6], state[9:12])
    momentum = body.angular_momentum_world(state[3:6], state[9:12])
    assert abs(energy - energy0) < 1e-7 * energy0
    np.testing.assert_allclose(momentum, momentum0, atol=1e-7 * np.linalg.norm(momentum0))
    # it did rotate: the attitude moved by more than a radian in yaw
    assert abs(state[5] - eta0[2]) > 1.0


def test_free_fall_under_gravity():
    """Zero force: xi_ddot = -g e3 exactly, eta_ddot = 0 for a body at rest in rotation."""
    body = _body()
    xi_ddot, eta_ddot = body.accelerations(np.array([0.3, -0.2, 1.0]), np.zeros(3),
                                           np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(xi_ddot, -body.gravity * E3, atol=1e-15)
    np.testing.assert_allclose(eta_ddot, 0.0, atol=1e-15)


def test_world_torque_enters_through_q_transpose():
    """tau_eta = Q^T tau_world: a pure world-z torque on a level body spins it in yaw only,
    with psi_ddot = tau / J_zz."""
    body = _body()
    _, eta_ddot = body.accelerations(np.zeros(3), np.zeros(3), np.zeros(3),
                                     np.array([0.0, 0.0, 5.0]))
    np.testing.assert_allclose(eta_ddot, [0.0, 0.0, 5.0 / 2.5], atol=1e-12)
    eta = np.array([0.2, -0.3, 0.4])
    _, eta_ddot = body.accelerations(eta, np.zeros(3), np.zeros(3), np.array([1.0, 2.0, 3.0]))
    j_eta = body.inertia_eta(eta)
    np.testing.assert_allclose(j_eta @ eta_ddot, world_rate_map(eta).T @ [1.0, 2.0, 3.0],
                               atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mass": 0.0}, "body.mass"),
        ({"mass": -1.0}, "body.mass"),
        ({"mass": float("nan")}, "body.mass"),
        ({"mass": True}, "body.mass"),
        ({"inertia": [[1.0, 0.2, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 2.5]]}, "body.inertia"),
        ({"inertia": np.diag([1.0, -2.0, 2.5])}, "body.inertia"),
        ({"inertia": np.zeros((3, 3))}, "body.inertia"),
        ({"inertia": np.eye(2)}, "body.inertia"),
        ({"inertia": [1.0, 2.0]}, "body.inertia"),
        ({"inertia": np.diag([1.0, np.nan, 2.5])}, "body.inertia"),
        ({"gravity": 0.0}, "body.gravity"),
    ],
)
def test_bad_parameters_raise_model_error_naming_the_field(kwargs, field):
    args = {"mass": 3.0, "inertia": PHYSICAL} | kwargs
    with pytest.raises(ModelError) as info:
        RigidBody(**args)
    assert info.value.field == field
    assert isinstance(info.value, ValueError)
    assert field in str(info.value)


@pytest.mark.parametrize(
    ("args", "field"),
    [
        ((np.zeros(2), np.zeros(3), np.zeros(3), np.zeros(3)), "body.eta"),
        ((np.zeros(3), [0.0, np.nan, 0.0], np.zeros(3), np.zeros(3)), "body.eta_dot"),
        ((np.zeros(3), np.zeros(3), np.zeros((3, 1)), np.zeros(3)), "body.force"),
        ((np.zeros(3), np.zeros(3), np.zeros(3), [0.0, 0.0, np.inf]), "body.torque"),
    ],
)
def test_bad_accelerations_inputs_raise_naming_the_field(args, field):
    with pytest.raises(ModelError) as info:
        _body().accelerations(*args)
    assert info.value.field == field


def test_paper_inertia_warns_unphysical_and_still_works():
    """NOTES 6: diag(1, 2, 4) breaks 1 + 2 >= 4; accepted with a warning, refused on demand."""
    with pytest.warns(UnphysicalInertiaWarning):
        body = RigidBody(3.0, np.diag([1.0, 2.0, 4.0]))
    body.accelerations(np.zeros(3), np.ones(3), np.zeros(3), np.ones(3))
    with pytest.raises(ModelError) as info:
        require_physical(body)
    assert info.value.field == "body.inertia"


def test_physical_inertia_does_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        body = RigidBody(3.0, PHYSICAL)
    assert require_physical(body) is body
