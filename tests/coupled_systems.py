"""The coupled systems the tests of ``dynamics.system`` build, their random states and inputs,
and the single-body reference derivative the vectorised one must match (``_reference``)."""

from __future__ import annotations

import warnings

import numpy as np

from dynamics import (
    CoupledSystem,
    ElasticRope,
    IdealRope,
    PlantInput,
    Quadrotor,
    RigidBody,
    UnphysicalInertiaWarning,
)
from dynamics.rotations import rotation

PAPER_TIE_POINTS = np.array([[2.0, 1.0, 0.2], [2.0, -1.0, 0.2], [-2.0, -1.0, 0.2],
                             [-2.0, 1.0, 0.2]])
FULL_LOAD_INERTIA = np.array([[1.0, 0.1, 0.05], [0.1, 2.0, 0.2], [0.05, 0.2, 2.5]])
FULL_QUAD_INERTIA = np.array([[0.5, 0.01, 0.0], [0.01, 0.5, 0.02], [0.0, 0.02, 0.2]])
W_MAX = 800.0
REST = 20.0


def _quad(inertia=(0.5, 0.5, 0.2), mass=2.0, name="quad") -> Quadrotor:
    return Quadrotor(mass, inertia, 0.25, 4e-5, 8e-7, W_MAX, name=name)


def _tie_points(n: int) -> np.ndarray:
    if n == 4:
        return PAPER_TIE_POINTS
    angles = np.linspace(0.0, 2 * np.pi, n, endpoint=False) + 0.3
    return np.c_[2.0 * np.cos(angles), 1.0 * np.sin(angles), np.full(n, 0.2)]


def _system(n=4, rope="ideal", full_inertia=False, wind=None, mixed_quads=False,
            paper_inertia=False, **kwargs) -> CoupledSystem:
    if paper_inertia:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UnphysicalInertiaWarning)
            load = RigidBody(3.0, np.diag([1.0, 2.0, 4.0]), name="load")
    else:
        load = RigidBody(3.0, FULL_LOAD_INERTIA if full_inertia else [1.0, 2.0, 2.5],
                         name="load")
    if mixed_quads:
        quads = [_quad(FULL_QUAD_INERTIA if full_inertia else (0.5, 0.5, 0.2),
                       mass=1.5 + 0.25 * i) for i in range(n)]
    else:
        quads = _quad(FULL_QUAD_INERTIA if full_inertia else (0.5, 0.5, 0.2))
    rope_model = ElasticRope(REST, 400.0, 25.0) if rope == "elastic" else IdealRope()
    return CoupledSystem(load, quads, _tie_points(n), rope_model, wind=wind, **kwargs)


def _state(system: CoupledSystem, rng: np.random.Generator, spread=1.0) -> np.ndarray:
    """Load near the origin; quad i about REST + 0.5 m above tie point i (taut ropes)."""
    n = system.n
    bodies = np.zeros((n + 1, 4, 3))
    bodies[:, 0] = spread * rng.normal(size=(n + 1, 3))
    bodies[1:, 0] += system.tie_points + np.array([0.0, 0.0, REST + 0.5])
    bodies[:, 1] = rng.uniform(-0.6, 0.6, size=(n + 1, 3))
    bodies[:, 2] = rng.normal(size=(n + 1, 3))
    bodies[:, 3] = rng.normal(size=(n + 1, 3))
    return bodies.ravel()


def _input(n: int, rng: np.random.Generator, **kwargs) -> PlantInput:
    return PlantInput(rng.uniform(0.1, 0.9, size=(n, 4)) * W_MAX**2,
                      rng.normal(size=(n, 3)) * 5.0 + [0.0, 0.0, 8.0], **kwargs)


def _reference(system: CoupledSystem, t: float, x: np.ndarray, u: PlantInput) -> np.ndarray:
    """dx/dt body by body with the single-body code (a Python loop, the slow way)."""
    n = system.n
    bodies = x.reshape(n + 1, 4, 3)
    forces = system.rope_forces(x, u)
    wind = system.wind.force(t)
    load_wind = wind if system.wind_on_load else np.zeros(3)
    quad_wind = wind if system.wind_on_quads else np.zeros(3)
    out = np.zeros_like(bodies)
    out[:, :2] = bodies[:, 2:]
    _, eta, _, eta_dot = bodies[0]
    arms = system.tie_points @ rotation(eta).T
    out[0, 2], out[0, 3] = system.load.accelerations(
        eta, eta_dot, forces.sum(axis=0) + load_wind, np.cross(arms, forces).sum(axis=0))
    for i, quad in enumerate(system.quads):
        _, eta_q, _, eta_dot_q = bodies[i + 1]
        speeds, _ = quad.saturate(u.rotor_speeds_sq[i])
        thrust, torque = quad.thrust_and_torque(speeds)
        if not u.motor_ok[i]:
            thrust, torque = 0.0, np.zeros(3)
        out[i + 1, 2] = quad.translational_acceleration(eta_q, thrust, forces[i], quad_wind)
        _, out[i + 1, 3] = quad.body.accelerations(eta_q, eta_dot_q, np.zeros(3),
                                                   rotation(eta_q) @ torque)
    return out.ravel()


def _close(a: np.ndarray, b: np.ndarray, rtol=1e-9) -> None:
    np.testing.assert_allclose(a, b, rtol=0.0, atol=rtol * (1.0 + np.abs(b).max()))
