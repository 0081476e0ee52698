"""The coupled system: one rigid load, ``n`` quad-rotors, ``n`` ropes and the wind.

State (``SystemState``; vector layout ``(12 (n + 1),)``): the load's
``[xi, eta, xi_dot, eta_dot]`` followed by each quad-rotor's ``[xi, eta, xi_dot, eta_dot]``
(``eta`` = Euler angles ``(phi, theta, psi)``, ``eta_dot`` their rates, NOTES 1).

Equations (``F_i`` = force rope ``i`` applies to the LOAD, world frame; ``w`` = wind):

    load:   m xi_ddot = -m g e3 + sum_i F_i + w                           (5), (10)
            world torque sum_i (R p_i) x F_i (the wind acts at the centre of mass)
    quad i: m_q xi_ddot = -m_q g e3 + R(eta_q) u e3 - F_i + w             (19), NOTES 4
            body torque from the rotors                                    (21)
    every body: J_eta eta_ddot + C = W^T tau_body                          (5), (19), NOTES 1-2

The rotation is integrated in the algebraically equivalent Newton-Euler form

    omega = W eta_dot,  omega_dot = J^-1 (tau_body - omega x J omega),
    eta_ddot = W^-1 (omega_dot - W_dot eta_dot)

(pre-multiplying by ``W^T`` gives back ``J_eta eta_ddot + C = W^T tau_body``). It is written
out component by component over all ``n + 1`` bodies at once: ``derivative`` holds no Python
loop over bodies. Inputs are held over a step (zero-order hold); ``step`` is classic RK4.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .errors import ModelError
from .quadrotor import Quadrotor
from .rigid_body import RigidBody
from .ropes import TINY_LENGTH, ElasticRope, IdealRope
from .rotations import GIMBAL_TOLERANCE, check_gimbal, rotation, skew, world_rate_map
from .validation import boolean_mask, finite_array, finite_scalar, positive
from .wind import NoWind, Wind

__all__ = ["CoupledSystem", "PlantInput", "SystemState"]

_BODY_FIELDS = ("position", "attitude", "velocity", "rates")


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr = np.array(arr, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class SystemState:
    """State of the load and ``n`` quad-rotors (world frame, SI units).

    Load: ``load_position``, ``load_attitude`` (Euler angles eta), ``load_velocity``,
    ``load_rates`` (eta_dot), each ``(3,)``. Quad-rotors: ``quad_position``,
    ``quad_attitude``, ``quad_velocity``, ``quad_rates``, each ``(n, 3)``.
    """

    load_position: np.ndarray
    load_attitude: np.ndarray
    load_velocity: np.ndarray
    load_rates: np.ndarray
    quad_position: np.ndarray
    quad_attitude: np.ndarray
    quad_velocity: np.ndarray
    quad_rates: np.ndarray

    def __post_init__(self) -> None:
        for name in _BODY_FIELDS:
            attr = f"load_{name}"
            object.__setattr__(self, attr, _frozen(finite_array(attr, getattr(self, attr), (3,))))
        first = finite_array("quad_position", self.quad_position, (None, 3))
        if first.shape[0] < 1:
            raise ModelError("quad_position", self.quad_position, "needs at least one quad-rotor")
        for name in _BODY_FIELDS:
            attr = f"quad_{name}"
            value = finite_array(attr, getattr(self, attr), (first.shape[0], 3))
            object.__setattr__(self, attr, _frozen(value))

    @property
    def n(self) -> int:
        """Number of quad-rotors."""
        return int(self.quad_position.shape[0])

    def to_vector(self) -> np.ndarray:
        """``(12 (n + 1),)``: load ``[xi, eta, xi_dot, eta_dot]``, then each quad-rotor's."""
        bodies = np.empty((self.n + 1, 4, 3))
        for k, name in enumerate(_BODY_FIELDS):
            bodies[0, k] = getattr(self, f"load_{name}")
            bodies[1:, k] = getattr(self, f"quad_{name}")
        return bodies.reshape(-1)

    @classmethod
    def from_vector(cls, x: np.ndarray, n: int) -> SystemState:
        """Inverse of ``to_vector`` for ``n`` quad-rotors; ``x`` ``(12 (n + 1),)``."""
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise ModelError("n", n, "must be an integer >= 1")
        bodies = finite_array("x", x, (12 * (n + 1),)).reshape(n + 1, 4, 3)
        return cls(*(bodies[0, k] for k in range(4)), *(bodies[1:, k] for k in range(4)))


@dataclass(frozen=True, eq=False)
class PlantInput:
    """What the plant receives during one sample (held constant: zero-order hold).

    - ``rotor_speeds_sq`` ``(n, 4)``: squared rotor speeds (rad^2/s^2); the plant clips them
      again into ``[0, w_max^2]``.
    - ``rope_forces`` ``(n, 3)`` or ``None``: the forces IDEAL ropes transmit to the load (the
      allocated ones); ignored by elastic ropes. ``None`` is accepted for elastic ropes only.
    - ``rope_intact`` ``(n,)`` bool (default all True): a cut rope transmits nothing.
    - ``motor_ok`` ``(n,)`` bool (default all True): a quad-rotor with a failed motor set
      produces no thrust and no torque.
    """

    rotor_speeds_sq: np.ndarray
    rope_forces: np.ndarray | None = None
    rope_intact: np.ndarray | None = None
    motor_ok: np.ndarray | None = None

    def __post_init__(self) -> None:
        speeds = finite_array("u.rotor_speeds_sq", self.rotor_speeds_sq, (None, 4))
        n = speeds.shape[0]
        if n < 1:
            raise ModelError("u.rotor_speeds_sq", self.rotor_speeds_sq,
                             "needs at least one quad-rotor")
        object.__setattr__(self, "rotor_speeds_sq", _frozen(speeds))
        if self.rope_forces is not None:
            forces = finite_array("u.rope_forces", self.rope_forces, (n, 3))
            object.__setattr__(self, "rope_forces", _frozen(forces))
        for attr in ("rope_intact", "motor_ok"):
            value = getattr(self, attr)
            mask = (np.ones(n, dtype=bool) if value is None
                    else boolean_mask(f"u.{attr}", value, n))
            mask = np.array(mask, dtype=bool)
            mask.setflags(write=False)
            object.__setattr__(self, attr, mask)

    @property
    def n(self) -> int:
        """Number of quad-rotors."""
        return int(self.rotor_speeds_sq.shape[0])


class _Held(NamedTuple):
    """One step's inputs, digested once (layout ``(3, n + 1)``: column 0 is the load)."""

    thrust: np.ndarray  # (n + 1,) body-z thrust, 0 for the load
    torque: np.ndarray  # (3, n + 1) body torques, column 0 zero (the ropes' is per stage)
    base_force: np.ndarray  # (3, n + 1) gravity (+ ideal-rope forces) on every body
    torque_gain: np.ndarray | None  # ideal ropes: (3, 9), load body torque = gain @ vec(R)
    stiffness: np.ndarray | None  # elastic ropes: (n,) k, 0 where cut
    damping: np.ndarray | None  # elastic ropes: (n,) c, 0 where cut


_GIMBAL_BOUND = 1.0 / GIMBAL_TOLERANCE**2
"""``sum_k 1 / cos(theta_k)^2`` below this proves every ``|cos theta_k| >= GIMBAL_TOLERANCE``."""


class CoupledSystem:
    """Load + ``n`` quad-rotors + ropes + wind; ``derivative`` and an RK4 ``step``.

    Parameters
    ----------
    load : RigidBody
    quads : Quadrotor or sequence of ``n`` Quadrotor
        One ``Quadrotor`` is used for every rope.
    tie_points : (n, 3)
        Tie points ``p_i`` in the load's BODY coordinates, relative to its centre of mass.
    rope : IdealRope or ElasticRope
    wind : Wind or None
        ``None`` means no wind.
    wind_on_load, wind_on_quads : bool
        Which bodies the wind acts on (each receives the full ``wind.force(t)``, NOTES 6).
    """

    def __init__(self, load: RigidBody, quads: Quadrotor | Sequence[Quadrotor],
                 tie_points: np.ndarray, rope: IdealRope | ElasticRope,
                 wind: Wind | None = None, wind_on_load: bool = True,
                 wind_on_quads: bool = True) -> None:
        if not isinstance(load, RigidBody):
            raise ModelError("load", load, "must be a RigidBody")
        tie = finite_array("tie_points", tie_points, (None, 3))
        n = tie.shape[0]
        if n < 1:
            raise ModelError("tie_points", tie_points, "needs at least one tie point")
        if isinstance(quads, Quadrotor):
            quad_list = [quads] * n
        else:
            if isinstance(quads, str | bytes) or not isinstance(quads, Sequence):
                raise ModelError("quads", quads, "must be a Quadrotor or a sequence of them")
            quad_list = list(quads)
            if len(quad_list) != n:
                raise ModelError("quads", quads, f"has {len(quad_list)} quad-rotors for {n} "
                                 "tie points")
            for i, quad in enumerate(quad_list):
                if not isinstance(quad, Quadrotor):
                    raise ModelError(f"quads[{i}]", quad, "must be a Quadrotor")
        for i, quad in enumerate(quad_list):
            if quad.gravity != load.gravity:
                raise ModelError(f"quads[{i}].gravity", quad.gravity,
                                 f"differs from load.gravity={load.gravity}: one world, one g")
        if not isinstance(rope, IdealRope | ElasticRope):
            raise ModelError("rope", rope, "must be an IdealRope or an ElasticRope")
        rope.check_count(n)
        if wind is None:
            wind = NoWind()
        if not isinstance(wind, Wind):
            raise ModelError("wind", wind, "has no force(t) method")
        for name, flag in (("wind_on_load", wind_on_load), ("wind_on_quads", wind_on_quads)):
            if not isinstance(flag, bool | np.bool_):
                raise ModelError(name, flag, "must be a bool")

        self.load = load
        self.quads: tuple[Quadrotor, ...] = tuple(quad_list)
        self.tie_points = _frozen(tie)
        self.rope = rope
        self.wind = wind
        self.wind_on_load = bool(wind_on_load)
        self.wind_on_quads = bool(wind_on_quads)
        self._n = n
        self._elastic = isinstance(rope, ElasticRope)

        inertia = np.stack([load.inertia] + [q.inertia for q in quad_list])  # (n + 1, 3, 3)
        masses = np.array([load.mass] + [q.mass for q in quad_list])
        weight = np.zeros((3, n + 1))
        weight[2] = -masses * load.gravity
        self._weight = _frozen(weight)  # (3, n + 1) gravity force on every body
        diagonal = np.einsum("kii->ik", inertia)  # (3, n + 1)
        self._diagonal = bool(np.array_equal(inertia, np.einsum("ik,ij->kij", diagonal,
                                                                np.eye(3))))
        # rows (n + 1,) of J_xx, J_yy, J_zz and of their inverses (tuples: cheap to unpack)
        self._inertia_rows = tuple(_frozen(row) for row in diagonal)
        self._inv_inertia_rows = tuple(_frozen(row) for row in 1.0 / diagonal)
        self._inertia = _frozen(inertia)
        self._inv_inertia = _frozen(np.linalg.inv(inertia))
        self._inv_mass_rows = _frozen(np.tile(1.0 / masses, (3, 1)))  # (3, n + 1)
        self._tie_cross = _frozen(skew(tie))  # (n, 3, 3): [i] @ g = p_i x g
        # load body torque of rope forces F (3, n): tau_b = sum_i p_i x (R^T F_i)
        self._torque_map = _frozen(np.transpose(self._tie_cross, (1, 2, 0)).reshape(3, 3 * n))
        self._tie_h = _frozen(np.vstack([tie.T, np.ones((1, n))]))  # (4, n) homogeneous
        # rotors, (21): (u, tau) = unmix[i] @ w^2, built through the public thrust_and_torque
        unmix = []
        for quad in quad_list:
            thrust, torque = quad.thrust_and_torque(np.eye(4))
            unmix.append(np.vstack([thrust[None, :], torque.T]))
        self._unmix = _frozen(np.stack(unmix))  # (n, 4, 4)
        self._max_speed_sq = _frozen(np.array([[q.max_rotor_speed**2] for q in quad_list]))
        if self._elastic:
            assert isinstance(rope, ElasticRope)
            self._rest = _frozen(np.broadcast_to(rope.rest_length, (n,)))
            self._stiff = _frozen(np.broadcast_to(rope.stiffness, (n,)))
            self._damp = _frozen(np.broadcast_to(rope.damping, (n,)))
        mask = np.array([self.wind_on_load] + [self.wind_on_quads] * n, dtype=float)
        self._wind_mask = _frozen(mask)  # (n + 1,)
        self._has_wind = not isinstance(wind, NoWind) and bool(mask.any())

    # -- sizes ----------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of quad-rotors (and ropes)."""
        return self._n

    @property
    def state_size(self) -> int:
        """``12 (n + 1)``."""
        return 12 * (self._n + 1)

    # -- public API (validated) -------------------------------------------------------------
    def derivative(self, t: float, x: np.ndarray | SystemState, u: PlantInput) -> np.ndarray:
        """``dx/dt`` ``(12 (n + 1),)`` at time ``t`` and state ``x`` under input ``u``."""
        t = finite_scalar("t", t)
        x = self._state_vector(x)
        return self._derivative(t, x, self._hold(u))

    def step(self, t: float, x: np.ndarray | SystemState, dt: float, u: PlantInput,
             substeps: int = 1) -> np.ndarray:
        """State ``(12 (n + 1),)`` at ``t + dt``: ``substeps`` classic RK4 steps of
        ``dt / substeps``, ``u`` held constant (zero-order hold), the wind evaluated at each
        stage's time. Raises ``GimbalLockError`` if a body reaches gimbal lock and
        ``ModelError`` if the state stops being finite."""
        t = finite_scalar("t", t)
        dt = positive("dt", dt)
        if isinstance(substeps, bool) or not isinstance(substeps, int | np.integer) \
                or substeps < 1:
            raise ModelError("substeps", substeps, "must be an integer >= 1")
        x = self._state_vector(x)
        held = self._hold(u)
        h = dt / int(substeps)
        f = self._derivative
        for k in range(int(substeps)):
            tk = t + k * h
            k1 = f(tk, x, held)
            k2 = f(tk + 0.5 * h, x + (0.5 * h) * k1, held)
            k3 = f(tk + 0.5 * h, x + (0.5 * h) * k2, held)
            k4 = f(tk + h, x + h * k3, held)
            x = x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        if not np.isfinite(x).all():
            raise ModelError("x", x, f"became non-finite in a step of dt={dt:g} s from t={t:g} s "
                             "(unstable: reduce dt or raise substeps)")
        return x

    def tie_points_world(self, x: np.ndarray | SystemState) -> tuple[np.ndarray, np.ndarray]:
        """``(positions (n, 3), velocities (n, 3))`` of the tie points, world frame:
        ``xi + R p_i`` and ``xi_dot + omega_w x (R p_i)``, ``omega_w = Q eta_dot``."""
        bodies = self._state_vector(x).reshape(self._n + 1, 4, 3)
        xi, eta, xi_dot, eta_dot = bodies[0]
        arms = self.tie_points @ rotation(eta).T
        omega_world = world_rate_map(eta) @ eta_dot
        return xi + arms, xi_dot + np.cross(omega_world, arms)

    def rope_forces(self, x: np.ndarray | SystemState, u: PlantInput) -> np.ndarray:
        """Force ``(n, 3)`` each rope applies to the LOAD at state ``x`` (the quad-rotors feel
        the opposite): ideal ropes give ``u.rope_forces``, elastic ropes the tension along the
        tie-point -> quad-rotor line; cut ropes (``u.rope_intact`` False) give zero."""
        self._check_input(u)
        if not self._elastic:
            assert isinstance(self.rope, IdealRope)
            return self.rope.force_on_load(u.rope_forces, u.rope_intact)
        assert isinstance(self.rope, ElasticRope)
        bodies = self._state_vector(x).reshape(self._n + 1, 4, 3)
        tie_pos, tie_vel = self.tie_points_world(x)
        forces = self.rope.force_on_load(tie_pos, tie_vel, bodies[1:, 0], bodies[1:, 2])
        return forces * u.rope_intact[:, None]

    def mechanical_energy(self, x: np.ndarray | SystemState,
                          rope_intact: np.ndarray | None = None) -> float:
        """Kinetic + gravitational (``m g z``) + elastic energy of intact elastic ropes (J).

        A diagnostic (a Python loop over bodies): conserved when nothing but gravity and
        undamped elastic ropes act (no thrust, no wind)."""
        bodies = self._state_vector(x).reshape(self._n + 1, 4, 3)
        energy = 0.0
        for body, (xi, eta, xi_dot, eta_dot) in zip(
                [self.load] + [q.body for q in self.quads], bodies, strict=True):
            energy += body.kinetic_energy(xi_dot, eta, eta_dot)
            energy += body.mass * body.gravity * float(xi[2])
        if self._elastic:
            assert isinstance(self.rope, ElasticRope)
            intact = (np.ones(self._n, dtype=bool) if rope_intact is None
                      else boolean_mask("rope_intact", rope_intact, self._n))
            tie_pos, _ = self.tie_points_world(x)
            stored = self.rope.potential_energy(tie_pos, bodies[1:, 0])
            energy += float(stored[intact].sum())
        return energy

    # -- validation, once per call ----------------------------------------------------------
    def _state_vector(self, x: np.ndarray | SystemState) -> np.ndarray:
        if isinstance(x, SystemState):
            if x.n != self._n:
                raise ModelError("x", x, f"has {x.n} quad-rotors, the system {self._n}")
            return x.to_vector()
        return finite_array("x", x, (self.state_size,))

    def _check_input(self, u: PlantInput) -> None:
        if not isinstance(u, PlantInput):
            raise ModelError("u", u, "must be a PlantInput")
        if u.n != self._n:
            raise ModelError("u.rotor_speeds_sq", u.rotor_speeds_sq,
                             f"has {u.n} quad-rotors, the system {self._n}")
        if not self._elastic and u.rope_forces is None:
            raise ModelError("u.rope_forces", None, "ideal ropes need the allocated forces")

    def _hold(self, u: PlantInput) -> _Held:
        """Digest one sample's input: rotor clipping, (21), failure masks, ideal rope forces."""
        self._check_input(u)
        n = self._n
        speeds_sq = np.clip(u.rotor_speeds_sq, 0.0, self._max_speed_sq)
        wrench = np.einsum("nij,nj->in", self._unmix, speeds_sq) * u.motor_ok  # (4, n)
        thrust = np.zeros(n + 1)
        thrust[1:] = wrench[0]
        torque = np.zeros((3, n + 1))
        torque[:, 1:] = wrench[1:]
        intact = u.rope_intact.astype(float)
        base = self._weight.copy()
        if self._elastic:
            return _Held(thrust, torque, base, None, self._stiff * intact,
                         self._damp * intact)
        assert u.rope_forces is not None
        forces = u.rope_forces * intact[:, None]  # (n, 3) on the load
        base[:, 0] += forces.sum(axis=0)
        base[:, 1:] -= forces.T
        # sum_i p_i x (R^T F_i) = sum_{b,k} gain[a, b, k] R[k, b]
        gain = np.einsum("iab,ik->abk", self._tie_cross, forces).reshape(3, 9)
        return _Held(thrust, torque, base, gain, None, None)

    def _raise_gimbal(self, x: np.ndarray) -> None:
        eta = x.reshape(self._n + 1, 4, 3)[:, 1]
        worst = int(np.argmin(np.abs(np.cos(eta[:, 1]))))
        field = "x.load_attitude" if worst == 0 else f"x.quad_attitude[{worst - 1}]"
        check_gimbal(eta[worst], field)

    # -- the vectorised right-hand side -----------------------------------------------------
    def _derivative(self, t: float, x: np.ndarray, held: _Held) -> np.ndarray:
        """Unchecked ``dx/dt``, written row by row over all bodies at once.

        The state is transposed once to ``(12, n + 1)`` (rows xi, eta, xi_dot, eta_dot; column
        0 the load, column ``i + 1`` quad-rotor ``i``) so that every operation below is a
        same-shape operation on contiguous ``(n + 1,)`` rows: on arrays this small numpy's
        per-call overhead, which broadcasting and fancy indexing multiply, is the cost.
        """
        nb = self._n + 1
        rows = x.reshape(nb, 12).T.copy()  # (12, n + 1)
        cos, sin = np.cos(rows[3:6]), np.sin(rows[3:6])
        cf, ct, cp = cos[0], cos[1], cos[2]
        sf, st, sp = sin[0], sin[1], sin[2]
        inv_ct = 1.0 / ct
        if inv_ct.dot(inv_ct) >= _GIMBAL_BOUND:
            self._raise_gimbal(x)
        fd, td, pd = rows[9], rows[10], rows[11]

        # the load's R = Rz Ry Rx (NOTES 1) as vec(R) = its columns, in Python floats
        lcf, lct, lcp = cos[:, 0].tolist()
        lsf, lst, lsp = sin[:, 0].tolist()
        columns = [lcp * lct, lsp * lct, -lst,
                   lcp * lst * lsf - lsp * lcf, lsp * lst * lsf + lcp * lcf, lct * lsf,
                   lcp * lst * lcf + lsp * lsf, lsp * lst * lcf - lcp * lsf, lct * lcf]

        force = held.base_force.copy()  # (3, n + 1): gravity (+ the held ideal-rope forces)
        torque = held.torque.copy()  # (3, n + 1): rotor torques (21), load column 0
        if self._elastic:
            ld, lt, lp = rows[9:12, 0].tolist()
            omega_world = (lct * lcp * ld - lsp * lt, lct * lsp * ld + lcp * lt,
                           lp - lst * ld)  # Q eta_dot (3) of the load
            rope, rot = self._elastic_forces(rows, columns, omega_world, held)  # (3, n)
            force[:, 0] += rope.sum(axis=1)
            force[:, 1:] -= rope
            # body torque sum_i p_i x (R^T F_i) = R^T sum_i (R p_i) x F_i, the world torque of (10)
            torque[:, 0] = self._torque_map.dot(rot.T.dot(rope).ravel())
        else:
            torque[:, 0] = held.torque_gain.dot(np.array(columns))  # the same, (10)
        if self._has_wind:
            force += np.multiply.outer(self.wind.force(t), self._wind_mask)

        # thrust u R e3 = u (cp st cf + sp sf, sp st cf - cp sf, ct cf), (19) with NOTES 4
        thrust = held.thrust
        stcf = st * cf
        ctcf = ct * cf
        force[0] += thrust * (cp * stcf + sp * sf)
        force[1] += thrust * (sp * stcf - cp * sf)
        force[2] += thrust * ctcf

        out = np.empty((12, nb))
        out[0:6] = rows[6:12]
        np.multiply(force, self._inv_mass_rows, out=out[6:9])

        # omega_b = W eta_dot (NOTES 1)
        stpd = st * pd
        ctsf = ct * sf
        w0 = fd - stpd
        w1 = cf * td + ctsf * pd
        w2 = ctcf * pd - sf * td
        # omega_dot = J^-1 (tau - omega x J omega)   (Newton-Euler form of (5), NOTES 2)
        if self._diagonal:
            jxx, jyy, jzz = self._inertia_rows
            j0, j1, j2 = jxx * w0, jyy * w1, jzz * w2
            ixx, iyy, izz = self._inv_inertia_rows
            a0 = (torque[0] - (w1 * j2 - w2 * j1)) * ixx
            a1 = (torque[1] - (w2 * j0 - w0 * j2)) * iyy
            a2 = (torque[2] - (w0 * j1 - w1 * j0)) * izz
        else:
            omega = np.stack([w0, w1, w2], axis=1)[:, :, None]  # (n + 1, 3, 1)
            j0, j1, j2 = (self._inertia @ omega)[:, :, 0].T
            torque[0] -= w1 * j2 - w2 * j1
            torque[1] -= w2 * j0 - w0 * j2
            torque[2] -= w0 * j1 - w1 * j0
            a0, a1, a2 = (self._inv_inertia @ torque.T[:, :, None])[:, :, 0].T
        # b = omega_dot - W_dot eta_dot
        fp = fd * pd
        g = td * (fd + stpd)
        b0 = a0 + ct * (td * pd)
        b1 = a1 + sf * g - ctcf * fp
        b2 = a2 + cf * g + ctsf * fp
        # eta_ddot = W^-1 b = (b0 + tan(theta) m, cf b1 - sf b2, m / ct), m = sf b1 + cf b2
        m = sf * b1 + cf * b2
        np.subtract(cf * b1, sf * b2, out=out[10])
        np.multiply(m, inv_ct, out=out[11])
        np.add(b0, st * out[11], out=out[9])
        return out.T.ravel()

    def _elastic_forces(self, rows: np.ndarray, columns: list[float],
                        omega_world: tuple[float, float, float], held: _Held
                        ) -> tuple[np.ndarray, np.ndarray]:
        """``(forces on the load (3, n), R (3, 3))`` for elastic ropes (the law of
        dynamics.ropes, unchecked). ``rows`` is the ``(12, n + 1)`` state, ``columns`` vec(R)
        of the load, ``omega_world`` its angular velocity: tie point ``i`` sits at
        ``xi + R p_i`` and moves at ``xi_dot + omega_world x (R p_i)``."""
        x0, y0, z0, _, _, _, vx, vy, vz, _, _, _ = rows[:, 0].tolist()
        wx, wy, wz = omega_world
        a0, a1, a2, b0, b1, b2, c0, c1, c2 = columns  # the columns a, b, c of R
        tie_map = np.array([  # [[R, xi], [skew(omega_world) R, xi_dot]] (6, 4)
            [a0, b0, c0, x0], [a1, b1, c1, y0], [a2, b2, c2, z0],
            [wy * a2 - wz * a1, wy * b2 - wz * b1, wy * c2 - wz * c1, vx],
            [wz * a0 - wx * a2, wz * b0 - wx * b2, wz * c0 - wx * c2, vy],
            [wx * a1 - wy * a0, wx * b1 - wy * b0, wx * c1 - wy * c0, vz],
        ])
        tie = tie_map.dot(self._tie_h)  # (6, n): tie-point positions, then velocities
        d = rows[0:3, 1:] - tie[0:3]  # (3, n) tie point -> quad-rotor
        d_dot = rows[6:9, 1:] - tie[3:6]
        length = np.sqrt(np.maximum((d * d).sum(axis=0), TINY_LENGTH**2))
        inv_length = 1.0 / length
        stretch = length - self._rest
        tension = held.stiffness * stretch + held.damping * ((d * d_dot).sum(axis=0) * inv_length)
        tension = np.maximum(tension, 0.0) * (stretch > 0.0)
        scale = tension * inv_length
        forces = np.empty((3, self._n))
        np.multiply(d[0], scale, out=forces[0])
        np.multiply(d[1], scale, out=forces[1])
        np.multiply(d[2], scale, out=forces[2])
        return forces, tie_map[:3, :3]
