"""The coupled system: one rigid load, ``n`` quad-rotors, ``n`` ropes and the wind.

State (``SystemState``, ``dynamics.state``; vector layout ``(12 (n + 1),)``): the load's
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

(pre-multiplying by ``W^T`` gives back ``J_eta eta_ddot + C = W^T tau_body``). The equations
are written once, in ``dynamics.system_kernel`` (compiled with numba); this class validates and
holds the parameters. Inputs are held over a step (zero-order hold); ``step`` is classic RK4.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import system_kernel as kernel
from .errors import ModelError
from .quadrotor import Quadrotor
from .rigid_body import RigidBody
from .ropes import ElasticRope, IdealRope
from .rotations import check_gimbal, rotation, world_rate_map
from .state import PlantInput, SystemState, _frozen
from .validation import boolean_mask, finite_array, finite_scalar, positive
from .wind import GaussianGust, NoWind, Wind

__all__ = ["CoupledSystem", "PlantInput", "SystemState"]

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
        diagonal = np.einsum("kii->ki", inertia)  # (n + 1, 3)
        if np.array_equal(inertia, np.einsum("ki,ij->kij", diagonal, np.eye(3))):
            inv_inertia = np.einsum("ki,ij->kij", 1.0 / diagonal, np.eye(3))  # exact 1 / J
        else:
            inv_inertia = np.linalg.inv(inertia)
        self._inertias = _frozen(np.stack([inertia, inv_inertia]))  # (2, n + 1, 3, 3)
        inv_mass = 1.0 / masses  # (n + 1,)
        # rotors, (21): (u, tau) = unmix[i] @ w^2, built through the public thrust_and_torque
        unmix = []
        for quad in quad_list:
            thrust, torque = quad.thrust_and_torque(np.eye(4))
            unmix.append(np.vstack([thrust[None, :], torque.T]))
        # (n, 4, 4), C-ordered whatever n (the stacked blocks are not: one compilation)
        self._unmix = _frozen(np.ascontiguousarray(np.stack(unmix)))
        rope_params = np.zeros((4, n))  # the kernel's rows: zeros for ideal ropes
        rope_params[kernel.MAX_SPEED_SQ] = [q.max_rotor_speed**2 for q in quad_list]
        if self._elastic:
            assert isinstance(rope, ElasticRope)
            rope_params[kernel.REST] = rope.rest_length
            rope_params[kernel.STIFFNESS] = rope.stiffness
            rope_params[kernel.DAMPING] = rope.damping
        self._rope_params = _frozen(rope_params)
        mask = np.array([self.wind_on_load] + [self.wind_on_quads] * n, dtype=float)
        self._body_params = _frozen(np.stack([inv_mass, mask]))  # (2, n + 1)
        self._has_wind = not isinstance(wind, NoWind) and bool(mask.any())
        self._wind_kind = kernel.NO_WIND
        self._gust = np.zeros((3, 3))  # rows: amplitude, centre, 1 / width
        if self._has_wind:
            if type(wind) is GaussianGust:
                self._wind_kind = kernel.GUST
                self._gust = np.array([wind.amplitude, wind.centre, 1.0 / wind.width])
            else:
                self._wind_kind = kernel.TABLE
        self._no_table = np.zeros((1, 3, 3))
        # the held input of the current step (written by kernel.hold), RK4's work space
        self._held = np.zeros((9, n + 1))
        self._held_forces = np.zeros((n, 3))
        self._scratch = np.zeros((7, 12 * (n + 1)))
        self._ones = np.ones(n)
        self._zero_forces = _frozen(np.zeros((n, 3)))
        self._readable: tuple[np.ndarray | None, np.ndarray | None] = (None, None)
        """The last writable rope-force buffer ``advance`` took, and its read-only view."""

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
        self._hold(u)
        wind = self.wind.force(t) if self._has_wind else np.zeros(3)
        out = np.empty_like(x)
        if kernel.derivative(x, float(wind[0]), float(wind[1]), float(wind[2]), self._elastic,
                             self._held, self._held_forces, self._rope_params, self.tie_points,
                             self._body_params, self._inertias, np.empty(3 * self._n),
                             out) != kernel.OK:
            self._raise_gimbal(x)
        return out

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
        self._check_input(u)
        # a writable copy of the (read-only) rotor speeds, as a closed loop hands its
        # controller's buffer (one compilation of the kernel)
        return self._advance(t, x, dt, int(substeps), np.array(u.rotor_speeds_sq),
                             self._zero_forces if u.rope_forces is None else u.rope_forces,
                             u.rope_intact.astype(float), u.motor_ok.astype(float))

    def advance(self, t: float, x: np.ndarray, dt: float, rotor_speeds_sq: np.ndarray,
                rope_forces: np.ndarray | None, rope_intact: np.ndarray | None,
                motor_ok: np.ndarray | None, substeps: int = 1,
                out: np.ndarray | None = None) -> np.ndarray:
        """``step`` without building or validating a ``PlantInput`` (a closed loop's path):
        ``x`` ``(12 (n + 1),)`` and ``rotor_speeds_sq`` ``(n, 4)`` float arrays,
        ``rope_forces`` ``(n, 3)`` (ideal ropes) or ``None``, the masks ``(n,)`` bool or
        ``None`` (all True); the new state is written into ``out`` (a float array like ``x``,
        ``x`` itself allowed) when given, else into a new array. The result is still checked
        (gimbal lock, finiteness)."""
        ones = self._ones
        if rope_forces is None:
            rope_forces = self._zero_forces
        elif rope_forces is self._readable[0]:  # a loop's one buffer: its read-only view
            rope_forces = self._readable[1]
        elif rope_forces.flags.writeable:  # the kernel takes them read-only (one compilation)
            view = rope_forces.view()
            view.setflags(write=False)
            self._readable = (rope_forces, view)
            rope_forces = view
        intact = ones if rope_intact is None else rope_intact.astype(float)
        motor = ones if motor_ok is None else motor_ok.astype(float)
        return self._advance(t, x, dt, substeps, rotor_speeds_sq, rope_forces, intact, motor,
                             out)

    def _wind_table(self, t: float, dt: float, substeps: int) -> np.ndarray:
        """The wind force at each RK4 stage time ``(substeps, 3, 3)`` for a wind that is not a
        Gaussian gust (a placeholder otherwise)."""
        if self._wind_kind != kernel.TABLE:
            return self._no_table
        h = dt / substeps
        return np.array([[self.wind.force(t + k * h + c * h) for c in (0.0, 0.5, 1.0)]
                         for k in range(substeps)])

    def _checked(self, code: int, out: np.ndarray, t: float, dt: float) -> np.ndarray:
        """``out`` after an RK4 step that returned ``code``; raises on gimbal lock or a
        non-finite state."""
        if code == kernel.GIMBAL:
            self._raise_gimbal(out)
        if code == kernel.NOT_FINITE:
            raise ModelError("x", out, f"became non-finite in a step of dt={dt:g} s from "
                             f"t={t:g} s (unstable: reduce dt or raise substeps)")
        return out

    def _advance(self, t: float, x: np.ndarray, dt: float, substeps: int,
                 rotor_speeds_sq: np.ndarray, rope_forces: np.ndarray, intact: np.ndarray,
                 motor: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The input held (``kernel.hold``) and ``substeps`` RK4 steps (``kernel.rk4``), in
        one compiled call (``kernel.advance``), into ``out`` (a new array when ``None``)."""
        if out is None:
            out = np.empty_like(x)
        table = self._no_table if self._wind_kind != kernel.TABLE else \
            self._wind_table(t, dt, substeps)
        code = kernel.advance(rotor_speeds_sq, rope_forces, intact, motor, self._unmix,
                              self._weight, t, x, dt, substeps, self._wind_kind, self._gust,
                              table, self._elastic, self._held, self._held_forces,
                              self._rope_params, self.tie_points, self._body_params,
                              self._inertias, self._scratch, out)
        return out if code == kernel.OK else self._checked(code, out, t, dt)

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

    def _hold(self, u: PlantInput) -> None:
        """Digest one sample's input (``kernel.hold``): rotor clipping, (21), failure masks,
        ideal rope forces."""
        self._check_input(u)
        kernel.hold(u.rotor_speeds_sq,
                    self._zero_forces if u.rope_forces is None else u.rope_forces,
                    u.rope_intact.astype(float), u.motor_ok.astype(float), self._elastic,
                    self._rope_params, self._unmix, self._weight, self._held, self._held_forces)

    def _raise_gimbal(self, x: np.ndarray) -> None:
        eta = x.reshape(self._n + 1, 4, 3)[:, 1]
        worst = int(np.argmin(np.abs(np.cos(eta[:, 1]))))
        field = "x.load_attitude" if worst == 0 else f"x.quad_attitude[{worst - 1}]"
        check_gimbal(eta[worst], field)
