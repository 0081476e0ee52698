"""The closed loop of the paper's Figure 2, one scenario and one allocator:

    load state -> LoadController (6)-(9) -> wrench (f, tau_world)
      -> AllocationProblem (10)-(13) -> allocator.solve -> rope forces F_i
      -> CommandGenerator (16) + filter -> QuadController (23)-(32) + adaptive element
      -> rotor speeds (22) -> CoupledSystem (load + quads + ropes + wind), RK4 over one sample

``simulate(scenario, allocator)`` builds the models once (``ClosedLoop``), runs the samples
and returns a ``SimulationResult``. The allocator (a name such as ``"qp:backend=daqp"`` or an
``Allocator`` instance) is warm-started from sample to sample; when it does not find a
solution the loop holds the last good forces (ropes out of service zeroed) and records the
status. Rope models: ``ideal`` (the load receives the forces the loop applies, each quad
their opposite) or ``elastic`` (tension-only springs; each quad is sent to the rest length
plus the stretch that gives its allocated tension). Failure events (``Scenario.failures``)
cut ropes or stop motors in the plant at their time, and take the agent out of the
allocation (``active``) after their detection delay.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from allocation import AllocationError, AllocationProblem, Allocator, make_allocator
from allocation.problem import batch_violations
from control import (
    AdaptiveParams,
    CommandGenerator,
    FilteredCommand,
    FilterSpec,
    Helix,
    LoadController,
    LoadGains,
    QuadController,
    QuadGains,
)
from control.load_frame import LoadFrameCommandGenerator
from dynamics.errors import ModelError
from dynamics.quadrotor import Quadrotor
from dynamics.rigid_body import RigidBody
from dynamics.ropes import ElasticRope, IdealRope
from dynamics.rotations import (
    cross_rows,
    rotation,
    thrust_attitude,
    world_rate_map,
    world_rate_map_dot,
)
from dynamics.system import CoupledSystem, PlantInput
from dynamics.wind import GaussianGust

from ..errors import DivergenceError, ScenarioError
from ..scenario.model import Scenario
from .result import SimulationLog, SimulationResult, summarize

E3 = np.array([0.0, 0.0, 1.0])


@dataclass
class ClosedLoop:
    """The models a scenario builds, once (the "transcription" of the scenario)."""

    scenario: Scenario
    plant: CoupledSystem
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

    @classmethod
    def build(cls, scenario: Scenario) -> ClosedLoop:
        s = scenario
        tie = s.load.tie_point_array()
        n = tie.shape[0]
        load = RigidBody(s.load.mass, np.diag(s.load.inertia), name="load")
        quad = _quad(s, 1.0, 1.0, "quad")
        if s.rope.model == "ideal":
            rope: IdealRope | ElasticRope = IdealRope(s.rope.length)
        else:
            rope = ElasticRope(s.rope.length, s.rope.stiffness, s.rope.damping)
        wind = None
        if s.wind.enabled:
            wind = GaussianGust(s.wind.amplitude, s.wind.centre, s.wind.width)
        plant = CoupledSystem(load, quad, tie, rope, wind, wind_on_load=s.wind.on_load,
                              wind_on_quads=s.wind.on_quads)
        m = s.model
        load_model = RigidBody(s.load.mass * m.load_mass,
                               np.diag(s.load.inertia) * m.load_inertia, name="load_model")
        quad_model = _quad(s, m.quad_mass, m.quad_inertia, "quad_model")
        lc = s.load_control
        load_controller = LoadController(load_model, LoadGains(
            lc.kp_position, lc.kd_position, lc.kp_attitude, lc.kd_attitude))
        qc = s.quad_control
        spec = FilterSpec(qc.reference_filter_frequency, qc.reference_filter_damping)
        if qc.reference_frame == "load":
            generator: CommandGenerator | LoadFrameCommandGenerator = \
                LoadFrameCommandGenerator(tie, spec, s.simulation.dt, qc.slack_force)
        else:
            generator = CommandGenerator(tie, rope.length_for_tension(np.zeros(n)), spec,
                                         s.simulation.dt)
        quad_controller = QuadController(
            quad_model,
            QuadGains(qc.kp_position, qc.kd_position, qc.kp_attitude, qc.kd_attitude),
            n=n, dt=s.simulation.dt,
            attitude_filter=FilterSpec(qc.attitude_filter_frequency, qc.attitude_filter_damping),
            adaptive_params=_adaptive(s))
        t = s.trajectory
        trajectory = Helix(t.radius, t.angular_rate, t.climb_rate, t.start_height)
        compliance = 0.0 if s.rope.model == "ideal" else 1.0 / s.rope.stiffness
        return cls(s, plant, load_controller, generator, quad_controller, trajectory, rope, tie,
                   quad_model, s.rope.length, compliance)


def _quad(s: Scenario, mass_scale: float, inertia_scale: float, name: str) -> Quadrotor:
    q = s.quad
    return Quadrotor(q.mass * mass_scale, np.diag(q.inertia) * inertia_scale, q.arm_length,
                     q.thrust_factor, q.drag_factor, q.max_rotor_speed, name=name)


def _adaptive(s: Scenario) -> tuple[AdaptiveParams, AdaptiveParams]:
    a = s.adaptive
    common = dict(enabled=a.enabled, hidden=a.hidden, alpha=a.alpha, gamma_w=a.gamma_w,
                  gamma_v=a.gamma_v, kappa=a.kappa, initial_weight_scale=a.initial_weight_scale)
    position = AdaptiveParams(**common, lyapunov_q=a.position_q,
                              input_scales=a.position_input_scales, seed=s.simulation.seed)
    attitude = AdaptiveParams(**common, lyapunov_q=a.attitude_q,
                              input_scales=a.attitude_input_scales, seed=s.simulation.seed + 1)
    return position, attitude


def failure_masks(scenario: Scenario, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(rope_intact, motor_ok, active)`` ``(n,)`` at time ``t``: what the plant suffers and
    which agents the allocator still counts on (failed ones after their detection delay)."""
    n = scenario.n
    intact, motor, active = (np.ones(n, dtype=bool) for _ in range(3))
    for event in scenario.failures:
        if t >= event.time:
            (intact if event.kind == "rope_cut" else motor)[event.agent] = False
        if t >= event.time + event.detection_delay:
            active[event.agent] = False
    return intact, motor, active


def resolve_allocator(allocator: str | Allocator) -> Allocator:
    """An ``Allocator`` from a spec string (``"socp:cone=linearized"``) or an instance."""
    if isinstance(allocator, Allocator):
        return allocator
    if isinstance(allocator, str):
        return make_allocator(allocator)
    raise ScenarioError("allocator", allocator, "must be an allocator name or an Allocator")


def simulate(scenario: Scenario, allocator: str | Allocator = "socp",
             progress: Callable[[int, int], None] | None = None) -> SimulationResult:
    """Run ``scenario`` in closed loop with ``allocator``; see the module docstring.

    ``progress(done, total)`` is called every 1 % of the samples when given. Raises
    ``DivergenceError`` (with ``.partial``, the result up to that sample) when the state
    leaves the model's domain or the load error exceeds ``simulation.divergence_limit``.
    """
    if not isinstance(scenario, Scenario):
        raise ScenarioError("scenario", type(scenario).__name__, "must be a Scenario")
    solver = resolve_allocator(allocator)
    solver.reset()
    loop = ClosedLoop.build(scenario)
    sim = scenario.simulation
    n, dt, substeps = scenario.n, sim.dt, sim.substeps
    steps = max(1, int(round(sim.duration / dt)))
    log = SimulationLog(steps, n, scenario.adaptive.hidden)
    x, forces = _initial_state(loop, solver)
    last_good = forces.copy()
    held = forces.copy()
    lag = scenario.allocation.force_lag
    smooth = dt / (lag + dt)
    alloc = scenario.allocation
    tie, ideal = loop.tie_points, scenario.rope.model == "ideal"
    bound = scenario.rope_force_bound()
    yaw = np.full(n, scenario.quad_control.yaw)
    measured = scenario.quad_control.rope_feedforward == "measured"
    idle = np.zeros((n, 4))
    every = max(1, steps // 100)
    error: str | None = None
    start = time.perf_counter()
    for k in range(steps):
        t = k * dt
        try:
            intact, motor, active = failure_masks(scenario, t) if scenario.failures else (
                None, None, None)
            load, quads = x[:12], x[12:].reshape(n, 12)
            ref = loop.trajectory(t)
            err = float(np.linalg.norm(ref.position - load[0:3]))
            if err > sim.divergence_limit:
                raise ModelError("load position error", err,
                                 f"exceeds simulation.divergence_limit = {sim.divergence_limit}")
            c0 = time.perf_counter()
            cmd = loop.load_controller.wrench(load[0:3], load[3:6], load[6:9], load[9:12], ref)
            a0 = time.perf_counter()
            rot = rotation(load[3:6])
            try:
                problem = AllocationProblem(tie, rot, cmd.force, cmd.torque,
                                            alloc.sphere_height, alloc.sphere_radius, bound,
                                            active, alloc.tie_break, alloc.priority)
            except AllocationError as exc:
                # the load tilted so far that a tie point entered the sphere: (12) has no
                # meaning there; record it as a status and fly on the last good forces
                result = IllPosed(str(exc))
            else:
                result = solver.solve(problem)
            a1 = time.perf_counter()
            if result.usable:  # found, or degraded: this sample's own answer
                forces = result.forces
                last_good = forces
            else:
                forces = last_good if active is None else last_good * active[:, None]
            if smooth < 1.0:  # the ropes' forces follow the allocation with a lag
                held = held + smooth * (forces - held)
                forces = held if active is None else held * active[:, None]
            refs, points = _references(loop, load, rot, cmd, forces)
            transmitted = forces if motor is None else forces * motor[:, None]
            if ideal:
                applied = transmitted if intact is None else transmitted * intact[:, None]
            else:
                applied = loop.plant.rope_forces(x, PlantInput(idle, None, intact, motor))
            feedforward = applied if measured else forces
            qcmd = loop.quad_controller.update(quads[:, 0:3], quads[:, 3:6], quads[:, 6:9],
                                               quads[:, 9:12], refs, feedforward, yaw)
            c1 = time.perf_counter()
            u = PlantInput(qcmd.rotor_speeds_sq, transmitted if ideal else None, intact, motor)
            _record(log, k, t, x, ref, cmd, forces, applied, refs.value, points, loop, qcmd, result,
                    active, a1 - a0, (a0 - c0) + (c1 - a1))
            d0 = time.perf_counter()
            x = loop.plant.step(t, x, dt, u, substeps)
            log.dynamics_time[k] = time.perf_counter() - d0
            log.count = k + 1
        except (ModelError, FloatingPointError, np.linalg.LinAlgError) as exc:
            error = f"t = {t:.3f} s: {exc}"
            log.count = max(log.count, k)
            break
        if progress is not None and (k + 1) % every == 0:
            progress(k + 1, steps)
    wall = time.perf_counter() - start
    log.trim()
    _violations(log, scenario)
    simulated = log.count * dt
    summary = summarize(log, simulated, wall, ideal, n)
    weights = log.w_first
    res = SimulationResult(scenario.to_dict(), solver.label, log.frame(), summary, weights,
                           wall, error)
    if error is not None:
        raise DivergenceError(f"{scenario.name} with {solver.label} diverged at {error}", res)
    return res


@dataclass(frozen=True)
class IllPosed:
    """What the loop records for a sample whose allocation problem could not be formed."""

    message: str
    status: str = "ill-posed"
    found: bool = False
    usable: bool = False
    iterations: int = 0
    objective: float = float("nan")


def _references(loop: ClosedLoop, load: np.ndarray, rot: np.ndarray, cmd,
                forces: np.ndarray) -> tuple[FilteredCommand, np.ndarray]:
    """The command generator C: filtered quad references and the raw (16) points."""
    lengths = loop.rest_length + loop.compliance * np.sqrt(np.einsum("ij,ij->i", forces, forces))
    gen = loop.generator
    if isinstance(gen, LoadFrameCommandGenerator):
        eta, eta_dot = load[3:6], load[9:12]
        q = world_rate_map(eta)
        omega = q @ eta_dot
        alpha = q @ cmd.v_attitude + world_rate_map_dot(eta, eta_dot) @ eta_dot
        # the heading frame turns at the world yaw rate omega_z (= psi' only when level)
        return gen.update(load[0:3], load[6:9], rot, omega[2], omega, cmd.v_position,
                          alpha[2], alpha, forces, lengths)
    gen.lengths[:] = lengths
    points = gen.references(load[0:3], rot, forces)  # (16)
    return gen.filter.update(points), points


def _initial_state(loop: ClosedLoop, solver: Allocator) -> tuple[np.ndarray, np.ndarray]:
    """Start on the reference: the load at its pose and velocity, each quad-rotor at its
    (16) point for the allocation of the first sample, moving with the load, tilted to give
    the thrust it needs; filters and controllers reset there. Returns ``(x, forces)``."""
    s = loop.scenario
    n = s.n
    ref = loop.trajectory(0.0)
    cmd = loop.load_controller.wrench(ref.position, ref.attitude, ref.velocity, ref.rate, ref)
    rot = rotation(ref.attitude)
    _, _, active = failure_masks(s, 0.0)
    problem = AllocationProblem(loop.tie_points, rot, cmd.force, cmd.torque,
                                s.allocation.sphere_height, s.allocation.sphere_radius,
                                s.rope_force_bound(), active, s.allocation.tie_break,
                                s.allocation.priority)
    result = solver.solve(problem)
    if not result.usable:  # found, or degraded when the scenario asks for a priority
        raise ScenarioError("scenario", s.name, "the first sample's wrench has no allocation "
                            f"({result.status}: {result.message})")
    forces = np.array(result.forces)
    lengths = loop.rope.length_for_tension(np.linalg.norm(forces, axis=1))
    omega = world_rate_map(ref.attitude) @ ref.rate
    gen = loop.generator
    if isinstance(gen, LoadFrameCommandGenerator):
        gen.reset(ref.attitude[2], forces, lengths)
        points = gen.points(ref.position, rot, ref.attitude[2], gen.filter.value)
        velocities = ref.velocity + cross_rows(omega, points - ref.position)
    else:
        gen.lengths[:] = lengths
        gen.reset(ref.position, rot, forces)
        points = gen.references(ref.position, rot, forces)
        velocities = ref.velocity + cross_rows(omega, points - ref.position)
        # start the filter in its steady state on this ramp (it lags 2 zeta / w behind), and
        # the quad-rotors on the filtered reference, so that nothing jumps at t = 0
        points = points - gen.filter.spec.lag * velocities
        gen.filter.reset(points, velocities)
    q = loop.quad_model
    accel = ref.acceleration + cross_rows(omega, cross_rows(omega, points - ref.position))
    thrust_vec = q.mass * (accel + q.gravity * E3) + forces
    attitudes, _ = thrust_attitude(thrust_vec, s.quad_control.yaw)
    rates = np.zeros((n, 3))
    loop.quad_controller.reset(points, attitudes, velocities, rates)
    x = np.concatenate([ref.position, ref.attitude, ref.velocity, ref.rate,
                        np.column_stack([points, attitudes, velocities, rates]).ravel()])
    return x, forces


def _violations(log: SimulationLog, scenario: Scenario) -> None:
    """Violations of (10)-(13) of the forces the loop used, for every sample at once (after
    the loop, so that measuring costs the time-step loop nothing)."""
    a = scenario.allocation
    v = batch_violations(scenario.load.tie_point_array(), rotation(log.load[:, 3:6]),
                         log.allocated, log.wrench, a.sphere_height, a.sphere_radius,
                         log.active, scenario.rope_force_bound())
    log.equality[:] = v["equality"]
    log.sphere[:] = v["sphere"]


def _record(log: SimulationLog, k: int, t: float, x: np.ndarray, ref, cmd, forces, applied,
            quad_ref, rope_point, loop: ClosedLoop, qcmd, result, active, alloc_time: float,
            control_time: float) -> None:
    n = log.n
    log.t[k] = t
    log.load[k] = x[:12]
    log.load_ref[k, :3] = ref.position
    log.load_ref[k, 3:] = ref.attitude
    log.wrench[k, :3] = cmd.force
    log.wrench[k, 3:] = cmd.torque
    log.quads[k] = x[12:].reshape(n, 12)
    log.quad_ref[k] = quad_ref
    log.rope_point[k] = rope_point
    log.allocated[k] = forces
    log.applied[k] = applied
    if active is not None:
        log.active[k] = active
    log.rotor[k] = np.sqrt(qcmd.rotor_speeds_sq)
    log.saturated[k] = qcmd.saturated.sum(axis=1)
    qc = loop.quad_controller
    log.w_norm[k, :, 0] = qc.adaptive_position.weight_norms()[0]
    log.w_norm[k, :, 1] = qc.adaptive_attitude.weight_norms()[0]
    log.w_first[k, 0] = qc.adaptive_position._W[0]
    log.w_first[k, 1] = qc.adaptive_attitude._W[0]
    log.status[k] = str(result.status)
    log.iterations[k] = result.iterations
    log.objective[k] = result.objective
    log.alloc_time[k] = alloc_time
    log.control_time[k] = control_time


__all__ = ["ClosedLoop", "failure_masks", "resolve_allocator", "simulate"]
