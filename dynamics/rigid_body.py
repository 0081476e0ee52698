"""A rigid body in the Euler-Lagrange form of the paper's (1)-(5), corrected by NOTES 1-2.

State: position ``xi`` (world), Euler angles ``eta = (phi, theta, psi)`` and their rates.
With ``W`` the body rate map and ``J`` the BODY-frame inertia:

    J_eta = W^T J W                                   (1), (18) with NOTES 1
    J_eta eta_ddot + C(eta, eta_dot) = tau_eta         (5), (19) with NOTES 2
    C = J_eta_dot eta_dot - 1/2 d/d eta (eta_dot^T J_eta eta_dot)
      = W^T (J W_dot eta_dot + omega_b x (J omega_b))
    tau_eta = W^T tau_body = Q^T tau_world

``accelerations`` takes WORLD-frame force and torque about the centre of mass; gravity is
added here. The equations are singular at gimbal lock, which raises ``GimbalLockError``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from .errors import ModelError
from .rotations import (
    E3,
    body_rate_map,
    body_rate_map_dot,
    body_rate_map_partials,
    check_gimbal,
    rotation,
    world_rate_map,
)
from .validation import finite_array, inertia_matrix, positive

STANDARD_GRAVITY = 9.81
"""m/s^2; the paper does not state g, 9.81 is the common choice."""


class UnphysicalInertiaWarning(UserWarning):
    """Principal moments that break the triangle inequality: no real body has them."""


def principal_moments_physical(inertia: np.ndarray, rtol: float = 1e-9) -> bool:
    """Whether the principal moments satisfy ``I_a + I_b >= I_c`` for every permutation."""
    moments = np.sort(np.linalg.eigvalsh(inertia))
    return bool(moments[0] + moments[1] >= moments[2] * (1.0 - rtol))


@dataclass(frozen=True, eq=False)
class RigidBody:
    """A rigid body of ``mass`` (kg) and body-frame ``inertia`` ``(3, 3)`` (kg m^2).

    ``inertia`` may be given as its diagonal ``(3,)``. It must be symmetric positive
    definite (``ModelError`` otherwise). Principal moments that break the triangle
    inequality (the paper's ``diag(1, 2, 4)``, NOTES section 6) are accepted with an
    ``UnphysicalInertiaWarning``: the equations hold for any SPD matrix.
    """

    mass: float
    inertia: np.ndarray
    gravity: float = STANDARD_GRAVITY
    name: str = "body"
    _inertia_inv: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass", positive(f"{self.name}.mass", self.mass))
        object.__setattr__(self, "gravity", positive(f"{self.name}.gravity", self.gravity))
        inertia = inertia_matrix(f"{self.name}.inertia", self.inertia)
        inertia.setflags(write=False)
        object.__setattr__(self, "inertia", inertia)
        inv = np.linalg.inv(inertia)
        inv.setflags(write=False)
        object.__setattr__(self, "_inertia_inv", inv)
        if not principal_moments_physical(inertia):
            warnings.warn(
                f"{self.name}.inertia has principal moments {np.linalg.eigvalsh(inertia)} that "
                "break the triangle inequality (no real body has them); the equations still "
                "hold for any symmetric positive-definite inertia",
                UnphysicalInertiaWarning,
                stacklevel=3,
            )

    @property
    def inertia_inverse(self) -> np.ndarray:
        """``J^-1`` ``(3, 3)``, computed once."""
        return self._inertia_inv

    # -- the Euler-Lagrange terms -------------------------------------------------------
    def inertia_eta(self, eta: np.ndarray) -> np.ndarray:
        """``J_eta = W^T J W`` ``(3, 3)`` (NOTES section 1)."""
        w = body_rate_map(eta)
        return w.T @ self.inertia @ w

    def inertia_eta_dot(self, eta: np.ndarray, eta_dot: np.ndarray) -> np.ndarray:
        """Time derivative of ``J_eta`` along ``eta_dot``, ``(3, 3)``."""
        w, wd = body_rate_map(eta), body_rate_map_dot(eta, eta_dot)
        return wd.T @ self.inertia @ w + w.T @ self.inertia @ wd

    def coriolis(self, eta: np.ndarray, eta_dot: np.ndarray) -> np.ndarray:
        """``C = W^T (J W_dot eta_dot + omega_b x J omega_b)`` ``(3,)`` (NOTES section 2)."""
        eta, eta_dot = self._check_angles(eta, eta_dot)
        w = body_rate_map(eta)
        omega = w @ eta_dot
        j_omega = self.inertia @ omega
        return w.T @ (self.inertia @ (body_rate_map_dot(eta, eta_dot) @ eta_dot)
                      + np.cross(omega, j_omega))

    def coriolis_lagrange(self, eta: np.ndarray, eta_dot: np.ndarray) -> np.ndarray:
        """The same vector in the Lagrangian form of (5), corrected (NOTES section 2):
        ``J_eta_dot eta_dot - 1/2 d/d eta (eta_dot^T J_eta eta_dot)`` ``(3,)``."""
        eta, eta_dot = self._check_angles(eta, eta_dot)
        omega = body_rate_map(eta) @ eta_dot
        partials = body_rate_map_partials(eta)  # (3, 3, 3): dW/d eta_k
        # d/d eta_k (eta_dot^T W^T J W eta_dot) = 2 omega^T J (dW/d eta_k eta_dot)
        gradient = 2.0 * np.einsum("i,ij,kjl,l->k", omega, self.inertia, partials, eta_dot)
        return self.inertia_eta_dot(eta, eta_dot) @ eta_dot - 0.5 * gradient

    def accelerations(
        self,
        eta: np.ndarray,
        eta_dot: np.ndarray,
        force: np.ndarray,
        torque: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(xi_ddot (3,), eta_ddot (3,))`` under WORLD ``force`` and ``torque`` (about the CoM).

        Gravity is added here: ``m xi_ddot = force - m g e3``. Rotation (5) corrected:
        ``J_eta eta_ddot = Q^T torque - C``. Raises ``GimbalLockError`` at gimbal lock.
        """
        eta, eta_dot = self._check_angles(eta, eta_dot)
        force = finite_array(f"{self.name}.force", force, (3,))
        torque = finite_array(f"{self.name}.torque", torque, (3,))
        check_gimbal(eta, f"{self.name}.eta")
        xi_ddot = force / self.mass - self.gravity * E3
        tau_eta = world_rate_map(eta).T @ torque
        eta_ddot = np.linalg.solve(self.inertia_eta(eta), tau_eta - self.coriolis(eta, eta_dot))
        return xi_ddot, eta_ddot

    # -- invariants (tests, diagnostics) ------------------------------------------------
    def body_angular_velocity(self, eta: np.ndarray, eta_dot: np.ndarray) -> np.ndarray:
        """``omega_b = W eta_dot`` ``(3,)``."""
        return body_rate_map(eta) @ np.asarray(eta_dot, dtype=float)

    def kinetic_energy(self, xi_dot: np.ndarray, eta: np.ndarray, eta_dot: np.ndarray) -> float:
        """``1/2 m |xi_dot|^2 + 1/2 omega_b^T J omega_b`` (1)."""
        omega = self.body_angular_velocity(eta, eta_dot)
        xi_dot = np.asarray(xi_dot, dtype=float)
        return float(0.5 * self.mass * xi_dot @ xi_dot + 0.5 * omega @ self.inertia @ omega)

    def angular_momentum_world(self, eta: np.ndarray, eta_dot: np.ndarray) -> np.ndarray:
        """World-frame angular momentum about the CoM, ``R J omega_b`` ``(3,)``."""
        return rotation(eta) @ (self.inertia @ self.body_angular_velocity(eta, eta_dot))

    def _check_angles(self, eta: object, eta_dot: object) -> tuple[np.ndarray, np.ndarray]:
        return (
            finite_array(f"{self.name}.eta", eta, (3,)),
            finite_array(f"{self.name}.eta_dot", eta_dot, (3,)),
        )


def require_physical(body: RigidBody) -> RigidBody:
    """Raise ``ModelError`` when ``body``'s principal moments are unphysical (opt-in check)."""
    if not principal_moments_physical(body.inertia):
        raise ModelError(f"{body.name}.inertia", body.inertia, "breaks the triangle inequality")
    return body
