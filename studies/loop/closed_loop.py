"""The closed loop of the paper's Figure 2, one scenario and one allocator, as five stages:

    wrench    load state -> LoadController (6)-(9) -> wrench (f, tau_world)
    allocate  AllocationProblem (10)-(13), updated in place of a new one -> allocator.solve
              -> rope forces F_i (the allocator's own fallback when it finds none)
    command   CommandGenerator (16) + filter -> quad-rotor references
    quads     QuadController (23)-(32) + adaptive element -> rotor speeds (22)
    plant     CoupledSystem (load + quads + ropes + wind), RK4 over one sample, with the
              failures (cut ropes, stopped motors) applied inside (``LoopPlant``)

``simulate(scenario, allocator)`` builds the models once (``ClosedLoop.build``), validates the
run's allocation problem once (``ClosedLoop.start``), runs ``ClosedLoop.sample`` per sample
(each stage timed by a ``StageTimer``), records each ``Sample`` (``SimulationLog.record``) and
returns a ``SimulationResult``. The allocator (a name such as ``"qp:backend=daqp"`` or an
``Allocator`` instance) is warm-started from sample to sample; when it finds no solution the
loop flies its ``fallback`` (the last good forces, ropes out of service zeroed) and records the
status (``ill-posed`` when a tie point entered the constraint sphere). Rope models: ``ideal``
(the load receives the forces the loop applies, each quad their opposite) or ``elastic``
(tension-only springs; each quad is sent to the rest length plus the stretch that gives its
allocated tension). Failure events (``Scenario.failures``) cut ropes or stop motors in the
plant at their time, and take the agent out of the allocation (``active``) after their
detection delay.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from allocation import Allocation, AllocationProblem, Allocator
from control import (
    CommandGenerator,
    FilterSpec,
    Helix,
    LoadController,
    LoadGains,
    QuadController,
    QuadGains,
)
from control.load_frame import LoadFrameCommandGenerator
from control.tension import realised_tensions
from control.transition import hanging_attitude
from dynamics.errors import ModelError
from dynamics.quadrotor import Quadrotor
from dynamics.rigid_body import RigidBody, UnphysicalInertiaWarning
from dynamics.ropes import ElasticRope, IdealRope
from dynamics.rotations import (
    cross_rows,
    rotation,
    thrust_attitude,
    world_rate_map,
)
from dynamics.system import CoupledSystem
from dynamics.wind import GaussianGust

from ..errors import DivergenceError, ScenarioError
from ..scenario.model import Scenario
from .allocators import resolve_allocator
from .models import (
    adaptive_params,
    quadrotor,
    thrust_envelope,
    transition_budget,
    warn_unphysical_inertia,
)
from .plant import FailureSchedule, LoopPlant, failure_masks
from .result import SimulationLog, SimulationResult, summarize
from .sample import Sample
from .timer import StageTimer, clock

E3 = np.array([0.0, 0.0, 1.0])


@dataclass
class ClosedLoop:
    """The models a scenario builds, once (the "transcription" of the scenario), and the
    stages of one sample of Figure 2: ``wrench``, ``allocate``, ``command``, ``quads``,
    ``plant``, chained by ``sample``."""

    scenario: Scenario
    plant: LoopPlant
    load_controller: LoadController
    generator: CommandGenerator | LoadFrameCommandGenerator
    quad_controller: QuadController
    trajectory: Helix
    rope: IdealRope | ElasticRope
    tie_points: np.ndarray
    quad_model: Quadrotor
    rest_length: float
    """l_i of (16) (the rope's rest length for elastic ropes), m."""
    compliance: float
    """1 / stiffness for elastic ropes (the stretch per newton), 0 for ideal ones; m/N."""
    solver: Allocator | None = None
    failures: FailureSchedule | None = None
    _problem: AllocationProblem | None = None
    _spent: AllocationProblem | None = None
    """The last sample's problem (``AllocationProblem.updated`` of ``_problem`` or
    ``_carried``), which the next sample rewrites in place."""
    _carried: AllocationProblem | None = None
    """The run's problem with the survivors' carrier cone (``failure_response.carrier``)
    and lie cone (``failure_response.follow``), used once a failure is detected; ``None``
    when both parts are off."""
    _follow: bool = False
    _held: np.ndarray | None = None
    _trim: np.ndarray | None = None
    """``(n,)`` m added to each rope length of (16) after detection on elastic ropes, the
    integral of its tension error (``failure_response.trim``), or ``None`` when it is off."""
    _counted: np.ndarray | None = None
    _parked: np.ndarray | None = None
    _tied: np.ndarray | None = None
    """``(n,)`` bool: agents whose failure leaves them tied to the load by an elastic rope
    (motor loss), whose measured pull the allocation subtracts after detection
    (``failure_response.dead_weight``); ``None`` when there are none or the part is off."""
    """Extra rope length (m) ``(n,)`` of the failed agents' references once detected
    (``failure_response.park``), or ``None``."""

    @classmethod
    def build(cls, scenario: Scenario, solver: Allocator | None = None) -> ClosedLoop:
        """The loop of ``scenario``, allocating with ``solver`` (reset here)."""
        s = scenario
        tie = s.load.tie_point_array()
        n = tie.shape[0]
        with warnings.catch_warnings(record=True) as unphysical:
            warnings.simplefilter("always", UnphysicalInertiaWarning)
            load = RigidBody(s.load.mass, np.diag(s.load.inertia), name="load")
            load_model = RigidBody(s.load.mass * s.model.load_mass,
                                   np.diag(s.load.inertia) * s.model.load_inertia,
                                   name="load_model")
        if unphysical:
            warn_unphysical_inertia(tuple(s.load.inertia))
        quad = quadrotor(s, 1.0, 1.0, "quad")
        if s.rope.model == "ideal":
            rope: IdealRope | ElasticRope = IdealRope(s.rope.length)
        else:
            rope = ElasticRope(s.rope.length, s.rope.stiffness, s.rope.damping)
        wind = None
        if s.wind.enabled:
            wind = GaussianGust(s.wind.amplitude, s.wind.centre, s.wind.width)
        failures = FailureSchedule(s)
        plant = LoopPlant(CoupledSystem(load, quad, tie, rope, wind, wind_on_load=s.wind.on_load,
                                        wind_on_quads=s.wind.on_quads),
                          failures, s.simulation.substeps)
        m = s.model
        quad_model = quadrotor(s, m.quad_mass, m.quad_inertia, "quad_model")
        lc = s.load_control
        load_controller = LoadController(load_model, LoadGains(
            lc.kp_position, lc.kd_position, lc.kp_attitude, lc.kd_attitude))
        qc = s.quad_control
        spec = FilterSpec(qc.reference_filter_frequency, qc.reference_filter_damping)
        if qc.reference_frame == "load":
            generator: CommandGenerator | LoadFrameCommandGenerator = \
                LoadFrameCommandGenerator(tie, spec, s.simulation.dt, qc.slack_force,
                                          hold_slack=s.failure_response.uses("transition"))
        else:
            generator = CommandGenerator(tie, rope.length_for_tension(np.zeros(n)), spec,
                                         s.simulation.dt)
        quad_controller = QuadController(
            quad_model,
            QuadGains(qc.kp_position, qc.kd_position, qc.kp_attitude, qc.kd_attitude),
            n=n, dt=s.simulation.dt,
            attitude_filter=FilterSpec(qc.attitude_filter_frequency, qc.attitude_filter_damping),
            adaptive_params=adaptive_params(s), envelope=thrust_envelope(s, quad_model))
        t = s.trajectory
        trajectory = Helix(t.radius, t.angular_rate, t.climb_rate, t.start_height)
        compliance = 0.0 if s.rope.model == "ideal" else 1.0 / s.rope.stiffness
        if solver is not None:
            solver.reset()
        return cls(s, plant, load_controller, generator, quad_controller, trajectory, rope, tie,
                   quad_model, s.rope.length, compliance, solver, failures)

    # -- the start ------------------------------------------------------------------------
    def start(self) -> np.ndarray:
        """Start on the reference: the load at its pose and velocity, each quad-rotor at its
        (16) point for the allocation of the first sample, moving with the load, tilted to
        give the thrust it needs; filters and controllers reset there. Validates the
        allocation problem of the run (the samples update it). Returns the state
        ``(12 (n + 1),)``."""
        s = self.scenario
        ref = self.trajectory(0.0)
        load = np.concatenate([ref.position, ref.attitude, ref.velocity, ref.rate])
        cmd = self.load_controller.wrench(load[0:3], load[3:6], load[6:9], load[9:12], ref)
        rot = rotation(ref.attitude)
        _, _, active = self.failures.masks(0.0)
        a = s.allocation
        self._lie = a.lie_weight  # the ropes' lie: from the first sample on (the start
        # places the quad-rotors along its own answer)
        self._problem = AllocationProblem(self.tie_points, rot, cmd.force, cmd.torque,
                                          a.sphere_height, a.sphere_radius,
                                          s.rope_force_bound(), active, s.tie_break_weight(),
                                          s.allocation_priority(), lie_weight=self._lie)
        response = s.failure_response
        self._carried, self._parked, self._tied, self._spent = None, None, None, None
        self._trim = (np.zeros(s.n) if response.uses("trim") and s.rope.model == "elastic"
                      and s.failures else None)
        if response.uses("dead_weight") and s.rope.model == "elastic" \
                and not response.uses("release"):  # a released carrier pulls nothing
            tied = np.zeros(s.n, dtype=bool)
            for event in s.failures:
                tied[event.agent] = event.kind == "motor_loss"
            cut = {e.agent for e in s.failures if e.kind == "rope_cut"}
            tied[list(cut)] = False
            self._tied = tied if tied.any() else None
        if response.uses("carrier") and s.failures:
            q = self.quad_model
            self._carried = dataclasses.replace(self._problem,
                                                carrier_tilt=response.carrier_tilt,
                                                carrier_lift=q.mass * q.gravity)
        self._follow = response.uses("follow") and s.rope.model == "elastic" and bool(s.failures)
        if self._follow:  # the survivors' lie cones (lying: written at each sample)
            carried = self._problem if self._carried is None else self._carried
            self._carried = dataclasses.replace(carried, lie_angle=response.follow_angle)
        result = self.solver.solve(self._problem)
        if not result.usable:  # found, or degraded when the scenario asks for a priority
            raise ScenarioError("scenario", s.name, "the first sample's wrench has no "
                                f"allocation ({result.status}: {result.message})")
        forces = np.array(result.forces)
        self._held = forces.copy()
        self._counted = None if active is None else active.copy()
        lengths = self.rope.length_for_tension(np.linalg.norm(forces, axis=1))
        points, velocities = self.generator.start(load, rot, forces, lengths)
        omega = world_rate_map(ref.attitude) @ ref.rate
        q = self.quad_model
        accel = ref.acceleration + cross_rows(omega, cross_rows(omega, points - ref.position))
        thrust_vec = q.mass * (accel + q.gravity * E3) + forces
        attitudes, _ = thrust_attitude(thrust_vec, s.quad_control.yaw)
        rates = np.zeros((s.n, 3))
        self.quad_controller.reset(points, attitudes, velocities, rates)
        x = np.concatenate([load, np.column_stack([points, attitudes, velocities,
                                                   rates]).ravel()])
        self._start_buffers(x)
        return x

    def _start_buffers(self, x: np.ndarray) -> None:
        """The buffers each sample's stages write (one set per run) and the ``Sample`` that
        shows them."""
        s, n, ctrl = self.scenario, self.scenario.n, self.quad_controller
        # the load's reference and wrench rows in one buffer, the agents' references, points
        # and flown forces in another: the record reads each sample in one compiled call
        self._load_rows, self._agent_rows = np.zeros((16, 3)), np.zeros((5, n, 3))
        self._ref, self._cmd, self._aim = self._load_rows[:6], self._load_rows[6:], np.zeros((6, 3))
        self._rot, self._wrench_rows = self._cmd[7:], (self._cmd[0], self._cmd[1])
        self._pseudo_rows = (self._cmd[3], self._cmd[4])  # v_xi, v_eta
        self._failing = bool(self.failures.events)  # ``active`` is None at every sample else
        self._refs, self._points = self._agent_rows[:3], self._agent_rows[3]
        self._forces = self._agent_rows[4]
        self._n = n  # ``Scenario.n`` (a property that reads the tie points) once per run
        # the state in two buffers, sample after sample (the plant writes the next state into
        # the one the sample does not read), each with its load and quad-rotor views
        self._states = (np.empty(x.shape[0]), np.empty(x.shape[0]))
        self._views = tuple((buf[:12], buf[12:].reshape(n, 12)) for buf in self._states)
        self._see(x)
        self._yaw = np.full(n, float(s.quad_control.yaw))
        self._rest_lengths = np.full(n, float(self.rest_length))
        self._hang = s.failure_response.uses("hang") and bool(s.failures)
        self._formation = s.formation_attitude()
        self._measured_yaw = s.tie_attitude() == "tilt"  # the formation's yaw: the load's
        self._realise = (s.failure_response.realise_weight
                         if s.failure_response.uses("realise") and s.rope.model == "elastic"
                         and s.failures else None)  # mu of control.tension, or None: off
        self._bound = s.rope_force_bound()
        self._asked = (self._cmd[0], self._cmd[1])  # the wrench the allocation was asked
        self._tied_load = np.zeros(12)  # the load state (16) places the tie points at
        self._tied_accel = np.zeros(3)  # and its attitude's acceleration ('tilt')
        self._aimed = self._ref  # the reference the load controller aimed at this sample
        self._measured = s.quad_control.rope_feedforward == "measured"
        self._dt, self._lag = s.simulation.dt, s.allocation.force_lag
        self._limit = s.simulation.divergence_limit
        self._sample = Sample(0, 0.0, x, self._ref, self._cmd, None, self._forces, self._refs,
                              self._points, self._forces, ctrl.rotor_speeds_sq, ctrl.saturated,
                              ctrl.envelope_clamped, None, ctrl.output_weights,
                              load_rows=self._load_rows, agent_rows=self._agent_rows)

    # -- one sample of Figure 2 -----------------------------------------------------------
    def sample(self, k: int, x: np.ndarray, timer: StageTimer) -> tuple[Sample, np.ndarray]:
        """Sample ``k`` from state ``x``: every stage once, each lap timed. Returns the
        sample (the loop's buffers: see ``Sample``) and the state one ``dt`` later (one of
        the loop's two state buffers: copy it to keep it past the next sample)."""
        t, lap = k * self._dt, timer.lap
        if x is not self._x:
            self._see(x)
        cmd = self.wrench(t, x)
        lap(clock())
        result, forces, rot, active = self.allocate(t, x, cmd)
        lap(clock())
        if active is not None:
            self._respond(active, forces)
        refs, _ = self.command(x, rot, cmd, forces)
        lap(clock())
        applied = self.plant.forces(t, x, forces)
        if self._trim is not None and active is not None and not active.all():
            self._trim_lengths(forces, applied, active)
        speeds_sq = self.quads(x, refs, applied, forces)
        lap(clock())
        x_next = self.plant.step(t, x, self._dt, speeds_sq, forces, self._next)
        lap(clock())
        sample = self._sample
        sample.k, sample.t, sample.x, sample.allocation = k, t, x, result
        sample.applied, sample.active = applied, active
        sample.transition = self.generator.transition_active
        return sample, x_next

    def _trim_lengths(self, forces: np.ndarray, applied: np.ndarray,
                      active: np.ndarray) -> None:
        """The tension trim after a detection (elastic ropes): each survivor's rope length
        grows by ``dt / trim_time`` of its tension error, allocated ``|F_i|`` less measured
        ``|T_i|`` ``(n, 3)`` each, in metres of stretch (``1 / k``), within ``trim_limit``.
        A carrier that flies off its reference along its rope pulls the wrong force by
        ``k`` per metre; the trim moves its reference until it pulls what it was asked."""
        response = self.scenario.failure_response
        error = (np.sqrt(np.einsum("ij,ij->i", forces, forces))
                 - np.sqrt(np.einsum("ij,ij->i", applied, applied)))
        self._trim += (self._dt / response.trim_time) * self.compliance * error * active
        np.clip(self._trim, -response.trim_limit, response.trim_limit, out=self._trim)

    def _see(self, x: np.ndarray) -> None:
        """Make ``x`` the state the stages read: its load ``(12,)`` and quad-rotor ``(n, 12)``
        views, and the other buffer for the next state."""
        states = self._states
        if x is states[0]:
            (self._x_load, self._x_quads), self._next = self._views[0], states[1]
        elif x is states[1]:
            (self._x_load, self._x_quads), self._next = self._views[1], states[0]
        else:
            self._x_load, self._x_quads = x[:12], x[12:].reshape(self._n, 12)
            self._next = states[0]
        self._x = x

    def _respond(self, active: np.ndarray, forces: np.ndarray) -> None:
        """The failure response at a detection (the allocation's agents changed): the
        survivors' transitions and the command-rate limit of the envelope."""
        changed = self._counted is not None and bool((active != self._counted).any())
        self._counted = active.copy()
        if not changed:
            return
        response = self.scenario.failure_response
        if response.uses("park"):
            self._parked = np.where(active, 0.0, response.park_distance)
        if response.uses("transition"):
            budget = transition_budget(response, self.quad_controller.envelope,
                                       self.quad_model, forces)
            self.generator.begin_transition(budget,
                                            response.transition_min_duration,
                                            response.swing_speed, response.anchor_speed)
        if response.uses("envelope"):
            self.quad_controller.limit_tilt_rate()
        if response.uses("steady") and self.compliance > 0.0 \
                and isinstance(self.generator, LoadFrameCommandGenerator):
            self.generator.blend_directions(response.steady_force)  # slow rope directions

    def wrench(self, t: float, x: np.ndarray) -> np.ndarray:
        """The load reference at ``t`` (into the sample's ``reference`` rows) and the load
        controller's wrench (6)-(9), returned as the rows ``(10, 3)`` of
        ``control.load.LoadCommand``'s fields; raises ``ModelError`` when the load error
        exceeds ``simulation.divergence_limit``."""
        load, ref, cmd = self._x_load if x is self._x else x[:12], self._ref, self._cmd
        self.trajectory.fill(t, ref)
        aim = ref
        if self._hang:
            active = self.failures.active(t)
            if active is not None and not active.all():
                aim = self._aim
                aim[:3] = ref[:3]
                aim[3:] = hanging_attitude(load[3:6], load[9:12], ref[3], ref[4], ref[5])
        self._aimed = aim
        try:
            err = self.load_controller.fill(load, aim, cmd)
        except ModelError:  # e_xi = xi_r - xi, written even at gimbal lock: a diverged run
            e = cmd[5]  # says so
            err = math.sqrt(e.dot(e))
            if err > self._limit:
                raise self._diverged(err)  # noqa: B904 (the gimbal lock is its context)
            raise
        if err > self._limit:
            raise self._diverged(err)
        return cmd

    def _diverged(self, err: float) -> ModelError:
        return ModelError("load position error", err,
                          f"exceeds simulation.divergence_limit = {self._limit}")

    def allocate(self, t: float, x: np.ndarray, cmd: np.ndarray
                 ) -> tuple[Allocation, np.ndarray, np.ndarray, np.ndarray | None]:
        """(10)-(15): the allocator's answer for this sample's rotation and wrench ``cmd``
        ``(10, 3)`` (rows f, tau_w first, R last), and the forces to fly ``(n, 3)`` (the allocator's
        own fallback when it found none; after the force lag). Returns ``(allocation,
        forces, R (3, 3), active (n,) or None)``."""
        rot = self._rot  # R(eta), written by the load controller (``wrench``)
        active = self.failures.active(t) if self._failing else None
        base = self._problem
        if self._carried is not None and active is not None and not active.all():
            base = self._carried  # a failure was detected: the survivors' carrier cones
        # the rows f, tau_w (of the loop's own buffer: views made once per run)
        force, torque = self._wrench_rows if cmd is self._cmd else (cmd[0], cmd[1])
        if self._tied is not None and active is not None and not active.all():
            # a failed carrier still tied to the load (its motors stopped, its elastic rope
            # intact) pulls on it: the survivors allocate the rest of the wrench
            pull = self.plant.forces(t, x, np.zeros((self._n, 3)))
            pull = pull * (~active & self._tied)[:, None]
            force = force - pull.sum(axis=0)
            torque = torque - cross_rows(self.tie_points @ rot.T, pull).sum(axis=0)
        self._asked = (force, torque)
        lying = None
        if self._lie > 0.0 or (self._follow and base is self._carried):
            # the ropes' lie (for the lie term, or the survivors' lie cones): from each tie
            # point to its quad-rotor
            quads = (self._x_quads if x is self._x else x[12:].reshape(self._n, 12))[:, :3]
            lying = quads - (x[:3] + self.tie_points @ rot.T)
        # the previous sample's problem, rewritten in place (nothing keeps it: see ``Sample``)
        problem = base.updated(rot, force, torque, active, lying, into=self._spent)
        self._spent = problem
        result = self.solver.solve(problem)
        # found, or degraded: this sample's own answer; else the allocator's own fallback
        forces = result.forces if result.status.usable else self.solver.fallback(problem)
        if self._lag > 0.0:  # the ropes' forces follow the allocation with a lag
            smooth = self._dt / (self._lag + self._dt)
            self._held = self._held + smooth * (forces - self._held)
            forces = self._held if active is None else self._held * active[:, None]
        flown = self._forces
        flown[:] = forces
        return result, flown, rot, active

    def command(self, x: np.ndarray, rot: np.ndarray, cmd: np.ndarray,
                forces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The command generator C: the filtered quad-rotor references ``(3, n, 3)`` (value,
        rate, acceleration) and the raw (16) points ``(n, 3)``, with each rope's length for
        its force (its rest length plus the stretch); ``cmd`` the wrench rows ``(10, 3)``.

        With ``Scenario.formation_attitude`` (elastic ropes by default) the tie points of (16)
        are placed at the attitude the load controller aims at, ``R(eta_r) p_i``, not at the
        measured one: a load that tilts away stretches the ropes on one side and slackens them
        on the other, and that torque, ``sum_i k_i |p_i x d_i|^2`` per radian in series with
        the quad-rotors' position loops, holds it. With the measured attitude the formation
        turns with the load and only the allocated torque (``k_p`` per radian) does.
        ``"tilt"`` (the elastic default) aims the roll and pitch but follows the measured yaw:
        about the vertical the formation's stretch is a stiff spring (the ropes' tangential
        lean) that the rope dampers, acting along nearly radial ropes, hardly damp, and after
        a cut it rocked the load by +-0.5 rad; the yaw is then held by the allocated torque,
        as on ideal ropes."""
        lengths = self._rest_lengths  # ideal ropes: l_i, whatever the force
        if self.compliance > 0.0:
            sizes = np.sqrt(np.einsum("ij,ij->i", forces, forces))
            active = self._counted
            if self._realise is not None and active is not None and not active.all():
                arms = self.tie_points @ rot.T  # the measured attitude: where the ropes are
                quads = (self._x_quads if x is self._x else x[12:].reshape(self._n, 12))[:, :3]
                sizes = realised_tensions(arms, quads, x[:3] + arms, *self._asked, sizes,
                                          active, self._realise, self._bound)
            lengths = self.rest_length + self.compliance * sizes
            if self._trim is not None:  # the tension trim (after a detection)
                lengths = lengths + self._trim
        if self._parked is not None:  # failed agents clear the survivors' space
            lengths = lengths + self._parked
        v_position, v_attitude = self._pseudo_rows if cmd is self._cmd else (cmd[3], cmd[4])
        load = self._x_load if x is self._x else x[:12]
        if self._formation:  # (16) at the attitude aimed at: R(eta_r) p_i, its rates
            aim, tied = self._aimed, self._tied_load
            tied[:] = load
            tied[3:6], tied[9:12] = aim[3], aim[4]
            if self._measured_yaw:  # 'tilt': the aimed roll and pitch, the measured yaw
                yaw_accel = v_attitude[2]
                tied[5], tied[11] = load[5], load[11]
                v_attitude = self._tied_accel
                v_attitude[:] = aim[5]
                v_attitude[2] = yaw_accel
            else:
                v_attitude = aim[5]
            load, rot = tied, rotation(tied[3:6])
        self.generator.step(load, rot, v_position, v_attitude, forces, lengths, self._refs,
                            self._points)
        return self._refs, self._points

    def quads(self, x: np.ndarray, refs: np.ndarray, applied: np.ndarray,
              forces: np.ndarray) -> np.ndarray:
        """The quad-rotor controllers (23)-(32) with the adaptive element, tracking ``refs``
        ``(3, n, 3)``, fed forward the measured or the allocated rope forces; their squared
        rotor speeds ``(n, 4)``."""
        feedforward = applied if self._measured else forces
        quads = self._x_quads if x is self._x else x[12:].reshape(self._n, 12)
        return self.quad_controller.step(quads, refs, feedforward,
                                         self._yaw)


def simulate(scenario: Scenario, allocator: str | Allocator = "socp",
             progress: Callable[[int, int], None] | None = None) -> SimulationResult:
    """Run ``scenario`` in closed loop with ``allocator``; see the module docstring.

    ``progress(done, total)`` is called every 1 % of the samples when given. Raises
    ``DivergenceError`` (with ``.partial``, the result up to that sample) when the state
    leaves the model's domain or the load error exceeds ``simulation.divergence_limit``.

    The run uses one BLAS thread (``threadpoolctl``), as a study's pool and Dask workers do
    (``studies.batch.executors.SINGLE_THREADED``): the loop's algebra is on 3- to 12-element
    arrays, where more threads only cost, and a run after a failure on elastic ropes is
    chaotic enough that the summation order of another thread count changes its outcome. So
    a run gives the same numbers in this process as in a study's workers.
    """
    if not isinstance(scenario, Scenario):
        raise ScenarioError("scenario", type(scenario).__name__, "must be a Scenario")
    with threadpool_limits(limits=1):
        return _simulate(scenario, resolve_allocator(allocator), progress)


def _simulate(scenario: Scenario, allocator: Allocator,
              progress: Callable[[int, int], None] | None) -> SimulationResult:
    """``simulate``'s body."""
    loop = ClosedLoop.build(scenario, allocator)
    sim = scenario.simulation
    steps = max(1, int(round(sim.duration / sim.dt)))
    log = SimulationLog(steps, scenario.n, scenario.adaptive.hidden)
    timer = StageTimer(steps)
    every = max(1, steps // 100)
    error: str | None = None
    x = loop.start()
    start = time.perf_counter()
    lap = timer.lap
    for k in range(steps):
        try:
            lap(clock())  # the sample's start; each stage's end is a lap too
            sample, x = loop.sample(k, x, timer)
            log.record(sample)
            lap(clock())
        except (ModelError, FloatingPointError, np.linalg.LinAlgError) as exc:
            error = f"t = {k * sim.dt:.3f} s: {exc}"
            break
        if progress is not None and (k + 1) % every == 0:
            progress(k + 1, steps)
    wall = time.perf_counter() - start
    log.set_times(timer)
    log.trim()
    a = scenario.allocation
    log.measure_violations(loop.tie_points, a.sphere_height, a.sphere_radius,
                           scenario.rope_force_bound())
    summary = summarize(log, log.count * sim.dt, wall, loop.plant.ideal, scenario.n)
    res = SimulationResult(scenario.to_dict(), loop.solver.label, log.frame(), summary,
                           log.w_first.copy(), wall, error)
    if error is not None:
        raise DivergenceError(f"{scenario.name} with {loop.solver.label} diverged at {error}",
                              res)
    return res


__all__ = ["ClosedLoop", "FailureSchedule", "LoopPlant", "Sample", "failure_masks",
           "resolve_allocator", "simulate"]
