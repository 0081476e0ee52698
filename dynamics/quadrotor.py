"""The quad-rotor of Section 5: parameters, rotor mixer (21)-(22), saturation, and the
translational equation with the rope-force sign of NOTES section 4.

Body-frame thrust ``u`` along the body z axis and body torques ``tau = (tau_phi,
tau_theta, tau_psi)`` (roll, pitch, yaw) come from the four rotor lifts ``f_j = B_o w_j^2``:

    u = f1 + f2 + f3 + f4,  tau_phi = l (f3 - f1),  tau_theta = l (f4 - f2),
    tau_psi = (D_o / B_o)(f2 + f4 - f1 - f3)                                   (21)

and (22) inverts it for the squared rotor speeds. Squared speeds are physical only in
``[0, w_max^2]``: ``saturate`` clips into that interval and reports which rotors it clipped.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .rigid_body import STANDARD_GRAVITY, RigidBody
from .rotations import E3, rotation
from .validation import finite_array, inertia_matrix, positive


@dataclass(frozen=True, eq=False)
class Quadrotor:
    """Quad-rotor parameters (SI units). ``inertia`` is body-frame, ``(3, 3)`` or its diagonal.

    ``arm_length`` is ``l`` of (21)-(22); ``thrust_factor`` ``B_o`` (N s^2); ``drag_factor``
    ``D_o`` (N m s^2); ``max_rotor_speed`` (rad/s) bounds each rotor.
    """

    mass: float
    inertia: np.ndarray
    arm_length: float
    thrust_factor: float
    drag_factor: float
    max_rotor_speed: float
    gravity: float = STANDARD_GRAVITY
    name: str = "quad"
    body: RigidBody = field(init=False, repr=False, compare=False)
    _mix: np.ndarray = field(init=False, repr=False, compare=False)
    _unmix: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for attr in ("mass", "arm_length", "thrust_factor", "drag_factor", "max_rotor_speed",
                     "gravity"):
            object.__setattr__(self, attr, positive(f"{self.name}.{attr}", getattr(self, attr)))
        inertia = inertia_matrix(f"{self.name}.inertia", self.inertia)
        inertia.setflags(write=False)
        object.__setattr__(self, "inertia", inertia)
        object.__setattr__(self, "body", RigidBody(self.mass, inertia, self.gravity, self.name))
        b, d, arm = self.thrust_factor, self.drag_factor, self.arm_length
        # (21): (u, tau_phi, tau_theta, tau_psi) = unmix @ w^2
        unmix = np.array([
            [b, b, b, b],
            [-arm * b, 0.0, arm * b, 0.0],
            [0.0, -arm * b, 0.0, arm * b],
            [-d, d, -d, d],
        ])
        # (22) as printed: w_j^2 = (D l u -+ 2 D tau -+ B l tau_psi) / (4 B D l)
        k = 1.0 / (4.0 * b * d * arm)
        mix = k * np.array([
            [d * arm, -2.0 * d, 0.0, -b * arm],
            [d * arm, 0.0, -2.0 * d, b * arm],
            [d * arm, 2.0 * d, 0.0, -b * arm],
            [d * arm, 0.0, 2.0 * d, b * arm],
        ])
        for name, mat in (("_mix", mix), ("_unmix", unmix)):
            mat.setflags(write=False)
            object.__setattr__(self, name, mat)

    @property
    def max_thrust(self) -> float:
        """``4 B_o w_max^2``: the thrust with every rotor at full speed, N."""
        return 4.0 * self.thrust_factor * self.max_rotor_speed**2

    @property
    def hover_thrust(self) -> float:
        """``m g``: the thrust that holds the quad-rotor alone, N."""
        return self.mass * self.gravity

    def mixer(self, thrust: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """(22): squared rotor speeds ``(..., 4)`` from thrust ``(...)`` and body torque
        ``(..., 3)`` = (tau_phi, tau_theta, tau_psi). May be negative or above the limit:
        pass the result through ``saturate``."""
        thrust = np.asarray(thrust, dtype=float)
        torque = np.asarray(torque, dtype=float)
        stacked = np.concatenate([thrust[..., None], torque], axis=-1)
        return stacked @ self._mix.T

    def thrust_and_torque(self, rotor_speeds_sq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(21): ``(thrust (...), body torque (..., 3))`` from squared rotor speeds ``(..., 4)``."""
        out = np.asarray(rotor_speeds_sq, dtype=float) @ self._unmix.T
        return out[..., 0], out[..., 1:]

    def saturate(self, rotor_speeds_sq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Clip squared speeds into ``[0, w_max^2]``: ``(clipped (..., 4), saturated (..., 4))``.

        ``saturated`` is True where a rotor was clipped (a negative square, i.e. an imaginary
        speed, or one above the limit).
        """
        omega_sq = np.asarray(rotor_speeds_sq, dtype=float)
        clipped = np.clip(omega_sq, 0.0, self.max_rotor_speed**2)
        return clipped, clipped != omega_sq

    def translational_acceleration(self, eta: np.ndarray, thrust: float, rope_force: np.ndarray,
                                   external_force: np.ndarray | None = None) -> np.ndarray:
        """NOTES section 4 (replaces the garbled signs of (19)): ``(3,)``

            m_q xi_ddot = -m_q g e3 + R(eta) u e3 - T + external

        where ``T`` is the force the rope applies to the LOAD (from the tie point toward the
        quad-rotor), so the quad-rotor feels ``-T``.
        """
        rope_force = finite_array(f"{self.name}.rope_force", rope_force, (3,))
        total = rotation(np.asarray(eta, dtype=float)) @ (float(thrust) * E3) - rope_force
        if external_force is not None:
            total = total + finite_array(f"{self.name}.external_force", external_force, (3,))
        return total / self.mass - self.gravity * E3
