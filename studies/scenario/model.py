"""The scenario: every parameter of a simulation in one validated tree of frozen sections (the
physical ones, load, quad-rotors, ropes, trajectory and wind, in ``studies.scenario.physical``).

``Scenario.paper()`` is the Section 7 maneuver. Values the paper states carry ``why="paper
..."``; values it leaves open (NOTES section 6) carry the reason for the choice. ``squadlift
run --describe`` (and ``Scenario.describe()``) prints the table. Scenarios load from and save
to TOML with the same section names; an unknown key or an out-of-range value raises
``ScenarioError`` naming it (``rope.stiffness``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import tomllib
from collections.abc import Mapping
from typing import Any, Literal

import tomli_w

from ..errors import ScenarioError
from ..files import read_text_file, write_text
from .checks import check_run_size, check_tie_points
from .params import Section, param
from .physical import (
    BOX_INERTIA,
    PAPER_TIE_POINTS,
    LoadSection,
    QuadSection,
    RopeSection,
    TrajectorySection,
    WindSection,
)


@dataclasses.dataclass(frozen=True)
class AllocationSection(Section):
    SECTION = "allocation"
    sphere_height: float = param(4.0, why="paper: r_o = 4 m")
    sphere_radius: float = param(3.5, above=0.0, why="paper: r = 3.5 m")
    max_force: float | None = param(None, above=0.0,
                                    why="not given: ropes unbounded unless a study asks; "
                                        "overrides force_limit")
    force_limit: Literal["none", "thrust"] = param(
        "none", why="'thrust': each rope's bound follows from its quad-rotor's thrust margin, "
                    "(1 - thrust_reserve) max_thrust - m_q g (the quad must still lift itself)")
    force_lag: float = param(
        0.0, min=0.0, why="s; 0 = the paper: the ropes carry the allocation at once. > 0: "
                          "the forces used follow it through a first-order lag, so a "
                          "redistribution is not a step the quads cannot fly")
    thrust_reserve: float = param(0.3, min=0.0, max=0.95,
                                  why="fraction of max thrust kept for attitude control")
    tie_break: float | None = param(
        None, min=0.0,
        why="not in the paper: (14) is degenerate for the symmetric layout (any split between "
            "the diagonal pairs costs the same) and the answer slides until a rope goes slack; "
            "not given: 0.01 on ideal ropes (+0.005 sum |F|^2 picks the balanced split, "
            "raising (14) by ~4e-6 relative), 1.0 on elastic ones (an elastic rope near slack "
            "pulls 1 N per cm its quad-rotor strays: 0.01 left 4 of the 6-rope rectangle's "
            "ropes below 1 N and its intact run diverged in the gusts); 0 = the paper verbatim")
    lie_weight: float = param(
        0.0, min=0.0,
        why="not in the paper: the weight (1/N) of 1/2 sum |F_i across rope i's measured "
            "direction|^2 (AllocationProblem's lie term; the loop passes the directions from "
            "the tie points to the quad-rotors): an elastic rope's force is realised by its "
            "quad-rotor placing it, and 1 N turned across a 6 N pull is 3 m of flight at "
            "20 m where 1 N of size is 1 cm; 0 (off) by default: on the elastic rectangle "
            "it lifted sqp and lowered socp with the inscribed cone by a few runs of 18 each")
    priority: Literal["exact", "force-first"] = param(
        "exact", why="'exact' = the paper: a wrench the ropes cannot meet is infeasible and the "
                     "loop holds the last good forces; 'force-first': the closest wrench, force "
                     "before torque, every hard constraint kept (status degraded)")


@dataclasses.dataclass(frozen=True)
class LoadControlSection(Section):
    SECTION = "load_control"
    kp_position: float = param(
        1.0, above=0.0, why="not given: w_n = 1 rad/s, a quarter of the quads' 4 rad/s: with "
                            "elastic ropes the wrench is realised through the quads' motion, and "
                            "w_n = 2 diverged within 10 s at any stiffness (ideal ropes would take "
                            "more); gust error <= rho / (m k_p) = 0.67 m per axis")
    kd_position: float = param(2.0, above=0.0, why="not given: critically damped")
    kp_attitude: float = param(1.0, above=0.0, why="not given: w_n = 1 rad/s, as above")
    kd_attitude: float = param(2.0, above=0.0, why="not given: critically damped")


@dataclasses.dataclass(frozen=True)
class QuadControlSection(Section):
    SECTION = "quad_control"
    kp_position: float = param(16.0, above=0.0, why="paper: k_p_xi = 16")
    kd_position: float = param(4.0, above=0.0, why="paper: k_d_xi = 4")
    kp_attitude: float = param(120.0, above=0.0, why="paper: k_p_eta = 120")
    kd_attitude: float = param(12.0, above=0.0, why="paper: k_d_eta = 12")
    rope_feedforward: Literal["allocated", "measured"] = param(
        "allocated", why="(28) adds the rope force F_i to the thrust: 'allocated' is the "
                         "paper's F_i; 'measured' the tension the rope pulls with (a load "
                         "cell), the same for ideal ropes, less stable with stiff elastic ones")
    reference_frame: Literal["load", "world"] = param(
        "load", why="not given: filter the rope vectors of (16) in the load's frame and add "
                    "the load's rigid motion exactly (no lag on the helix); 'world' filters "
                    "the (16) points themselves (lags 2 zeta/w: 0.25 s)")
    tie_attitude: Literal["auto", "measured", "reference", "tilt"] = param(
        "auto", why="not given: the load attitude R of (16)'s tie points R p_i: 'measured' is "
                    "the paper's R(eta); 'reference' R(eta_r), the attitude the load "
                    "controller aims at: the quad-rotors fly the formation of that attitude "
                    "and the elastic ropes' stretch holds the load to it (elastic only); "
                    "'tilt' the aimed roll and pitch with the measured yaw (elastic only: "
                    "the formation rights the load's tilt but does not spring its yaw); "
                    "'auto' = 'tilt' on elastic ropes, 'measured' on ideal ones")
    slack_force: float = param(
        1.0, min=0.0, why="not given: (16)'s rope direction blends F_i with its previous "
                          "direction weighted by 1 N, so a rope near slack (whose force "
                          "direction means nothing) does not swing its quad 20 m across")
    reference_filter_frequency: float = param(
        8.0, above=0.0, why="not given: command filter on (16) at 8 rad/s, twice the position "
                            "loop's 4 rad/s")
    reference_filter_damping: float = param(1.0, above=0.0, why="not given: no overshoot")
    attitude_filter_frequency: float = param(
        25.0, above=0.0, why="not given: 25 rad/s, about twice the attitude loop's 11 rad/s")
    attitude_filter_damping: float = param(1.0, above=0.0, why="not given: no overshoot")
    yaw: float = param(0.0, why="not given: quad-rotors hold yaw 0")
    max_tilt: float = param(
        0.6, above=0.0, max=1.5,
        why="not given: 0.6 rad (34 deg) of thrust tilt; the failure response's envelope "
            "keeps every thrust vector within it (and within the rotors' total thrust)")
    max_tilt_rate: float = param(
        1.0, above=0.0,
        why="not given: rad/s at hover thrust; the envelope's bound on the roll/pitch "
            "command rate from a failure's detection on, times each vehicle's thrust over "
            "its weight (its torque authority): the 25 rad/s attitude filter turns a ramp of "
            "slope r into ~25 r rad/s^2 and the rotors give ~16 at hover (a command step "
            "saturates them); 2 and 3 rad/s for every vehicle let a survivor whose rope is "
            "near slack overshoot to 1 rad in the short cut of the tests, and 1 rad/s for "
            "every vehicle left the elastic rectangle's loaded survivors at the bound")
    max_position_error: float = param(
        0.4, above=0.0,
        why="not given: m; from a failure's detection on, the proportional term of (26) sees "
            "at most 0.4 m of horizontal error (k_p 0.4 = 6.4 m/s^2, about the envelope's "
            "horizontal room g tan 0.55 = 6.0) and the translation's adaptive element does not "
            "learn while the envelope clips: without this anti-windup, survivors on the "
            "6-rope rectangle fell into limit cycles 18-37 m wide and came 0.3-0.75 m apart")


@dataclasses.dataclass(frozen=True)
class AdaptiveSection(Section):
    """The SHL-NN adaptive element (37)-(38), one network per channel per quad-rotor."""

    SECTION = "adaptive"
    enabled: bool = param(True, why="paper: the SHL-NN adaptive element is on")
    hidden: int = param(8, min=1, why="not given: 8 hidden units per channel")
    alpha: float = param(1.0, above=0.0, why="not given: sigmoid slope 1 on inputs scaled to O(1)")
    gamma_w: float = param(2.0, min=0.0, why="paper: gamma_W = 2")
    gamma_v: float = param(2.0, min=0.0, why="paper: gamma_V = 2")
    kappa: float = param(4.0, min=0.0, why="paper: kappa = 4")
    initial_weight_scale: float = param(1.0, min=0.0,
                                        why="not given: V ~ N(0, 1/(n1+1)), W = 0 (zero output)")
    position_q: tuple[float, ...] = param(
        (64.0, 64.0, 256.0, 1.0, 1.0, 1.0), above=0.0,
        why="not given: Lyapunov Q of the translation channel (x, y, z errors, then rates); "
            "sets learning speed and the e-modification ceiling, see control.quad")
    attitude_q: tuple[float, ...] = param(
        (2400.0, 1.0), above=0.0, why="not given: Lyapunov Q (errors, rates) of the rotation "
                                     "channel, P_12 = 10 with k_p = 120")
    position_input_scales: tuple[float, ...] = param(
        (5.0, 5.0, 5.0, 2.0, 2.0, 2.0), above=0.0,
        why="not given: inputs (pseudo-control, velocity) over 5 m/s^2 and 2 m/s")
    attitude_input_scales: tuple[float, ...] = param(
        (20.0, 20.0, 20.0, 1.0, 1.0, 1.0), above=0.0,
        why="not given: inputs (pseudo-control, rates) over 20 rad/s^2 and 1 rad/s")


@dataclasses.dataclass(frozen=True)
class ModelSection(Section):
    """The controllers' model as a ratio of the plant's value (1 = exact model)."""

    SECTION = "model"
    load_mass: float = param(1.0, above=0.0, why="exact model unless a study asks (mismatch)")
    load_inertia: float = param(1.0, above=0.0, why="exact model unless a study asks")
    quad_mass: float = param(1.0, above=0.0, why="exact model unless a study asks")
    quad_inertia: float = param(1.0, above=0.0, why="exact model unless a study asks")


@dataclasses.dataclass(frozen=True)
class SimulationSection(Section):
    SECTION = "simulation"
    duration: float = param(2 * math.pi / 0.1, above=0.0,
                            why="not given: one helix turn, 2 pi / Omega = 62.8 s")
    dt: float = param(0.02, above=0.0, max=0.1,
                      why="not given: 50 Hz control, ZOH lag 0.01 s vs 11 rad/s attitude loop")
    substeps: int = param(1, min=1, why="not given: one RK4 step per sample (h w = 0.2 for "
                                         "the 11 rad/s attitude loop); raise for stiff ropes")
    seed: int = param(0, min=0, why="deterministic: seeds the NN initial weights")
    divergence_limit: float = param(100.0, above=0.0,
                                    why="a load error above 100 m means the loop diverged")


@dataclasses.dataclass(frozen=True)
class FailureResponseSection(Section):
    """How the loop responds to an agent failure; ``strategy = "none"`` is the loop without
    any of it (``allocation.priority`` as set, references that jump, the 60-degree safety
    clamp only). With ``"flyable"`` each part below is on unless switched off (for
    ablations). Rate-aware allocation is an allocator option (``"sqp:max_turn=0.05"``)."""

    SECTION = "failure_response"
    strategy: Literal["none", "flyable"] = param(
        "flyable", why="'flyable': the survivors can fly a redistribution (the parts below); "
                       "'none': the paper's loop, in which every allocator loses a carrier")
    prioritised: bool = param(
        True, why="the allocation answers the closest wrench, force before torque (status "
                  "degraded), when the exact one is out of reach (allocation.priority = "
                  "'force-first'; a feasible program's answer is unchanged)")
    envelope: bool = param(
        True, why="the tilt-bounded quad loop: each thrust vector within quad_control.max_tilt "
                  "of vertical and the rotors' total thrust, vertical before horizontal")
    transition: bool = param(
        True, why="after detection each survivor's reference moves to its new anchor on a "
                  "minimum-jerk path sized by its acceleration budget (no jump)")
    transition_budget: float = param(
        0.5, above=0.0, max=1.0,
        why="not given: the transition may use half of a survivor's horizontal acceleration "
            "room inside the envelope (the rest is the position loop's)")
    transition_min_duration: float = param(
        0.2, min=0.0,
        why="s; not given: 0.2 s, so that the acceleration budget sets a survivor's "
            "duration (a cut's centimetres of stretch on elastic ropes take 0.2-0.4 s); a "
            "1 s floor held them for a second: the elastic paper layout recovered 6 of 30 "
            "runs over seeds 0-2 with it and 9 of 30 without, median peak 2.79 -> 2.42 m")
    min_budget: float = param(
        0.5, above=0.0, why="m/s^2; not given: the budget of a survivor whose rope uses up "
                            "its envelope, so that its transition still ends (in ~8 s for 5 m)")

    tilt_margin: float = param(
        0.05, min=0.0, why="rad; not given: the envelope commands max_tilt - 0.05, room for the "
                           "attitude loop's overshoot (~10 %) so the vehicle stays within max_tilt")
    swing_speed: float = param(
        5.0, above=0.0,
        why="m/s; not given: after detection a survivor's anchor that moves faster (0.1 m per "
            "50 Hz sample; the paper's helix moves the anchors at about 1 m/s) starts a new "
            "transition: a slack rope taut again in another direction steps it 20 m")
    anchor_speed: float = param(
        1.0, above=0.0,
        why="m/s; not given: after detection no rope direction moves its anchor faster (the "
            "helix itself moves them at ~1 m/s); a near-slack survivor's direction follows "
            "the solver's small force and wandered at up to 4.7 m/s, faster than a vehicle "
            "at its envelope follows (6-37 m tracking errors on the 6-rope rectangle)")
    park: bool = param(
        True, why="after detection a failed agent's reference moves park_distance further out "
                  "along its rope's last direction: a carrier whose rope was cut leaves the "
                  "space the survivors' ropes sweep instead of hovering where they swing")
    park_distance: float = param(
        8.0, above=0.0,
        why="m; not given: 8 m beyond the rope length keeps the parked vehicle >= 3.5 m from "
            "every survivor on the paper's 20 m ropes (its tie points are <= 4.5 m apart)")
    dead_weight: bool = param(
        True, why="after detection the measured pull of a failed carrier still tied to the "
                  "load (motor loss on elastic ropes: it hangs from the load) is subtracted "
                  "from the wrench the survivors allocate, force and torque at its tie point")
    release: bool = param(
        False, why="at a motor loss's detection the failed carrier's rope is released at its "
                   "tie point (a release hook): it falls clear instead of hanging from the "
                   "load. Off by default: a motor loss keeps the carrier tied (the paper's "
                   "vehicles have no hook), and on elastic ropes its rope then catches it "
                   "below the load at ~27 m/s (hundreds of N)")
    carrier: bool = param(
        True, why="after detection the allocation keeps each survivor's rope force inside its "
                  "carrier cone: the static tilt atan(|F_h| / (m_q g + F_z)) that holds it "
                  "within carrier_tilt (allocation's carrier_tilt; a force no vehicle holds "
                  "upright inside the envelope is never asked)")
    carrier_tilt: float = param(
        0.45, above=0.0, max=1.5,
        why="rad; not given: the envelope's commanded tilt (max_tilt - tilt_margin = 0.55) "
            "less 0.1 rad for the survivor's own acceleration (the transition, the position "
            "loop)")
    realise: bool = param(
        True, why="elastic ropes: after detection (16)'s stretch is for the tensions that best "
                  "realise the asked wrench along the ropes' MEASURED directions "
                  "(control.tension), not the allocation's sizes: a survivor metres off its "
                  "direction turns its rope's force, and the sizes make up for it while it "
                  "flies there (no effect on ideal ropes, whose load gets the allocation)")
    realise_weight: float = param(
        0.1, above=0.0, why="not given: mu of control.tension, the pull of the sizes toward "
                            "the allocation's, against the wrench's squared residual (N^2)")
    steady: bool = param(
        True, why="elastic ropes: after detection (16)'s rope directions blend with their "
                  "previous ones weighted by steady_force instead of quad_control.slack_force "
                  "(the load-frame command generator): a low-pass on each direction, so that "
                  "the sizes, through the stretch (1 cm per N), carry the allocation's "
                  "changes and a survivor does not fly metres after each turn of its rope "
                  "(1 N across a 6 N pull is 3 m at 20 m)")
    steady_force: float = param(
        30.0, above=0.0,
        why="N; not given: below it the weight grows as s (s/|F_i|)^2, so the directions "
            "follow in about 0.3 s at 12 N and seconds at 6 N; on the 6-rope elastic "
            "rectangle 30 N from the start recovered 63 of 72 cuts against 50 with 1 N, and "
            "10 N 47 (at a fixed 1.15 m threshold); from the start it also lagged the intact "
            "maneuver's gusts, so it waits for the detection")
    follow: bool = param(
        True, why="elastic ropes: after detection each survivor's allocated force stays within "
                  "follow_angle of the direction its rope lies along now, from its tie point "
                  "to its quad-rotor (AllocationProblem.lie_angle: a hard cone in sqp, socp "
                  "and qp and their prioritised wrench; pinv keeps no cone), so the answer is "
                  "one the ropes give after a few samples of flight. Without it a near-slack "
                  "survivor's allocated direction wandered 40-110 degrees from its rope (the "
                  "paper layout, rope 1 cut), that rope pulled nothing it was allocated, and "
                  "the load's wrench went unrealised for seconds")
    follow_angle: float = param(
        0.1, above=0.0, max=1.5,
        why="rad; not given: 0.1 rad is 2 m of flight across a 20 m rope, which a survivor "
            "covers in about a second inside its envelope; on the elastic paper layout "
            "(failure_ablation_elastic.toml) 0.05-0.2 rad recovered 6 of 6 runs, 0.3 rad 3")
    trim: bool = param(
        False, why="elastic ropes: after detection each survivor's rope length of (16) is "
                   "trimmed by the integral of its tension error (allocated minus measured "
                   "size, in metres of stretch), so that a carrier flying off its reference "
                   "along its rope still pulls what it was asked. Off by default: with "
                   "follow it lowers the elastic paper layout's peaks a little (median 0.62 "
                   "-> 0.58 m, 6 of 6 either way) and raises the elastic rectangle's (max "
                   "0.95 -> 1.01 m, 72 of 72 either way); without follow it recovered 14 "
                   "of 30 paper runs against 9 but raised the rectangle's peaks too")
    trim_time: float = param(
        1.0, above=0.0,
        why="s; not given: the trim's integral time (1 m of stretch error trimmed in 1 s); "
            "on the elastic paper layout 0.75-1 s recovered 7-8 of 12 runs, 0.5 s 0 and "
            "2 s 2")
    trim_limit: float = param(
        0.5, above=0.0, why="m; not given: the most a rope length is trimmed (50 N of "
                            "stretch at 100 N/m)")
    hang: bool = param(
        False, why="after detection the load's roll and pitch are free to hang (only damped), "
                  "its position and yaw tracked. Off by default: with the paper layout and "
                  "a 0.1 s delay the free load tilted until a tie point entered the sphere")

    @property
    def flyable(self) -> bool:
        return self.strategy == "flyable"

    def uses(self, part: str) -> bool:
        """Whether the part (``"envelope"``, ``"transition"``, ...) is on."""
        return self.flyable and bool(getattr(self, part))


@dataclasses.dataclass(frozen=True)
class FailureEvent(Section):
    SECTION = "failures"
    agent: int = param(0, min=0, why="index of the quad-rotor / rope that fails")
    time: float = param(30.0, min=0.0, why="s")
    kind: Literal["rope_cut", "motor_loss"] = param("rope_cut", why="what fails")
    detection_delay: float = param(0.0, min=0.0,
                                   why="s until the allocator stops counting on the agent")


@dataclasses.dataclass(frozen=True)
class Scenario(Section):
    """The whole parameter tree; see the module docstring."""

    SECTION = ""
    name: str = param("paper", why="a label for tables and figures")
    load: LoadSection = param(default_factory=LoadSection)
    quad: QuadSection = param(default_factory=QuadSection)
    rope: RopeSection = param(default_factory=RopeSection)
    allocation: AllocationSection = param(default_factory=AllocationSection)
    trajectory: TrajectorySection = param(default_factory=TrajectorySection)
    wind: WindSection = param(default_factory=WindSection)
    load_control: LoadControlSection = param(default_factory=LoadControlSection)
    quad_control: QuadControlSection = param(default_factory=QuadControlSection)
    adaptive: AdaptiveSection = param(default_factory=AdaptiveSection)
    model: ModelSection = param(default_factory=ModelSection)
    simulation: SimulationSection = param(default_factory=SimulationSection)
    failure_response: FailureResponseSection = param(default_factory=FailureResponseSection)
    failures: tuple[FailureEvent, ...] = param((), why="none in the paper")

    def validate(self) -> None:
        n = self.n
        for i, event in enumerate(self.failures):
            if event.agent >= n:
                raise ScenarioError(f"failures[{i}].agent", event.agent,
                                    f"there are only {n} agents (0..{n - 1})")
        if self.simulation.duration < self.simulation.dt:
            raise ScenarioError("simulation.duration", self.simulation.duration,
                                f"is shorter than one sample (dt = {self.simulation.dt})")
        tie = self.quad_control.tie_attitude
        if tie in ("reference", "tilt") and self.rope.model == "ideal":
            raise ScenarioError("quad_control.tie_attitude", tie,
                                "needs elastic ropes: an ideal rope keeps its quad-rotor l_i "
                                "from the tie point where the load actually is ('measured')")
        check_run_size(self)
        check_tie_points(self)

    def tie_break_weight(self) -> float:
        """``allocation.tie_break``, or when not given 0.01 on ideal ropes and 1.0 on
        elastic ones."""
        given = self.allocation.tie_break
        if given is not None:
            return given
        return 1.0 if self.rope.model == "elastic" else 0.01

    def tie_attitude(self) -> str:
        """``quad_control.tie_attitude`` with ``"auto"`` resolved by the rope model:
        ``"tilt"`` on elastic ropes, ``"measured"`` on ideal ones."""
        choice = self.quad_control.tie_attitude
        if choice == "auto":
            return "tilt" if self.rope.model == "elastic" else "measured"
        return choice

    def formation_attitude(self) -> bool:
        """Whether (16) places the tie points at (part of) the load's reference attitude
        (``tie_attitude()`` is ``"reference"`` or ``"tilt"``)."""
        return self.tie_attitude() != "measured"

    @property
    def n(self) -> int:
        """Number of quad-rotors (one per tie point)."""
        return int(self.load.tie_point_array().shape[0])

    def allocation_priority(self) -> str:
        """What the allocation answers when the exact wrench is out of reach:
        ``"force-first"`` under the failure response's ``prioritised`` part, else
        ``allocation.priority``."""
        if self.failure_response.uses("prioritised"):
            return "force-first"
        return self.allocation.priority

    def rope_force_bound(self) -> float | None:
        """The bound on every ``|F_i|`` (N) the allocation uses, or ``None``: ``max_force``
        when given, else ``(1 - thrust_reserve) 4 B_o w_max^2 - m_q g`` with
        ``force_limit = "thrust"``."""
        a = self.allocation
        if a.max_force is not None or a.force_limit == "none":
            return a.max_force
        q = self.quad
        max_thrust = 4.0 * q.thrust_factor * q.max_rotor_speed**2
        bound = (1.0 - a.thrust_reserve) * max_thrust - q.mass * 9.81
        if bound <= 0:
            raise ScenarioError("allocation.thrust_reserve", a.thrust_reserve,
                                f"leaves no thrust for a rope ({bound:.3g} N)")
        return bound

    # -- constructors -----------------------------------------------------------------------
    @classmethod
    def paper(cls) -> Scenario:
        """The paper's Section 7 maneuver (one helix turn, gusts, ideal ropes)."""
        return cls()

    @classmethod
    def from_toml(cls, source: str | os.PathLike[str]) -> Scenario:
        """Load a TOML file (a path) or TOML text; missing keys keep the paper's values."""
        text = _read_source(source)
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError("scenario", str(source), f"is not valid TOML: {exc}") from exc
        return cls.from_dict(data, "")

    def to_toml(self) -> str:
        return tomli_w.dumps(self.to_dict())

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the scenario as TOML, atomically."""
        write_text(path, self.to_toml())

    def with_values(self, values: Mapping[str, Any]) -> Scenario:
        """A copy with dotted fields replaced, e.g. ``{"rope.stiffness": 50}``; validated."""
        data = self.to_dict()
        for dotted, value in values.items():
            node = data
            parts = dotted.split(".")
            for part in parts[:-1]:
                if part not in node or not isinstance(node[part], dict):
                    known = [k for k, v in node.items() if isinstance(v, dict)]
                    raise ScenarioError(dotted, value,
                                        f"unknown section {part!r}; known: {', '.join(known)}")
                node = node[part]
            node[parts[-1]] = list(value) if isinstance(value, tuple) else value
        return type(self).from_dict(data, "")

    def fingerprint(self) -> str:
        """A stable hash of every value (for run ids)."""
        blob = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()


def _read_source(source: str | os.PathLike[str]) -> str:
    if isinstance(source, os.PathLike) or (isinstance(source, str) and "\n" not in source
                                           and source.endswith(".toml")):
        return read_text_file(source, "scenario")
    return str(source)


# the sections of the tree, the physical ones re-exported from ``studies.scenario.physical``
__all__ = ["BOX_INERTIA", "PAPER_TIE_POINTS", "AdaptiveSection", "AllocationSection",
           "FailureEvent", "FailureResponseSection", "LoadControlSection", "LoadSection",
           "ModelSection", "QuadControlSection", "QuadSection", "RopeSection", "Scenario",
           "SimulationSection", "TrajectorySection", "WindSection"]
