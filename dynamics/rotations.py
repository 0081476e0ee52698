"""Euler angles, rotations and rate maps (paper (2)-(3), corrected as in NOTES section 1).

Conventions (NOTES section 1):

- ``eta = (phi, theta, psi)`` = (roll, pitch, yaw); the paper's text swaps the first two names.
- ``rotation(eta) = Rz(psi) @ Ry(theta) @ Rx(phi)`` maps BODY coordinates to WORLD
  coordinates. The matrix printed as (3) is its transpose.
- ``world_rate_map(eta)`` is the ``Q(eta)`` printed in (3): ``omega_world = Q @ eta_dot``.
- ``body_rate_map(eta)`` is ``W = R^T Q``: ``omega_body = W @ eta_dot``.

Every function here is vectorised: ``eta`` of shape ``(..., 3)`` gives matrices of shape
``(..., 3, 3)``. The rate maps are singular at ``theta = +-pi/2`` (gimbal lock); the maps that
need an inverse raise ``GimbalLockError`` when ``|cos theta| < GIMBAL_TOLERANCE``.
"""

from __future__ import annotations

import numpy as np

from squadlift.geometry import cross_rows  # noqa: F401  (re-exported)

from .errors import GimbalLockError

E3 = np.array([0.0, 0.0, 1.0])
GIMBAL_TOLERANCE = 1e-4
"""Smallest ``|cos theta|`` accepted where a rate map is inverted (condition number ~ 1e4)."""


def _matrix(rows: list[list[np.ndarray | float]], like: np.ndarray) -> np.ndarray:
    shape = like.shape
    if not shape:  # one angle set: a plain (3, 3) build is ~10x faster than broadcasting
        return np.array([[float(c) for c in row] for row in rows])
    cells = [np.broadcast_to(np.asarray(c, dtype=float), shape) for row in rows for c in row]
    return np.stack(cells, axis=-1).reshape(*shape, 3, 3)


def _angles(eta: np.ndarray) -> tuple[np.ndarray, ...]:
    eta = np.asarray(eta, dtype=float)
    if eta.shape[-1:] != (3,):
        raise GimbalLockError("eta", eta, f"has shape {eta.shape}, expected (..., 3)")
    return eta[..., 0], eta[..., 1], eta[..., 2]


def check_gimbal(eta: np.ndarray, field: str = "eta") -> None:
    """Raise ``GimbalLockError`` when any ``|cos theta|`` is below ``GIMBAL_TOLERANCE``."""
    _, theta, _ = _angles(eta)
    if np.any(np.abs(np.cos(theta)) < GIMBAL_TOLERANCE):
        raise GimbalLockError(
            field,
            np.asarray(eta),
            f"pitch theta is within {GIMBAL_TOLERANCE:g} (in cos) of +-pi/2: the Euler-angle "
            "rate maps are singular there (gimbal lock)",
        )


def rotation(eta: np.ndarray) -> np.ndarray:
    """Body-to-world rotation ``Rz(psi) Ry(theta) Rx(phi)``, ``(..., 3) -> (..., 3, 3)``.

    The paper's (3) prints the transpose of this matrix (NOTES section 1).
    """
    phi, theta, psi = _angles(eta)
    cf, sf, ct, st, cp, sp = (
        np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    )
    return _matrix(
        [
            [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
            [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
            [-st, ct * sf, ct * cf],
        ],
        phi,
    )


def world_rate_map(eta: np.ndarray) -> np.ndarray:
    """``Q(eta)`` of (3): Euler rates -> WORLD angular velocity, ``(..., 3) -> (..., 3, 3)``."""
    _, theta, psi = _angles(eta)
    ct, st, cp, sp = np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    return _matrix([[ct * cp, -sp, 0.0], [ct * sp, cp, 0.0], [-st, 0.0, 1.0]], theta)


def world_rate_map_dot(eta: np.ndarray, eta_dot: np.ndarray) -> np.ndarray:
    """Time derivative of ``Q(eta)`` along ``eta_dot``, ``(..., 3, 3)``."""
    _, theta, psi = _angles(eta)
    _, td, pd = _angles(eta_dot)
    ct, st, cp, sp = np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    return _matrix(
        [
            [-st * cp * td - ct * sp * pd, -cp * pd, 0.0],
            [-st * sp * td + ct * cp * pd, -sp * pd, 0.0],
            [-ct * td, 0.0, 0.0],
        ],
        theta,
    )


def body_rate_map(eta: np.ndarray) -> np.ndarray:
    """``W(eta) = R^T Q``: Euler rates -> BODY angular velocity, ``(..., 3, 3)`` (NOTES 1)."""
    phi, theta, _ = _angles(eta)
    cf, sf, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
    return _matrix([[1.0, 0.0, -st], [0.0, cf, ct * sf], [0.0, -sf, ct * cf]], phi)


def body_rate_map_dot(eta: np.ndarray, eta_dot: np.ndarray) -> np.ndarray:
    """Time derivative of ``W(eta)`` along ``eta_dot``, ``(..., 3, 3)``."""
    phi, theta, _ = _angles(eta)
    fd, td, _ = _angles(eta_dot)
    cf, sf, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
    return _matrix(
        [
            [0.0, 0.0, -ct * td],
            [0.0, -sf * fd, -st * sf * td + ct * cf * fd],
            [0.0, -cf * fd, -st * cf * td - ct * sf * fd],
        ],
        phi,
    )


def body_rate_map_inverse(eta: np.ndarray) -> np.ndarray:
    """``W(eta)^-1``: body angular velocity -> Euler rates; raises at gimbal lock."""
    check_gimbal(eta)
    phi, theta, _ = _angles(eta)
    cf, sf, ct, tt = np.cos(phi), np.sin(phi), np.cos(theta), np.tan(theta)
    return _matrix([[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]], phi)


def world_rate_map_inverse_transpose(eta: np.ndarray) -> np.ndarray:
    """``Q(eta)^-T``: generalised torque ``tau_eta`` -> world torque (NOTES section 2)."""
    check_gimbal(eta)
    return np.swapaxes(np.linalg.inv(world_rate_map(eta)), -1, -2)


def euler_from_rotation(rot: np.ndarray) -> np.ndarray:
    """Inverse of ``rotation`` for ``|theta| < pi/2``: ``(..., 3, 3) -> (..., 3)``."""
    rot = np.asarray(rot, dtype=float)
    theta = -np.arcsin(np.clip(rot[..., 2, 0], -1.0, 1.0))
    phi = np.arctan2(rot[..., 2, 1], rot[..., 2, 2])
    psi = np.arctan2(rot[..., 1, 0], rot[..., 0, 0])
    return np.stack([phi, theta, psi], axis=-1)


def skew(vec: np.ndarray) -> np.ndarray:
    """Cross-product matrix: ``skew(a) @ b == a x b``, ``(..., 3) -> (..., 3, 3)``."""
    vec = np.asarray(vec, dtype=float)
    x, y, z = vec[..., 0], vec[..., 1], vec[..., 2]
    return _matrix([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]], x)


def body_rate_map_partials(eta: np.ndarray) -> np.ndarray:
    """``dW/d eta_k`` for k = phi, theta, psi, stacked: ``(..., 3) -> (..., 3, 3, 3)``.

    Index ``[..., k, :, :]`` is the partial derivative of ``W`` with respect to ``eta[k]``
    (``W`` does not depend on psi, so the last slice is zero). Used by the Lagrangian form of
    the Coriolis vector (NOTES section 2).
    """
    phi, theta, _ = _angles(eta)
    cf, sf, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
    d_phi = _matrix([[0.0, 0.0, 0.0], [0.0, -sf, ct * cf], [0.0, -cf, -ct * sf]], phi)
    d_theta = _matrix([[0.0, 0.0, -ct], [0.0, 0.0, -st * sf], [0.0, 0.0, -st * cf]], phi)
    return np.stack([d_phi, d_theta, np.zeros_like(d_phi)], axis=-3)


def thrust_attitude(thrust_vector: np.ndarray, yaw: np.ndarray | float) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    """Attitude and thrust magnitude that produce a world thrust vector (NOTES section 4).

    Solves ``rotation((phi, theta, yaw)) @ (0, 0, u) == Phi`` for ``Phi`` ``(..., 3)`` with
    ``Phi_z > 0`` and any ``yaw`` ``(...)``; this replaces the garbled (29):

        P = Rz(yaw)^T Phi,  theta = atan2(P_x, P_z),  phi = atan2(-P_y, hypot(P_x, P_z)),
        u = |Phi|.

    Returns ``(eta (..., 3), u (...))``. For ``Phi_z <= 0`` the result still reproduces the
    direction when ``P_z`` > 0 after the yaw rotation, but a thrust vector pointing down means
    the quad-rotor must flip: callers should treat it as out of the envelope.
    """
    phi_vec = np.asarray(thrust_vector, dtype=float)
    yaw = np.broadcast_to(np.asarray(yaw, dtype=float), phi_vec.shape[:-1])
    c, s = np.cos(yaw), np.sin(yaw)
    px = c * phi_vec[..., 0] + s * phi_vec[..., 1]
    py = -s * phi_vec[..., 0] + c * phi_vec[..., 1]
    pz = phi_vec[..., 2]
    theta = np.arctan2(px, pz)
    phi = np.arctan2(-py, np.hypot(px, pz))
    return np.stack([phi, theta, yaw], axis=-1), np.linalg.norm(phi_vec, axis=-1)


