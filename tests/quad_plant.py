"""A quad-rotor-only plant for the controller tests: ``n`` independent quad-rotors, RK4.

The equations are those of ``dynamics`` (NOTES 1, 2, 4), written out batched over the quads
so that a 60 s closed loop runs in about a second:

    m xi_ddot = R(eta) u e3 - F + f_ext - m g e3           (Quadrotor.translational_acceleration)
    J (W eta_ddot + W_dot eta_dot) + omega x J omega = tau_b  (RigidBody.accelerations with
                                                            world torque R tau_b)

``tests/test_control_quad.py`` pins them against ``Quadrotor`` and ``RigidBody``. Rotor
speeds and rope forces are held over a sample (zero-order hold); the external force is a
function of time, evaluated at each RK4 stage.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from dynamics.quadrotor import Quadrotor

ForceFunction = Callable[[float], np.ndarray]


def plant_accelerations(quad: Quadrotor, eta: np.ndarray, eta_dot: np.ndarray,
                        rotor_speeds_sq: np.ndarray, rope_forces: np.ndarray,
                        external: np.ndarray | None = None,
                        inertia_inv: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(xi_ddot (n, 3), eta_ddot (n, 3))`` for states ``eta``, ``eta_dot`` ``(n, 3)``,
    squared rotor speeds ``(n, 4)``, rope forces on the LOAD ``(n, 3)`` (the quad feels
    ``-F``) and an external force on each quad ``(n, 3)``."""
    thrust, tau_b = quad.thrust_and_torque(rotor_speeds_sq)
    cos, sin = np.cos(eta), np.sin(eta)
    cf, ct, cp = cos[:, 0], cos[:, 1], cos[:, 2]
    sf, st, sp = sin[:, 0], sin[:, 1], sin[:, 2]
    stcf = st * cf
    xi_ddot = np.empty_like(eta)  # body z axis R e3 first, then the force balance
    xi_ddot[:, 0] = cp * stcf + sp * sf
    xi_ddot[:, 1] = sp * stcf - cp * sf
    xi_ddot[:, 2] = ct * cf
    xi_ddot *= thrust[:, None]
    xi_ddot -= rope_forces
    if external is not None:
        xi_ddot += external
    xi_ddot /= quad.mass
    xi_ddot[:, 2] -= quad.gravity
    fd, td, pd = eta_dot[:, 0], eta_dot[:, 1], eta_dot[:, 2]
    omega = np.empty_like(eta)  # omega_b = W eta_dot
    omega[:, 0] = fd - st * pd
    omega[:, 1] = cf * td + ct * sf * pd
    omega[:, 2] = ct * cf * pd - sf * td
    j_omega = omega @ quad.inertia.T
    if inertia_inv is None:
        inertia_inv = np.linalg.inv(quad.inertia)
    gyro = omega.take(_NEXT, axis=1) * j_omega.take(_PREV, axis=1) \
        - omega.take(_PREV, axis=1) * j_omega.take(_NEXT, axis=1)  # omega x J omega
    b = (tau_b - gyro) @ inertia_inv.T  # omega_dot; then minus W_dot eta_dot
    tdpd, fdtd = td * pd, fd * td
    b[:, 0] += ct * tdpd
    b[:, 1] += sf * fdtd + (st * sf * td - ct * cf * fd) * pd
    b[:, 2] += cf * fdtd + (stcf * td + ct * sf * fd) * pd
    tt = st / ct  # eta_ddot = W^-1 b
    b1, b2 = b[:, 1], b[:, 2]
    eta_ddot = np.empty_like(eta)
    eta_ddot[:, 0] = b[:, 0] + (sf * b1 + cf * b2) * tt
    eta_ddot[:, 1] = cf * b1 - sf * b2
    eta_ddot[:, 2] = (sf * b1 + cf * b2) / ct
    return xi_ddot, eta_ddot


_NEXT, _PREV = np.array([1, 2, 0]), np.array([2, 0, 1])  # cyclic index shifts
_NEXT.setflags(write=False)
_PREV.setflags(write=False)


class QuadPlant:
    """``n`` quad-rotors of parameters ``quad``; state ``(n, 12)`` = (xi, eta, xi_dot,
    eta_dot). ``step`` integrates one control sample with ``substeps`` RK4 steps."""

    def __init__(self, quad: Quadrotor, n: int, substeps: int = 2):
        self.quad, self.n, self.substeps = quad, n, substeps
        self.state = np.zeros((n, 12))
        self.time = 0.0
        self._inertia_inv = np.linalg.inv(quad.inertia)

    @property
    def position(self) -> np.ndarray:
        return self.state[:, 0:3].copy()

    @property
    def attitude(self) -> np.ndarray:
        return self.state[:, 3:6].copy()

    @property
    def velocity(self) -> np.ndarray:
        return self.state[:, 6:9].copy()

    @property
    def rates(self) -> np.ndarray:
        return self.state[:, 9:12].copy()

    def set_state(self, position, attitude=None, velocity=None, rates=None,
                  time: float = 0.0) -> None:
        zero = np.zeros((self.n, 3))
        parts = [position, attitude, velocity, rates]
        self.state = np.concatenate(
            [np.broadcast_to(zero if p is None else np.asarray(p, float), (self.n, 3))
             for p in parts], axis=1)
        self.time = time

    def derivative(self, state: np.ndarray, t: float, rotor_speeds_sq: np.ndarray,
                   rope_forces: np.ndarray, external: ForceFunction | None) -> np.ndarray:
        ext = None if external is None else external(t)
        xi_ddot, eta_ddot = plant_accelerations(self.quad, state[:, 3:6], state[:, 9:12],
                                                rotor_speeds_sq, rope_forces, ext,
                                                self._inertia_inv)
        return np.concatenate([state[:, 6:12], xi_ddot, eta_ddot], axis=1)

    def step(self, dt: float, rotor_speeds_sq: np.ndarray, rope_forces: np.ndarray,
             external: ForceFunction | None = None) -> None:
        h = dt / self.substeps
        s, t = self.state, self.time
        f = self.derivative
        for _ in range(self.substeps):
            k1 = f(s, t, rotor_speeds_sq, rope_forces, external)
            k2 = f(s + 0.5 * h * k1, t + 0.5 * h, rotor_speeds_sq, rope_forces, external)
            k3 = f(s + 0.5 * h * k2, t + 0.5 * h, rotor_speeds_sq, rope_forces, external)
            k4 = f(s + h * k3, t + h, rotor_speeds_sq, rope_forces, external)
            s = s + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            t += h
        self.state, self.time = s, t


def paper_quad(mass_scale: float = 1.0, inertia_scale: float = 1.0) -> Quadrotor:
    """The Section 7 quad-rotor (mass 2 kg, inertia diag(0.5, 0.5, 0.2), arm 0.3 m, B_o 3e-5,
    D_o 7.5e-7, 816 rad/s), with its mass and inertia scaled (for controller models)."""
    return Quadrotor(mass=2.0 * mass_scale, inertia=np.array([0.5, 0.5, 0.2]) * inertia_scale,
                     arm_length=0.3, thrust_factor=3e-5, drag_factor=7.5e-7,
                     max_rotor_speed=816.0)


def gust(t: float, amplitude: float = 2.0, centres=(25.0, 35.0, 40.0),
         width: float = 2.0) -> np.ndarray:
    """The Section 7 gust (49) with the NOTES 6 sign: ``rho exp(-((t - t_c) / sigma)^2)`` N on
    x, y, z, ``(3,)``."""
    return amplitude * np.exp(-(((t - np.asarray(centres)) / width) ** 2))
