"""The failure study: an agent fails mid-maneuver and the survivors must carry the load.

    result = run_failure_study("examples/failure.toml", "results/failure", jobs=2)
    result.table          # one row per run (FAILURE_COLUMNS); also out/failure.csv

The spec (``FailureSpec``, TOML or Python) crosses allocators x failed agents x failure
times x detection delays x kinds x rope models x force limits; each combination is one
closed-loop run of the base scenario with one ``FailureEvent`` per failed agent
(``studies.loop.closed_loop`` injects it: from the failure time the plant cuts the rope or stops the
motors; from time + delay the allocator counts only on the survivors). The TOML keys::

    name = "failure"                     # a label (default: the file's stem)
    scenario = "paper.toml"              # the base: a file (relative to the spec) or a table
    allocators = ["sqp", "qp:backend=daqp"]
    agents = [0]                         # failed agents, from 0 (rope i + 1); a list inside
                                         # the list fails several at once: [[0, 2]]
    times = [30.0]                       # s, < simulation.duration
    delays = [0.0, 0.1]                  # s, detection delays
    kinds = ["rope_cut"]                 # and/or "motor_loss"
    ropes = ["ideal", {model = "elastic", stiffness = 100.0}]   # "elastic" keeps the base's
    force_limits = ["none", "thrust", {thrust_reserve = 0.2}, 25.0]  # 25.0: max_force in N
    responses = ["none", "flyable", {transition = false}]   # failure_response settings;
                                         # "base" (default) keeps the base scenario's
    [overrides]                          # dotted scenario fields for every run
    simulation.duration = 45.0
    [recovery]                           # how recovery is measured (RecoverySettings)
    factor = 2.0
    floor = 0.5                          # m; default: the gust bound, at least 0.1 m
    hold = 1.0

Metrics (``failure_metrics``, on the time series; ``t_f`` the failure time, ``t_d = t_f +
delay`` the detection): the load position error's peak and RMS for ``t >= t_f``, the
attitude error's peak, the RECOVERY TIME (below), the survivors' peak applied tension
``T_i`` and allocated force ``F_i``, the closest approach of two survivors and of any two
quad-rotors, the infeasible / failed / ill-posed allocation samples after the failure, when
the allocation first did not find forces and when a tie point first entered the sphere
(``ill-posed``), and what shows WHY a run is lost: the survivors' worst tracking error of
their references, tilt (rad from upright; above pi/2 a quad-rotor has flipped) and rotor
saturation samples. Two checks of the redistribution: the largest force allocated to a
failed agent after detection (exactly 0) and the largest violation of (10) among samples
whose allocation was found after detection.

Outcome: ``recovered`` when the load recovers (below), the run completes, every survivor's
tilt stays within ``quad_control.max_tilt`` and no two quad-rotors come closer than
``MIN_SEPARATION`` (1 m); ``load only`` when the load recovers but the carriers do not fly
it (a survivor tilted past its envelope or two came too close: with IDEAL ropes the load
receives the allocated forces whatever the quad-rotors do, so the load can look fine while
its carriers tumble); ``not recovered``; ``diverged`` (the loop left the
model's domain: ``DivergenceError``); ``error`` (the run raised).

Recovery: the threshold is ``max(factor * e_pre, floor)`` with ``e_pre`` the largest load
position error before ``t_f``, and by default (``floor`` unset) ``floor = max(0.1 m,
gust_error_bound(scenario))``: the most the scenario's gusts can move the INTACT load. With
ideal ropes, an exact model and an exact allocation, the load's error obeys ``e'' + k_d e' +
k_p e = -f_gust / m`` per axis, so ``|e_j| <= max|f_j| / m * ||g||_1`` with ``g`` that
loop's impulse response (``||g||_1 = 1 / k_p`` when it is not underdamped: ``g >= 0``); in
the paper's maneuver (2 N pulses, m = 3 kg, k_p = 1) that is 0.67 m per axis, 1.15 m as a
norm. An error above the threshold is therefore more than the intact loop can show: the
failure's doing. ``e_pre`` covers other disturbances (0.50 m before 30 s in the paper: twice
it is 1.0 m). The recovery time is the time from ``t_f`` to the first sample after the LAST
one above the threshold (0 when the error never crossed it); NaN (not recovered) when the
run diverged, or the error stayed below the threshold for less than ``hold`` seconds at the
end of the run (nothing shows it stays there).

The output folder: ``manifest.json``, ``failure.csv`` (one tidy row per run),
``runs/<run_id>/`` (the run's files from ``studies.batch.worker.execute_run``: timeseries,
summary, scenario, the completion marker, and ``failure.json``: these metrics and the
settings they were computed with), ``figures/`` (``studies.plots.failure``). Runs are
resumable exactly as sweep runs are (same run ids, markers, executors: serial, local
processes or dask); metrics whose settings changed are recomputed from the saved time
series without simulating again.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..batch.executors import make_executor
from ..batch.runner import Batch, announce, check_size, run_batch
from ..batch.spec import (
    RunTask,
    base_scenario,
    check_allocators,
    check_folder_name,
    metric_names,
    read_spec,
    run_id,
)
from ..batch.store import FolderStore
from ..batch.worker import execute_run, failure_row
from ..errors import ScenarioError
from ..files import write_json
from ..scenario.model import FailureEvent, Scenario
from .survivability_map import agents_label, check_failure_sets

TOP_LEVEL = ("name", "description", "scenario", "allocators", "agents", "times", "delays",
             "kinds", "ropes", "force_limits", "responses", "overrides", "recovery")
KINDS = ("rope_cut", "motor_loss")
CSV = "failure.csv"
METRICS_FILE = "failure.json"
FOUND = ("optimal", "inaccurate")

IDENTITY_COLUMNS = ("run_id", "allocator", "allocator_label", "agents", "ropes",
                    "failure_time", "detection_delay", "kind", "rope_model", "rope_stiffness",
                    "force_limit", "force_bound", "response")
METRIC_COLUMNS = (
    "outcome", "recovered", "survivors_upright", "survivors_in_envelope", "completed",
    "recovery_time", "recovery_threshold",
    "pre_failure_pos_max", "pos_err_peak", "pos_err_rms", "att_err_peak", "survivor_tension_peak",
    "survivor_allocated_peak", "separation_min", "separation_min_all", "alloc_infeasible",
    "alloc_failed", "alloc_ill_posed", "first_unallocated", "first_ill_posed",
    "survivor_track_max", "survivor_tilt_max", "survivor_saturated",
    "failed_force_after_detection", "equality_after_detection", "diverged", "diverged_at",
    "simulated_time")
FAILURE_COLUMNS = (*IDENTITY_COLUMNS, "status", "error", *METRIC_COLUMNS)
"""``failure.csv``'s columns, in order. Identity: ``agents`` (from 0, as
``Scenario.failures``) and ``ropes`` (from 1, as the ``F{i}`` columns) of the failed set,
``failure_time`` and ``detection_delay`` (s), ``kind``, ``rope_model`` and
``rope_stiffness`` (N/m, NaN for ideal ropes), ``force_limit`` (``none`` / ``thrust`` /
``max_force``) and ``force_bound`` (N, NaN when unbounded). Then the sweep status (``ok``,
``diverged``, ``error``) and message, and the metrics of the module docstring: ``outcome``
(``recovered``, ``load only``, ``not recovered``, ``diverged``, ``error``), ``recovered``
(the load's criterion alone), ``survivors_upright`` (no survivor tilted past pi/2 after the
failure), ``survivors_in_envelope`` (none past ``max_tilt``), ``completed`` (the run reached
its duration); ``response`` labels the failure response (``responses`` of the spec);
times after the failure in s
(``recovery_time``, ``first_unallocated``, ``first_ill_posed``; ``diverged_at`` and
``simulated_time`` are absolute); lengths in m; forces in N; angles in rad; counts of
samples."""


# -- the spec ------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class RopeChoice:
    """One rope model of the study: ``ideal``, or ``elastic`` with an optional
    ``stiffness`` (N/m) and ``damping`` (N s/m) (``None``: the base scenario's)."""

    model: str = "ideal"
    stiffness: float | None = None
    damping: float | None = None

    def values(self) -> dict[str, Any]:
        """The dotted scenario fields it sets."""
        out: dict[str, Any] = {"rope.model": self.model}
        if self.stiffness is not None:
            out["rope.stiffness"] = self.stiffness
        if self.damping is not None:
            out["rope.damping"] = self.damping
        return out

    def to_plain(self) -> Any:
        if self.stiffness is None and self.damping is None:
            return self.model
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}


@dataclasses.dataclass(frozen=True)
class LimitChoice:
    """One force-limit setting: ``none`` (unbounded), ``thrust`` (the thrust margin, with
    ``value`` the ``thrust_reserve`` or ``None`` for the base's), or ``max_force`` (``value``
    N on every rope)."""

    kind: str = "none"
    value: float | None = None

    def values(self) -> dict[str, Any]:
        """The dotted scenario fields it sets (``max_force`` cleared unless it is the one)."""
        if self.kind == "none":
            return {"allocation.force_limit": "none", "allocation.max_force": None}
        if self.kind == "thrust":
            out: dict[str, Any] = {"allocation.force_limit": "thrust",
                                   "allocation.max_force": None}
            if self.value is not None:
                out["allocation.thrust_reserve"] = self.value
            return out
        return {"allocation.force_limit": "none", "allocation.max_force": self.value}

    def to_plain(self) -> Any:
        if self.kind == "max_force":
            return self.value
        if self.kind == "thrust" and self.value is not None:
            return {"thrust_reserve": self.value}
        return self.kind


@dataclasses.dataclass(frozen=True)
class ResponseChoice:
    """One failure response of the study: ``"base"`` (the base scenario's), ``"none"``,
    ``"flyable"``, or a table of ``failure_response`` fields (``{envelope = false}``: the
    flyable response without its envelope, for ablations). ``label`` names it in the table."""

    fields: tuple[tuple[str, Any], ...] = ()
    label: str = "base"

    def values(self) -> dict[str, Any]:
        """The dotted scenario fields it sets."""
        return {f"failure_response.{k}": v for k, v in self.fields}

    def to_plain(self) -> Any:
        if not self.fields:
            return "base"
        if len(self.fields) == 1 and self.fields[0][0] == "strategy":
            return self.fields[0][1]
        return dict(self.fields)


@dataclasses.dataclass(frozen=True)
class RecoverySettings:
    """How recovery is measured (module docstring): threshold ``max(factor * e_pre,
    floor)``, held for at least ``hold`` s at the end of the run. ``floor`` (m) ``None``:
    ``max(MIN_FLOOR, gust_error_bound(scenario))`` (``floor_for``)."""

    factor: float = 2.0
    floor: float | None = None
    hold: float = 1.0

    def __post_init__(self) -> None:
        for name in ("factor", "floor", "hold"):
            value = getattr(self, name)
            if name == "floor" and value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not math.isfinite(value) or value < 0.0:
                raise ScenarioError(f"recovery.{name}", value, "must be a number >= 0")
            object.__setattr__(self, name, float(value))
        if self.factor == 0.0 and self.floor == 0.0:
            raise ScenarioError("recovery.floor", self.floor,
                                "and recovery.factor cannot both be 0 (no threshold)")

    def floor_for(self, scenario: Scenario | None) -> float:
        """The floor in m: ``floor``, or the scenario's gust bound (at least ``MIN_FLOOR``;
        ``MIN_FLOOR`` without a scenario)."""
        if self.floor is not None:
            return self.floor
        return max(MIN_FLOOR, gust_error_bound(scenario) if scenario is not None else 0.0)


MIN_SEPARATION = 1.0
"""m: two quad-rotors closer than this have collided, whatever the load does."""
DEFAULT_MAX_TILT = 0.6
"""rad: the tilt bound a run's outcome is judged by without its scenario."""

MIN_FLOOR = 0.1
"""m: the smallest default recovery floor (a scenario without gusts)."""


def gust_error_bound(scenario: Scenario) -> float:
    """The most the scenario's gusts can move the intact load (m, Euclidean norm): per axis
    ``max|f_j| / m * ||g||_1``, ``g`` the impulse response of ``1 / (s^2 + k_d s + k_p)``
    (module docstring); 0 without gusts on the load. Valid for ideal ropes, an exact model
    and exact allocations; for elastic ropes an indication."""
    wind = scenario.wind
    if not (wind.enabled and wind.on_load):
        return 0.0
    kp, kd = scenario.load_control.kp_position, scenario.load_control.kd_position
    if kd * kd >= 4.0 * kp:
        gain = 1.0 / kp  # a non-negative impulse response: its integral, the static gain
    else:
        sigma, omega = kd / 2.0, math.sqrt(kp - kd * kd / 4.0)
        t = np.linspace(0.0, 40.0 / sigma, 400_001)
        g = np.abs(np.exp(-sigma * t) * np.sin(omega * t)) / omega
        gain = float(np.sum((g[1:] + g[:-1]) * 0.5 * np.diff(t)))
    per_axis = np.abs(np.asarray(wind.amplitude, dtype=float)) / scenario.load.mass * gain
    return float(np.linalg.norm(per_axis))


@dataclasses.dataclass(frozen=True)
class FailureSpec:
    """A failure study (see the module docstring); validated on construction, every run's
    scenario built and checked by ``runs()`` before anything runs."""

    base: Scenario = dataclasses.field(default_factory=Scenario.paper)
    allocators: tuple[str, ...] = ("sqp",)
    agents: tuple[Any, ...] = (0,)
    times: tuple[float, ...] = (30.0,)
    delays: tuple[float, ...] = (0.0,)
    kinds: tuple[str, ...] = ("rope_cut",)
    ropes: tuple[Any, ...] = ("ideal",)
    force_limits: tuple[Any, ...] = ("none",)
    responses: tuple[Any, ...] = ("base",)
    overrides: Any = ()
    recovery: RecoverySettings = dataclasses.field(default_factory=RecoverySettings)
    name: str = "failure"
    description: str = ""
    source: dict[str, Any] = dataclasses.field(default_factory=dict, compare=False)
    """The TOML table as read (for the manifest); empty when built in Python."""

    def __post_init__(self) -> None:
        put = object.__setattr__
        if not isinstance(self.base, Scenario):
            raise ScenarioError("scenario", type(self.base).__name__, "must be a Scenario")
        check_folder_name("name", self.name)
        if not isinstance(self.description, str):
            raise ScenarioError("description", self.description, "must be a string")
        if not isinstance(self.recovery, RecoverySettings):
            raise ScenarioError("recovery", self.recovery, "must be a RecoverySettings")
        put(self, "allocators", check_allocators(self.allocators))
        put(self, "overrides", _pairs("overrides", self.overrides))
        base = _with(self.base, dict(self.overrides), "overrides")
        for field, _ in self.overrides:
            if field == "failures" or field.startswith("failures."):
                raise ScenarioError(f"overrides.{field}", field,
                                    "failures are the study's: use agents, times, delays, kinds")
        put(self, "agents", check_failure_sets(self.agents, base.n, "agents"))
        duration = base.simulation.duration
        put(self, "times", _numbers("times", self.times, low=0.0, below=duration,
                                    why=f"before the end of the run (simulation.duration = "
                                        f"{duration:g} s)"))
        put(self, "delays", _numbers("delays", self.delays, low=0.0))
        put(self, "kinds", _choices("kinds", self.kinds, KINDS))
        put(self, "ropes", _list("ropes", self.ropes, _rope_choice))
        put(self, "force_limits", _list("force_limits", self.force_limits, _limit_choice))
        put(self, "responses", _list("responses", self.responses, _response_choice))
        for i, response in enumerate(self.responses):
            _check_values(f"responses[{i}]", base, response.values())
        for i, rope in enumerate(self.ropes):
            _check_values(f"ropes[{i}]", base, rope.values())
        for i, limit in enumerate(self.force_limits):
            scenario = _check_values(f"force_limits[{i}]", base, limit.values())
            try:
                scenario.rope_force_bound()
            except ScenarioError as exc:
                raise ScenarioError(f"force_limits[{i}]", limit.to_plain(), exc.reason) from exc

    # -- constructors -----------------------------------------------------------------------
    @classmethod
    def from_toml(cls, source: str | os.PathLike[str]) -> FailureSpec:
        """A spec file (a scenario path in it is relative to the file) or TOML text."""
        data, folder, stem = read_spec(source, "failure")
        return cls.from_dict(data, folder, stem)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], folder: str | os.PathLike[str] = ".",
                  default_name: str = "failure") -> FailureSpec:
        """From a parsed TOML table; a scenario path is relative to ``folder``."""
        if not isinstance(data, Mapping):
            raise ScenarioError("spec", data, "must be a table")
        unknown = [key for key in data if key not in TOP_LEVEL]
        if unknown:
            raise ScenarioError(unknown[0], data[unknown[0]],
                                f"unknown key; known keys: {', '.join(TOP_LEVEL)}")
        kwargs: dict[str, Any] = {"base": base_scenario(data.get("scenario"), Path(folder)),
                                  "source": dict(data), "name": data.get("name", default_name)}
        if "description" in data:
            kwargs["description"] = data["description"]
        for key in ("allocators", "agents", "times", "delays", "kinds", "ropes",
                    "force_limits", "responses"):
            if key in data:
                if not isinstance(data[key], list):
                    raise ScenarioError(key, data[key], "must be a list")
                kwargs[key] = tuple(data[key])
        if "overrides" in data:
            if not isinstance(data["overrides"], Mapping):
                raise ScenarioError("overrides", data["overrides"], "must be a table")
            kwargs["overrides"] = data["overrides"]
        if "recovery" in data:
            table = data["recovery"]
            if not isinstance(table, Mapping):
                raise ScenarioError("recovery", table, "must be a table")
            names = [f.name for f in dataclasses.fields(RecoverySettings)]
            for key in table:
                if key not in names:
                    raise ScenarioError(f"recovery.{key}", table[key],
                                        f"unknown key; known keys: {', '.join(names)}")
            kwargs["recovery"] = RecoverySettings(**table)
        return cls(**kwargs)

    # -- the runs ---------------------------------------------------------------------------
    def count(self) -> int:
        """How many runs ``runs()`` makes, without building them."""
        return math.prod(len(v) for v in (self.agents, self.times, self.delays, self.kinds,
                                          self.ropes, self.force_limits, self.allocators))

    def runs(self, version: str | None = None) -> list[RunTask]:
        """Every run, in order: allocator innermost, then force limit, rope model, kind,
        delay, time, failed agents (so each condition's allocators are adjacent)."""
        base = _with(self.base, dict(self.overrides), "overrides")
        labels = [_label(spec) for spec in self.allocators]
        tasks: list[RunTask] = []
        seed = base.simulation.seed
        combos = itertools.product(self.agents, self.times, self.delays, self.kinds,
                                   self.ropes, self.force_limits, self.responses)
        for agents, t, delay, kind, rope, limit, response in combos:
            events = [{"agent": a, "time": t, "kind": kind, "detection_delay": delay}
                      for a in agents]
            values = {**rope.values(), **limit.values(), **response.values(),
                      "failures": events}
            try:
                scenario = base.with_values(values)
            except ScenarioError as exc:  # pragma: no cover - ruled out by the checks
                raise ScenarioError(exc.field, exc.value, f"{exc.reason} (in the run with "
                                    f"{values})") from exc
            bound = scenario.rope_force_bound()
            params = (("agents", agents_label(agents)), ("ropes", agents_label(agents, 1)),
                      ("failure_time", float(t)), ("detection_delay", float(delay)),
                      ("kind", kind), ("rope_model", rope.model),
                      ("rope_stiffness", scenario.rope.stiffness if rope.model == "elastic"
                       else math.nan),
                      ("force_limit", limit.kind),
                      ("force_bound", math.nan if bound is None else float(bound)),
                      ("response", response.label))
            data = scenario.to_dict()
            for spec, label in zip(self.allocators, labels, strict=True):
                rid = run_id(data, label, seed, version)
                tasks.append(RunTask(rid, len(tasks), spec, label, int(seed), params, data))
        return tasks

    def to_dict(self) -> dict[str, Any]:
        """Plain values for the manifest (the resolved base scenario included)."""
        return {
            "name": self.name, "description": self.description,
            "allocators": list(self.allocators),
            "agents": [list(a) for a in self.agents], "times": list(self.times),
            "delays": list(self.delays), "kinds": list(self.kinds),
            "ropes": [r.to_plain() for r in self.ropes],
            "force_limits": [f.to_plain() for f in self.force_limits],
            "responses": [r.to_plain() for r in self.responses],
            "overrides": dict(self.overrides), "recovery": dataclasses.asdict(self.recovery),
            "base": self.base.to_dict(), "source": self.source,
        }


def _label(spec: str) -> str:
    from allocation import make_allocator

    return make_allocator(spec).label


def _pairs(section: str, table: Any) -> tuple[tuple[str, Any], ...]:
    """``{"rope": {"stiffness": v}}`` or ``{"rope.stiffness": v}`` -> dotted pairs."""
    if isinstance(table, tuple | list):
        return tuple((str(k), v) for k, v in table)
    if not isinstance(table, Mapping):
        raise ScenarioError(section, table, "must be a table of dotted scenario fields")
    out: list[tuple[str, Any]] = []
    for key, value in table.items():
        if isinstance(value, Mapping):
            out.extend((f"{key}.{k}", v) for k, v in _pairs(f"{section}.{key}", value))
        else:
            out.append((str(key), value))
    return tuple(out)


def _with(base: Scenario, values: Mapping[str, Any], section: str) -> Scenario:
    try:
        return base.with_values(values)
    except ScenarioError as exc:
        raise ScenarioError(f"{section}.{exc.field}", exc.value, exc.reason) from exc


def _check_values(where: str, base: Scenario, values: Mapping[str, Any]) -> Scenario:
    try:
        return base.with_values(values)
    except ScenarioError as exc:
        raise ScenarioError(where, dict(values), f"{exc.field}: {exc.reason}") from exc


def _list(key: str, values: Any, item: Any) -> tuple[Any, ...]:
    if isinstance(values, str) or not isinstance(values, Sequence) or not values:
        raise ScenarioError(key, values, "must be a non-empty list")
    out = tuple(item(f"{key}[{i}]", v) for i, v in enumerate(values))
    if len(set(out)) != len(out):
        raise ScenarioError(key, list(values), "repeats an entry")
    return out


def _numbers(key: str, values: Any, low: float, below: float | None = None,
             why: str = "") -> tuple[float, ...]:
    def one(where: str, v: Any) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ScenarioError(where, v, "must be a finite number")
        if v < low:
            raise ScenarioError(where, v, f"must be >= {low:g}")
        if below is not None and v >= below:
            raise ScenarioError(where, v, f"must be {why}")
        return float(v)

    return _list(key, values, one)


def _choices(key: str, values: Any, allowed: Sequence[str]) -> tuple[str, ...]:
    def one(where: str, v: Any) -> str:
        if v not in allowed:
            raise ScenarioError(where, v, f"must be one of {list(allowed)}")
        return str(v)

    return _list(key, values, one)


def _rope_choice(where: str, value: Any) -> RopeChoice:
    if isinstance(value, RopeChoice):
        return value
    if isinstance(value, str):
        if value not in ("ideal", "elastic"):
            raise ScenarioError(where, value, "must be 'ideal', 'elastic' or {model = ...}")
        return RopeChoice(value)
    if not isinstance(value, Mapping):
        raise ScenarioError(where, value, "must be 'ideal', 'elastic' or {model = ...}")
    unknown = sorted(set(value) - {"model", "stiffness", "damping"})
    if unknown:
        raise ScenarioError(f"{where}.{unknown[0]}", value[unknown[0]],
                            "unknown key; known keys: model, stiffness, damping")
    model = value.get("model", "elastic")
    if model not in ("ideal", "elastic"):
        raise ScenarioError(f"{where}.model", model, "must be 'ideal' or 'elastic'")
    if model == "ideal" and len(value) > 1:
        raise ScenarioError(where, value, "stiffness and damping are for elastic ropes")
    return RopeChoice(model, value.get("stiffness"), value.get("damping"))


def _response_choice(where: str, value: Any) -> ResponseChoice:
    if isinstance(value, ResponseChoice):
        return value
    if value == "base":
        return ResponseChoice()
    if value in ("none", "flyable"):
        return ResponseChoice((("strategy", value),), value)
    if isinstance(value, Mapping) and value:
        fields = tuple(sorted((str(k), v) for k, v in value.items()))
        table = dict(fields)
        strategy = table.pop("strategy", "flyable")
        parts = ",".join(f"{k}={str(v).lower()}" for k, v in sorted(table.items()))
        return ResponseChoice(fields, f"{strategy}({parts})" if parts else str(strategy))
    raise ScenarioError(where, value, "must be 'base', 'none', 'flyable' or a table of "
                                      "failure_response fields")


def _limit_choice(where: str, value: Any) -> LimitChoice:
    if isinstance(value, LimitChoice):
        return value
    if isinstance(value, str):
        if value not in ("none", "thrust"):
            raise ScenarioError(where, value, "must be 'none', 'thrust', {thrust_reserve = "
                                "...} or a force in N")
        return LimitChoice(value)
    if isinstance(value, int | float) and not isinstance(value, bool):
        if not math.isfinite(value) or value <= 0:
            raise ScenarioError(where, value, "a force bound must be a number > 0 (N)")
        return LimitChoice("max_force", float(value))
    if isinstance(value, Mapping):
        if set(value) != {"thrust_reserve"}:
            raise ScenarioError(where, value, "a table must be {thrust_reserve = ...}")
        return LimitChoice("thrust", value["thrust_reserve"])
    raise ScenarioError(where, value, "must be 'none', 'thrust', {thrust_reserve = ...} or a "
                        "force in N")


# -- the metrics ---------------------------------------------------------------------------
def failure_metrics(ts: pd.DataFrame, failures: Sequence[FailureEvent], n: int,
                    settings: RecoverySettings | None = None, *, diverged: bool = False,
                    scenario: Scenario | None = None) -> dict[str, Any]:
    """The failure metrics of one run (module docstring) from its time series ``ts``
    (``studies.loop.result`` columns; only those named there are read), the ``failures`` it
    suffered, ``n`` agents, and whether it ``diverged``. Values are floats, ints or bools;
    NaN where a metric has no sample (e.g. the run ended before the failure). ``settings``
    defaults to ``RecoverySettings()``; its default floor needs the run's ``scenario``
    (without one: ``MIN_FLOOR``)."""
    settings = RecoverySettings() if settings is None else settings
    nan = math.nan
    out: dict[str, Any] = dict.fromkeys(METRIC_COLUMNS, nan)
    out.update(diverged=bool(diverged), recovered=False, survivors_upright=False,
               survivors_in_envelope=False, completed=False,
               outcome="diverged" if diverged else "not recovered")
    if not failures:
        raise ScenarioError("failures", list(failures), "a failure run needs a failure event")
    t = ts["t"].to_numpy(dtype=float) if len(ts) else np.zeros(0)
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    out["simulated_time"] = float(t[-1] + dt) if len(t) else 0.0
    duration = scenario.simulation.duration if scenario is not None else out["simulated_time"]
    out["completed"] = bool(not diverged and out["simulated_time"] >= duration - 0.5 * dt)
    max_tilt = scenario.quad_control.max_tilt if scenario is not None else DEFAULT_MAX_TILT
    if diverged and len(t):
        out["diverged_at"] = float(t[-1])
    t_f = min(e.time for e in failures)
    t_d = max(e.time + e.detection_delay for e in failures)
    failed = sorted({e.agent for e in failures})
    survivors = [i for i in range(n) if i not in failed]
    pre, post = t < t_f, t >= t_f
    err = ts["load_pos_err"].to_numpy(dtype=float) if len(ts) else np.zeros(0)
    e_pre = float(err[pre].max()) if pre.any() else nan
    floor = settings.floor_for(scenario)
    threshold = max(settings.factor * e_pre, floor) if math.isfinite(e_pre) else floor
    out.update(pre_failure_pos_max=e_pre, recovery_threshold=threshold)
    if not post.any():
        return out
    tp, ep = t[post], err[post]
    out["pos_err_peak"] = float(ep.max())
    out["pos_err_rms"] = float(np.sqrt(np.mean(ep**2)))
    out["att_err_peak"] = float(ts["load_att_err"].to_numpy(dtype=float)[post].max())
    # recovery
    above = np.flatnonzero(ep > threshold)
    start = tp[0] if not len(above) else (tp[above[-1] + 1] if above[-1] + 1 < len(tp)
                                          else nan)
    end = tp[-1] + dt
    if not diverged and math.isfinite(start) and end - start >= settings.hold - 1e-9:
        out["recovery_time"] = float(start - t_f) if len(above) else 0.0
        out["recovered"] = True
        out["outcome"] = "recovered"
    # forces, separation, tracking of the survivors
    def cols(fmt: str, agents: Iterable[int]) -> np.ndarray:
        names = [fmt.format(i + 1) for i in agents]
        return ts[names].to_numpy(dtype=float)[post] if names else np.zeros((post.sum(), 0))

    if survivors:
        out["survivor_tension_peak"] = float(cols("T{}", survivors).max())
        out["survivor_allocated_peak"] = float(cols("F{}", survivors).max())
        out["survivor_track_max"] = float(cols("q{}_err", survivors).max())
        phi, theta = cols("q{}_phi", survivors), cols("q{}_theta", survivors)
        tilt = np.arccos(np.clip(np.cos(phi) * np.cos(theta), -1.0, 1.0))
        out["survivor_tilt_max"] = float(tilt.max())
        out["survivors_upright"] = bool(tilt.max() < math.pi / 2)
        out["survivors_in_envelope"] = bool(tilt.max() <= max_tilt)
        out["survivor_saturated"] = int((cols("q{}_sat", survivors) > 0).any(axis=1).sum())
    out["separation_min"] = _separation(ts, post, survivors)
    out["separation_min_all"] = _separation(ts, post, range(n))
    if out["recovered"]:
        flown = (out["completed"] and (not survivors or out["survivors_in_envelope"])
                 and not out["separation_min_all"] < MIN_SEPARATION)
        out["outcome"] = "recovered" if flown else "load only"
    status = ts["alloc_status"].astype(str).to_numpy()[post]
    out["alloc_infeasible"] = int((status == "infeasible").sum())
    out["alloc_failed"] = int((status == "failed").sum())
    out["alloc_ill_posed"] = int((status == "ill-posed").sum())
    missing = np.flatnonzero(~np.isin(status, FOUND))
    out["first_unallocated"] = float(tp[missing[0]] - t_f) if len(missing) else nan
    ill = np.flatnonzero(status == "ill-posed")
    out["first_ill_posed"] = float(tp[ill[0]] - t_f) if len(ill) else nan
    detected = t >= t_d
    if detected.any():
        forces = ts[[f"F{i + 1}" for i in failed]].to_numpy(dtype=float)[detected]
        out["failed_force_after_detection"] = float(np.abs(forces).max())
        found = detected & np.isin(ts["alloc_status"].astype(str).to_numpy(), FOUND)
        if found.any():
            out["equality_after_detection"] = float(
                ts["alloc_equality"].to_numpy(dtype=float)[found].max())
    return out


def _separation(ts: pd.DataFrame, rows: np.ndarray, agents: Iterable[int]) -> float:
    agents = list(agents)
    if len(agents) < 2 or not rows.any():
        return math.nan
    pos = np.stack([ts[[f"q{i + 1}_{a}" for a in "xyz"]].to_numpy(dtype=float)[rows]
                    for i in agents], axis=1)  # (k, m, 3)
    iu = np.triu_indices(len(agents), 1)
    return float(np.linalg.norm(pos[:, iu[0]] - pos[:, iu[1]], axis=2).min())


def metric_columns_needed(n: int) -> list[str]:
    """The time-series columns ``failure_metrics`` reads for ``n`` agents."""
    cols = ["t", "load_pos_err", "load_att_err", "alloc_status", "alloc_equality"]
    for i in range(1, n + 1):
        cols += [f"F{i}", f"T{i}", f"q{i}_err", f"q{i}_phi", f"q{i}_theta", f"q{i}_sat",
                 f"q{i}_x", f"q{i}_y", f"q{i}_z"]
    return cols


# -- running -------------------------------------------------------------------------------
def execute_failure_run(task: RunTask, runs_dir: str | os.PathLike[str],
                        settings: RecoverySettings) -> dict[str, Any]:
    """Run ``task`` with ``sweep_worker.execute_run`` (its folder, marker last), then compute
    and save its failure metrics (``failure.json``); returns the run's ``failure.csv`` row."""
    row = execute_run(task, runs_dir)
    return {**row, **run_metrics(Path(runs_dir) / task.run_id, task, settings, row)}


def run_metrics(folder: Path, task: RunTask, settings: RecoverySettings,
                row: Mapping[str, Any]) -> dict[str, Any]:
    """The failure metrics of a completed run folder: read from ``failure.json`` when it
    holds them for these ``settings``, else computed from ``timeseries.csv`` and saved."""
    import json

    wanted = dataclasses.asdict(settings)
    path = folder / METRICS_FILE
    try:
        saved = json.loads(path.read_text(encoding="utf-8"))
        if saved.get("settings") == wanted and set(saved.get("metrics", {})) == set(
                METRIC_COLUMNS):
            return {k: (math.nan if v is None else v) for k, v in saved["metrics"].items()}
    except (OSError, ValueError):
        pass
    scenario = Scenario.from_dict(task.scenario, "")
    status = row.get("status")
    series = folder / "timeseries.csv"
    if status == "error" or not series.is_file():
        metrics: dict[str, Any] = dict.fromkeys(METRIC_COLUMNS, math.nan)
        metrics.update(outcome="error", recovered=False, diverged=False)
    else:
        needed = set(metric_columns_needed(scenario.n))
        ts = pd.read_csv(series, usecols=lambda c: c in needed)
        metrics = failure_metrics(ts, scenario.failures, scenario.n, settings,
                                  diverged=status == "diverged", scenario=scenario)
    write_json(path, {"settings": wanted, "metrics": metrics})
    return metrics


@dataclasses.dataclass(frozen=True, eq=False)
class FailureResult:
    """What ``run_failure_study`` did: ``table`` (``FAILURE_COLUMNS``, the spec's order),
    ``out``, and the counts of runs ``computed`` now, ``skipped`` (complete before) and
    ``failed`` (computed now whose status is ``error``; a diverged run is a result)."""

    table: pd.DataFrame
    out: Path
    computed: int
    skipped: int
    failed: int


def failure_table(rows: Iterable[Mapping[str, Any]]) -> pd.DataFrame:
    """Rows as the tidy ``failure.csv`` table (``FAILURE_COLUMNS``)."""
    frame = pd.DataFrame([{c: row.get(c, math.nan) for c in FAILURE_COLUMNS} for row in rows],
                         columns=list(FAILURE_COLUMNS))
    frame["error"] = ["" if not isinstance(v, str) else v for v in frame["error"]]
    for col in ("agents", "ropes"):
        frame[col] = frame[col].astype(str)
    return frame


def load_failure_table(folder: str | os.PathLike[str]) -> pd.DataFrame:
    """``failure.csv`` of a study folder (agent labels and messages as strings)."""
    frame = pd.read_csv(Path(folder) / CSV, dtype={"agents": str, "ropes": str})
    frame["error"] = ["" if not isinstance(v, str) else v for v in frame["error"]]
    return frame


def run_failure_study(spec: FailureSpec | str | os.PathLike[str], out: str | os.PathLike[str],
                      *, dask: Any = None, jobs: int = 1, force: bool = False,
                      progress: bool = True, figures: bool = True,
                      max_runs: int | None = None) -> FailureResult:
    """Run (or resume) the failure study ``spec`` into ``out``; see the module docstring.

    ``dask``, ``jobs``: where runs execute (``studies.batch.executors.make_executor``); ``force``:
    recompute complete runs; ``progress``: a tqdm bar on stderr; ``figures``: draw
    ``figures/`` at the end (``studies.plots.failure.write_failure_figures``); ``max_runs``:
    the most runs it may make (default ``studies.batch.runner.MAX_RUNS``).

    Raises
    ------
    ScenarioError
        for a bad spec, more runs than ``max_runs``, or a folder another batch holds.
    """
    if not isinstance(spec, FailureSpec):
        spec = FailureSpec.from_toml(Path(spec))
    executor = make_executor(dask, jobs)
    count = spec.count()
    check_size(count, max_runs, "runs")
    duration = dict(spec.overrides).get("simulation.duration",
                                              spec.base.simulation.duration)
    announce(spec.name, count, duration, progress and count > 100)
    tasks = spec.runs()
    out = Path(out)
    runs_dir = out / "runs"
    settings = spec.recovery
    batch = Batch(
        kind="failure", name=spec.name, tasks=tasks, work=execute_failure_run,
        args=(settings,), table=failure_table, table_file=CSV,
        error_row=lambda task, exc: {**failure_row(task, exc), "outcome": "error",
                                     "recovered": False, "diverged": False},
        failed=lambda row: row.get("status") == "error",
        resumed=lambda task, row: {**row, **run_metrics(runs_dir / task.run_id, task,
                                                        settings, row)},
        manifest={"spec": spec.to_dict(),
                  "runs": [{"run_id": t.run_id, "allocator": t.allocator,
                            "allocator_label": t.allocator_label, "params": dict(t.params)}
                           for t in tasks]})
    result = run_batch(batch, FolderStore(out, metric_names()), executor, force=force,
                       progress=progress)
    frame = result.table
    if figures and len(frame):
        from ..plots.failure import write_failure_figures

        write_failure_figures(out / "figures", frame, runs_dir)
    return FailureResult(frame, out, result.computed, result.skipped, result.failed)


__all__ = ["CSV", "FAILURE_COLUMNS", "KINDS", "MIN_FLOOR", "FailureResult", "FailureSpec",
           "LimitChoice", "RecoverySettings", "RopeChoice", "execute_failure_run",
           "failure_metrics", "failure_table", "gust_error_bound", "load_failure_table",
           "run_failure_study", "run_metrics"]
