"""The failure study's specification (``FailureSpec``): which runs it makes, read from TOML
and validated up front.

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
    seeds = [0, 1, 2]                    # -> simulation.seed (the adaptive elements' first
                                         # weights); default the base's seed
    [overrides]                          # dotted scenario fields for every run
    simulation.duration = 45.0
    [recovery]                           # how recovery is measured (RecoverySettings)
    factor = 2.0
    floor = 0.5                          # m; default: the gust bound, at least 0.1 m
    hold = 1.0

Every run's scenario is built and checked by ``FailureSpec.runs()`` before anything runs;
the metrics and outcomes are ``studies.failure.metrics``'.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

from ..batch.spec import SEED_FIELD, check_seeds
from ..batch.spec_base import StudySpec, check_folder_name, dotted_pairs, with_section
from ..batch.tasks import RunTask, run_id
from ..errors import ScenarioError
from ..loop.allocators import check_allocators
from ..scenario.model import Scenario
from .choices import limit_choice, response_choice, rope_choice
from .metrics import RecoverySettings
from .survivability_grid import agents_label, check_failure_sets

TOP_LEVEL = ("name", "description", "scenario", "allocators", "agents", "times", "delays",
             "kinds", "ropes", "force_limits", "responses", "seeds", "overrides", "recovery")
KINDS = ("rope_cut", "motor_loss")


@dataclasses.dataclass(frozen=True)
class FailureSpec(StudySpec):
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
    seeds: tuple[int, ...] | None = None
    """``simulation.seed`` of the runs, each a repetition of every condition; ``None``: the
    base scenario's (after ``overrides``)."""
    overrides: Any = ()
    recovery: RecoverySettings = dataclasses.field(default_factory=RecoverySettings)
    name: str = "failure"
    description: str = ""
    source: dict[str, Any] = dataclasses.field(default_factory=dict, compare=False)
    """The TOML table as read (for the manifest); empty when built in Python."""

    KIND: ClassVar[str] = "failure"
    TOP_LEVEL: ClassVar[tuple[str, ...]] = TOP_LEVEL
    LISTS: ClassVar[tuple[str, ...]] = ("allocators", "agents", "times", "delays", "kinds",
                                        "ropes", "force_limits", "responses", "seeds")
    TABLES: ClassVar[tuple[str, ...]] = ("overrides",)
    SECTIONS: ClassVar[Mapping[str, Any]] = {"recovery": RecoverySettings}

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
        put(self, "overrides", dotted_pairs("overrides", self.overrides))
        base = with_section(self.base, dict(self.overrides), "overrides")
        for field, _ in self.overrides:
            if field == "failures" or field.startswith("failures."):
                raise ScenarioError(f"overrides.{field}", field,
                                    "failures are the study's: use agents, times, delays, kinds")
        put(self, "agents", check_failure_sets(self.agents, base.n, "agents"))
        put(self, "seeds", check_seeds(self.seeds if self.seeds is not None
                                       else (base.simulation.seed,)))
        duration = base.simulation.duration
        put(self, "times", _numbers("times", self.times, low=0.0, below=duration,
                                    why=f"before the end of the run (simulation.duration = "
                                        f"{duration:g} s)"))
        put(self, "delays", _numbers("delays", self.delays, low=0.0))
        put(self, "kinds", _choices("kinds", self.kinds, KINDS))
        put(self, "ropes", _list("ropes", self.ropes, rope_choice))
        put(self, "force_limits", _list("force_limits", self.force_limits, limit_choice))
        put(self, "responses", _list("responses", self.responses, response_choice))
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

    # -- the runs ---------------------------------------------------------------------------
    def count(self) -> int:
        """How many runs ``runs()`` makes, without building them."""
        return math.prod(len(v) for v in (self.agents, self.times, self.delays, self.kinds,
                                          self.ropes, self.force_limits, self.responses,
                                          self.seeds, self.allocators))

    def runs(self, version: str | None = None) -> list[RunTask]:
        """Every run, in order: allocator innermost, then seed, response, force limit, rope
        model, kind, delay, time, failed agents (so each condition's allocators are
        adjacent)."""
        base = with_section(self.base, dict(self.overrides), "overrides")
        labels = [_label(spec) for spec in self.allocators]
        tasks: list[RunTask] = []
        combos = itertools.product(self.agents, self.times, self.delays, self.kinds,
                                   self.ropes, self.force_limits, self.responses, self.seeds)
        for agents, t, delay, kind, rope, limit, response, seed in combos:
            events = [{"agent": a, "time": t, "kind": kind, "detection_delay": delay}
                      for a in agents]
            values = {**rope.values(), **limit.values(), **response.values(),
                      "failures": events, SEED_FIELD: seed}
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
            "responses": [r.to_plain() for r in self.responses], "seeds": list(self.seeds),
            "overrides": dict(self.overrides), "recovery": dataclasses.asdict(self.recovery),
            "base": self.base.to_dict(), "source": self.source,
        }


def _label(spec: str) -> str:
    from allocation import make_allocator

    return make_allocator(spec).label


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




__all__ = ["KINDS", "TOP_LEVEL", "FailureSpec"]
