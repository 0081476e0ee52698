"""Rotations and rate maps (paper (3), NOTES section 1), pinned against independent forms.

Finite differences are central with step ``h = 1e-6`` (error ~ h^2 ~ 1e-12 times the third
derivative, plus round-off ~ 1e-16 / h ~ 1e-10); their tolerance is ``1e-7`` absolute.
Identities that involve no differencing are checked to ``1e-12``.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dynamics import GimbalLockError, ModelError
from dynamics.rotations import (
    GIMBAL_TOLERANCE,
    body_rate_map,
    body_rate_map_dot,
    body_rate_map_inverse,
    body_rate_map_partials,
    check_gimbal,
    euler_from_rotation,
    rotation,
    skew,
    thrust_attitude,
    world_rate_map,
    world_rate_map_dot,
    world_rate_map_inverse_transpose,
)

H = 1e-6
FD_TOL = 1e-7

angle = st.floats(-np.pi, np.pi, allow_nan=False)
pitch = st.floats(-1.4, 1.4, allow_nan=False)  # |cos theta| >= 0.17: far from gimbal lock
rate = st.floats(-3.0, 3.0, allow_nan=False)
etas = st.tuples(angle, pitch, angle).map(np.array)
rates = st.tuples(rate, rate, rate).map(np.array)


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


@given(st.tuples(angle, angle, angle).map(np.array))
def test_rotation_is_orthonormal_with_unit_determinant(eta):
    rot = rotation(eta)
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0, abs=1e-12)


@given(st.tuples(angle, angle, angle).map(np.array))
def test_rotation_is_body_to_world_rz_ry_rx(eta):
    """NOTES 1: R = Rz(psi) Ry(theta) Rx(phi) (the transpose of the printed (3))."""
    phi, theta, psi = eta
    np.testing.assert_allclose(rotation(eta), _rz(psi) @ _ry(theta) @ _rx(phi), atol=1e-12)


def test_rotation_is_vectorised_over_leading_axes():
    eta = np.random.default_rng(0).uniform(-1, 1, size=(4, 5, 3))
    batch = rotation(eta)
    assert batch.shape == (4, 5, 3, 3)
    np.testing.assert_allclose(batch[2, 3], rotation(eta[2, 3]), atol=1e-15)


@given(etas, rates)
def test_rotation_rate_is_skew_of_world_rate_map(eta, eta_dot):
    """Rdot R^T = skew(Q eta_dot): Q of (3) gives the WORLD angular velocity (NOTES 1)."""
    r_dot = (rotation(eta + H * eta_dot) - rotation(eta - H * eta_dot)) / (2 * H)
    np.testing.assert_allclose(r_dot @ rotation(eta).T, skew(world_rate_map(eta) @ eta_dot),
                               atol=FD_TOL)


@given(etas, rates)
def test_body_rate_map_gives_body_angular_velocity(eta, eta_dot):
    """R^T Rdot = skew(W eta_dot), the BODY angular velocity (NOTES 1)."""
    r_dot = (rotation(eta + H * eta_dot) - rotation(eta - H * eta_dot)) / (2 * H)
    np.testing.assert_allclose(rotation(eta).T @ r_dot, skew(body_rate_map(eta) @ eta_dot),
                               atol=FD_TOL)


@given(etas)
def test_body_rate_map_is_rotation_transpose_times_world_rate_map(eta):
    np.testing.assert_allclose(body_rate_map(eta), rotation(eta).T @ world_rate_map(eta),
                               atol=1e-12)


@given(etas, rates)
def test_rate_map_derivatives_match_finite_differences(eta, eta_dot):
    for value, derivative in ((world_rate_map, world_rate_map_dot),
                              (body_rate_map, body_rate_map_dot)):
        numeric = (value(eta + H * eta_dot) - value(eta - H * eta_dot)) / (2 * H)
        np.testing.assert_allclose(derivative(eta, eta_dot), numeric, atol=FD_TOL)


@given(etas)
def test_body_rate_map_partials_match_finite_differences(eta):
    partials = body_rate_map_partials(eta)
    for k in range(3):
        step = np.zeros(3)
        step[k] = H
        numeric = (body_rate_map(eta + step) - body_rate_map(eta - step)) / (2 * H)
        np.testing.assert_allclose(partials[k], numeric, atol=FD_TOL)


@given(etas)
def test_inverse_maps_invert(eta):
    np.testing.assert_allclose(body_rate_map_inverse(eta) @ body_rate_map(eta), np.eye(3),
                               atol=1e-9)
    np.testing.assert_allclose(world_rate_map_inverse_transpose(eta) @ world_rate_map(eta).T,
                               np.eye(3), atol=1e-9)


@given(st.tuples(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
       .map(np.array))
def test_euler_from_rotation_inverts_rotation(eta):
    np.testing.assert_allclose(euler_from_rotation(rotation(eta)), eta, atol=1e-9)


@given(st.tuples(rate, rate, rate).map(np.array), st.tuples(rate, rate, rate).map(np.array))
def test_skew_is_the_cross_product(a, b):
    np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), atol=1e-12)


@pytest.mark.parametrize("theta", [np.pi / 2, -np.pi / 2, np.pi / 2 + 0.5 * GIMBAL_TOLERANCE])
def test_gimbal_lock_raises_naming_the_field(theta):
    eta = np.array([0.1, theta, 0.2])
    with pytest.raises(GimbalLockError) as info:
        check_gimbal(eta, "load.eta")
    assert info.value.field == "load.eta"
    assert isinstance(info.value, ModelError) and isinstance(info.value, ValueError)
    with pytest.raises(GimbalLockError):
        body_rate_map_inverse(eta)
    with pytest.raises(GimbalLockError):
        world_rate_map_inverse_transpose(eta)


def test_gimbal_check_passes_just_outside_the_tolerance():
    theta = np.arccos(2 * GIMBAL_TOLERANCE)
    check_gimbal(np.array([0.0, theta, 0.0]))  # does not raise


@given(
    st.floats(-20.0, 20.0), st.floats(-20.0, 20.0), st.floats(0.5, 40.0),
    st.floats(-3 * np.pi, 3 * np.pi),
)
def test_thrust_attitude_reproduces_the_thrust_vector(px, py, pz, yaw):
    """NOTES 4 (replaces the garbled (29)): R(phi, theta, yaw) (0, 0, u) == Phi."""
    phi_vec = np.array([px, py, pz])
    eta, thrust = thrust_attitude(phi_vec, yaw)
    assert eta[2] == yaw
    np.testing.assert_allclose(rotation(eta) @ np.array([0.0, 0.0, thrust]), phi_vec,
                               atol=1e-9 * (1 + np.linalg.norm(phi_vec)))


@settings(max_examples=20)
@given(st.integers(0, 2**32 - 1))
def test_thrust_attitude_is_vectorised(seed):
    rng = np.random.default_rng(seed)
    phi_vec = rng.normal(size=(6, 3)) + np.array([0.0, 0.0, 5.0])
    phi_vec[:, 2] = np.abs(phi_vec[:, 2]) + 0.1
    yaw = rng.uniform(-np.pi, np.pi, size=6)
    eta, thrust = thrust_attitude(phi_vec, yaw)
    produced = np.einsum("kij,kj->ki", rotation(eta), thrust[:, None] * np.array([0, 0, 1.0]))
    np.testing.assert_allclose(produced, phi_vec, atol=1e-9)
