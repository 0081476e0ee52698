"""Sweep specifications: which runs a sweep makes, read from TOML and validated up front.

    name = "gust_sweep"                  # a label (default: the file's stem)
    scenario = "elastic.toml"            # the base: a scenario file, relative to this file,
                                         # or an inline [scenario] table; default the paper
    allocators = ["socp", "qp:backend=daqp"]   # default ["socp"]
    seeds = [0, 1]                       # -> simulation.seed; default the base's seed
    mode = "grid"                        # or "random"
    metrics = ["load_pos_rms"]           # what figures/ plots (default DEFAULT_METRICS)

    [overrides]                          # fixed values for every run (dotted fields)
    simulation.duration = 4.0

    [grid]                               # mode = "grid": the cartesian product, in order
    wind.amplitude = [[1, 1, 1], [2, 2, 2]]
    rope.stiffness = [50, 100, 200]

    # mode = "random": `samples` draws of every [random] field, seeded by `random_seed`
    # [random]
    # rope.stiffness = {low = 50, high = 200}     # uniform; log = true: log-uniform;
    #                                             # integers for an integer field; low and
    #                                             # high may be lists (vector fields)
    # rope.model = ["ideal", "elastic"]           # a list: uniform among the choices

Runs are ordered point by point (grid product or sample), then seed, then allocator; the
same parameter points serve every allocator and seed (paired comparisons). Every key is
checked: unknown top-level keys, unknown scenario fields, values out of range all raise
``ScenarioError`` naming the key as written (``grid.rope.stiffness``); ``SweepSpec.runs()``
builds and validates every run's scenario before anything runs.

A run's id (``run_id``) hashes everything that determines it: the full scenario dict after
overrides (seed included), the allocator's canonical label and the squadlift version.
In random mode, samples that draw the same scenario are one run (they share the id).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import os
import re
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from allocation import make_allocator

from ..errors import ScenarioError
from ..files import read_text_file
from ..loop.allocators import check_allocators  # noqa: F401  (re-exported)
from ..loop.result import SimulationLog, summarize
from ..loop.timer import STAGES
from ..scenario.model import Scenario
from .manifest import package_version

TOP_LEVEL = ("name", "description", "scenario", "mode", "allocators", "seeds", "samples",
             "random_seed", "metrics", "overrides", "grid", "random", "max_runs")
MAX_RUNS = 10_000
"""Batches larger than this are refused unless the spec (``max_runs``) or the caller raises
the limit."""
MODES = ("grid", "random")
DEFAULT_METRICS = ("load_pos_rms", "load_att_rms", "rope_force_max", "quad_separation_min",
                   "solve_time_median")
TIMING_METRICS = ("solve_time_median", "solve_time_p95", "time_allocation", "time_control",
                  "time_dynamics", *(f"time_{stage}" for stage in STAGES), "wall_time",
                  "realtime_factor")
"""Summary metrics that measure the machine, not the run (they differ between repeats)."""
SEED_FIELD = "simulation.seed"


def metric_names() -> tuple[str, ...]:
    """The keys of ``studies.loop.result.summarize``, in its order (asked of summarize itself, on a
    one-sample log, so that the list cannot drift from it)."""
    log = SimulationLog(1, 1, 1)
    log.count = 1
    return tuple(summarize(log, 1.0, 1.0, True, 1))


def run_id(scenario: Mapping[str, Any], allocator_label: str, seed: int,
           version: str | None = None) -> str:
    """16 hex digits of SHA-256 over the scenario dict, allocator label, seed and version."""
    blob = json.dumps({"scenario": scenario, "allocator": allocator_label, "seed": int(seed),
                       "squadlift": package_version() if version is None else version},
                      sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dataclasses.dataclass(frozen=True)
class Uniform:
    """``low <= x <= high`` uniformly (``log``: log-uniformly); ``low``/``high`` are numbers
    or equal-length lists (one draw per entry)."""

    low: float | tuple[float, ...]
    high: float | tuple[float, ...]
    log: bool = False

    def draw(self, rng: np.random.Generator, integer: bool) -> Any:
        low, high = np.asarray(self.low, dtype=float), np.asarray(self.high, dtype=float)
        if integer:
            value = rng.integers(low.astype(np.int64), high.astype(np.int64), endpoint=True)
        elif self.log:
            value = np.exp(rng.uniform(np.log(low), np.log(high)))
        else:
            value = rng.uniform(low, high)
        return np.asarray(value).tolist()


@dataclasses.dataclass(frozen=True)
class Choice:
    """One of ``values``, uniformly."""

    values: tuple[Any, ...]

    def draw(self, rng: np.random.Generator, integer: bool) -> Any:
        return self.values[int(rng.integers(len(self.values)))]


@dataclasses.dataclass(frozen=True)
class RunTask:
    """One run of a sweep: everything its worker needs (picklable, plain values).

    ``params`` are the swept fields' values as the scenario holds them (``(field, value)``
    pairs, in the spec's order); ``scenario`` is the full scenario dict.
    """

    run_id: str
    index: int
    allocator: str
    allocator_label: str
    seed: int
    params: tuple[tuple[str, Any], ...]
    scenario: dict[str, Any]

    def row(self) -> dict[str, Any]:
        """The identifying columns of its ``summary.csv`` row."""
        return {"run_id": self.run_id, "allocator": self.allocator,
                "allocator_label": self.allocator_label, "seed": self.seed,
                **dict(self.params)}


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """A sweep (see the module docstring). Mappings given for ``grid``, ``random`` and
    ``overrides`` are normalised to ``(field, ...)`` pairs and checked on construction."""

    base: Scenario = dataclasses.field(default_factory=Scenario.paper)
    allocators: tuple[str, ...] = ("socp",)
    seeds: tuple[int, ...] | None = None
    mode: str = "grid"
    grid: Any = ()
    random: Any = ()
    samples: int | None = None
    random_seed: int = 0
    overrides: Any = ()
    metrics: tuple[str, ...] = DEFAULT_METRICS
    name: str = "sweep"
    description: str = ""
    source: dict[str, Any] = dataclasses.field(default_factory=dict, compare=False)
    """The TOML table as read (for the manifest); empty when built in Python."""
    max_runs: int | None = None
    """The most runs the sweep may make (default ``MAX_RUNS``); checked before any value."""

    def __post_init__(self) -> None:
        put = object.__setattr__
        if not isinstance(self.base, Scenario):
            raise ScenarioError("scenario", type(self.base).__name__, "must be a Scenario")
        check_folder_name("name", self.name)
        _check_str("description", self.description)
        if self.mode not in MODES:
            raise ScenarioError("mode", self.mode, f"must be one of {list(MODES)}")
        put(self, "allocators", check_allocators(self.allocators))
        seeds = self.seeds if self.seeds is not None else (self.base.simulation.seed,)
        put(self, "seeds", _check_seeds(seeds))
        put(self, "metrics", _check_metrics(self.metrics))
        put(self, "overrides", _pairs("overrides", self.overrides))
        put(self, "grid", _pairs("grid", self.grid))
        put(self, "random", tuple((f, _distribution(f, v)) for f, v in
                                  _pairs("random", self.random, _is_distribution_table)))
        self._check_mode_keys()
        if all(isinstance(v, list | tuple) for _, v in self.grid):
            check_size(self.count(), self.max_runs, "grid" if self.mode == "grid"
                       else "samples")
        base = self.base
        for field, value in self.overrides:
            _check_field("overrides", field, value, base)
        base = _with(base, dict(self.overrides), "overrides")
        seen = {f for f, _ in self.overrides}
        for section, fields in (("grid", [f for f, _ in self.grid]),
                                ("random", [f for f, _ in self.random])):
            for field in fields:
                if field in seen:
                    raise ScenarioError(f"{section}.{field}", field,
                                        "is set twice (in overrides and swept, or swept twice)")
                seen.add(field)
        for field, values in self.grid:
            if not isinstance(values, list | tuple) or not values:
                raise ScenarioError(f"grid.{field}", values,
                                    "must be a non-empty list of values")
            for value in values:
                _check_field("grid", field, value, base)
            if len({_key(v) for v in values}) != len(values):
                raise ScenarioError(f"grid.{field}", values, "repeats a value")
        for field, dist in self.random:
            _check_distribution(field, dist, base)

    def _check_mode_keys(self) -> None:
        if isinstance(self.random_seed, bool) or not isinstance(self.random_seed, int) \
                or self.random_seed < 0:
            raise ScenarioError("random_seed", self.random_seed, "must be an integer >= 0")
        if self.mode == "grid":
            if self.random:
                raise ScenarioError("random", dict(self.random),
                                    'is for mode = "random" (mode is "grid")')
            return
        if self.grid:
            raise ScenarioError("grid", dict(self.grid), 'is for mode = "grid" (mode is '
                                '"random")')
        if not self.random:
            raise ScenarioError("random", {}, 'mode = "random" needs at least one field')
        samples = self.samples
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
            raise ScenarioError("samples", samples, 'mode = "random" needs an integer >= 1')

    # -- constructors -----------------------------------------------------------------------
    @classmethod
    def from_toml(cls, source: str | os.PathLike[str], max_runs: int | None = None
                  ) -> SweepSpec:
        """A spec file (a path; a scenario path in it is relative to the file) or TOML text
        (relative to the working directory); ``max_runs`` replaces the spec's own."""
        data, folder, stem = read_spec(source, "sweep")
        if max_runs is not None:
            data = {**data, "max_runs": max_runs}
        return cls.from_dict(data, folder, stem)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], folder: str | os.PathLike[str] = ".",
                  default_name: str = "sweep") -> SweepSpec:
        """From a parsed TOML table; a scenario path is relative to ``folder``."""
        if not isinstance(data, Mapping):
            raise ScenarioError("spec", data, "must be a table")
        unknown = [key for key in data if key not in TOP_LEVEL]
        if unknown:
            raise ScenarioError(unknown[0], data[unknown[0]],
                                f"unknown key; known keys: {', '.join(TOP_LEVEL)}")
        kwargs: dict[str, Any] = {"base": base_scenario(data.get("scenario"), Path(folder)),
                                  "source": dict(data),
                                  "name": data.get("name", default_name)}
        for key in ("description", "mode", "samples", "random_seed", "max_runs"):
            if key in data:
                kwargs[key] = data[key]
        for key in ("allocators", "seeds", "metrics"):
            if key in data:
                value = data[key]
                if not isinstance(value, list):
                    raise ScenarioError(key, value, "must be a list")
                kwargs[key] = tuple(value)
        for key in ("overrides", "grid", "random"):
            if key in data:
                if not isinstance(data[key], Mapping):
                    raise ScenarioError(key, data[key], "must be a table")
                kwargs[key] = data[key]
        return cls(**kwargs)

    # -- the runs ---------------------------------------------------------------------------
    @property
    def parameters(self) -> tuple[str, ...]:
        """The swept fields (the grid's or the random ones), in order."""
        return tuple(f for f, _ in (self.grid if self.mode == "grid" else self.random))

    def points(self) -> list[dict[str, Any]]:
        """The parameter points (``{field: value}``): the grid product, or the samples."""
        if self.mode == "grid":
            fields = [f for f, _ in self.grid]
            return [dict(zip(fields, combo, strict=True))
                    for combo in itertools.product(*(v for _, v in self.grid))]
        rng = np.random.default_rng(self.random_seed)
        base = self.base.to_dict()
        columns = {field: [dist.draw(rng, _is_integer_field(base, field))
                           for _ in range(self.samples or 0)]
                   for field, dist in self.random}
        return [{f: columns[f][k] for f in columns} for k in range(self.samples or 0)]

    def count(self) -> int:
        """How many runs ``runs()`` makes (at most, for random samples that repeat a
        point), without building them."""
        points = (math.prod(len(v) for _, v in self.grid) if self.mode == "grid"
                  else (self.samples or 0))
        return points * len(self.seeds) * len(self.allocators)

    def runs(self, version: str | None = None) -> list[RunTask]:
        """Every run, each scenario built and validated (nothing runs before all pass)."""
        labels = [make_allocator(spec).label for spec in self.allocators]
        base = _with(self.base, dict(self.overrides), "overrides")
        tasks: list[RunTask] = []
        seen: set[str] = set()
        for point in self.points():
            try:
                scenario = base.with_values(point)
            except ScenarioError as exc:
                raise ScenarioError(exc.field, exc.value,
                                    f"{exc.reason} (in the run with {point})") from exc
            for seed in self.seeds:
                data = scenario.with_values({SEED_FIELD: seed}).to_dict()
                params = tuple((f, _lookup(data, f)) for f in point)
                for spec, label in zip(self.allocators, labels, strict=True):
                    rid = run_id(data, label, seed, version)
                    if rid in seen:
                        if self.mode == "grid":  # pragma: no cover - ruled out by the checks
                            raise ScenarioError("grid", point, "gives the same run twice")
                        continue
                    seen.add(rid)
                    tasks.append(RunTask(rid, len(tasks), spec, label, int(seed), params, data))
        return tasks

    def to_dict(self) -> dict[str, Any]:
        """Plain values for the manifest (the resolved base scenario included)."""
        return {
            "name": self.name, "description": self.description, "mode": self.mode,
            "allocators": list(self.allocators), "seeds": list(self.seeds),
            "grid": {f: list(v) for f, v in self.grid},
            "random": {f: dataclasses.asdict(d) for f, d in self.random},
            "samples": self.samples, "random_seed": self.random_seed,
            "overrides": dict(self.overrides), "metrics": list(self.metrics),
            "parameters": list(self.parameters), "base": self.base.to_dict(),
            "source": self.source,
        }


# -- helpers -------------------------------------------------------------------------------
def check_size(count: int, max_runs: int | None, what: str) -> None:
    """Refuse a batch of ``count`` runs above ``max_runs`` (default ``MAX_RUNS``).

    Raises
    ------
    ScenarioError
        naming ``what`` (the spec's grid), the count and how to allow it.
    """
    if max_runs is not None and (isinstance(max_runs, bool) or not isinstance(max_runs, int)
                                 or max_runs < 1):
        raise ScenarioError("max_runs", max_runs, "must be an integer >= 1")
    limit = MAX_RUNS if max_runs is None else max_runs
    if count > limit:
        raise ScenarioError(what, count, f"makes {count} runs, more than the limit of "
                            f"{limit}; set max_runs = {count} in the spec (squadlift: "
                            f"--max-runs {count}) to run them")


FOLDER_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9 ._+-]*")
"""What a spec's ``name`` may be: one folder name under ``results/sweeps/`` (or
``results/failure/``), never a path, never empty."""


def check_folder_name(key: str, value: Any) -> str:
    """``value`` when it can name one output folder (``FOLDER_NAME``).

    Raises
    ------
    ScenarioError
        when it is not a string, is empty, holds a path separator or starts with a dot.
    """
    _check_str(key, value)
    if not FOLDER_NAME.fullmatch(value):
        raise ScenarioError(key, value, "must be a folder name: letters, digits, spaces and "
                            ". _ + - "
                            "starting with a letter or digit (no path, not empty)")
    return value


def _check_str(key: str, value: Any) -> None:
    if not isinstance(value, str):
        raise ScenarioError(key, value, "must be a string")


def read_spec(source: str | os.PathLike[str], default_name: str
              ) -> tuple[dict[str, Any], Path, str]:
    """A spec's ``(table, folder, name)``: from a ``.toml`` path (its folder and file stem)
    or from TOML text (the working directory and ``default_name``); errors name the spec."""
    path: Path | None = None
    if isinstance(source, os.PathLike) or (isinstance(source, str) and "\n" not in source
                                           and source.strip().endswith(".toml")):
        path = Path(source)
        text = read_text_file(path, "spec")
    else:
        text = str(source)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError("spec", str(path) if path else "spec",
                            f"is not valid TOML: {exc}") from exc
    if path is None:
        return data, Path.cwd(), default_name
    return data, path.parent, path.stem


def base_scenario(value: Any, folder: Path) -> Scenario:
    """A spec's ``scenario`` key: ``None`` (the paper's), a TOML file name relative to the
    spec's ``folder``, or an inline table; errors name the key."""
    if value is None:
        return Scenario.paper()
    if isinstance(value, str):
        path = Path(value) if Path(value).is_absolute() else folder / value
        try:
            return Scenario.from_toml(path)
        except ScenarioError as exc:
            raise ScenarioError(exc.field, exc.value, f"{exc.reason} (in {path})") from exc
    if isinstance(value, Mapping):
        try:
            return Scenario.from_dict(value, "")
        except ScenarioError as exc:
            raise ScenarioError(f"scenario.{exc.field}", exc.value, exc.reason) from exc
    raise ScenarioError("scenario", value, "must be a scenario file name or a table")


def _check_seeds(seeds: Any) -> tuple[int, ...]:
    if isinstance(seeds, str) or not isinstance(seeds, Sequence) or not seeds:
        raise ScenarioError("seeds", seeds, "must be a non-empty list of integers >= 0")
    for i, seed in enumerate(seeds):
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ScenarioError(f"seeds[{i}]", seed, "must be an integer >= 0")
    if len(set(seeds)) != len(seeds):
        raise ScenarioError("seeds", list(seeds), "repeats a seed")
    return tuple(int(s) for s in seeds)


def _check_metrics(metrics: Any) -> tuple[str, ...]:
    known = metric_names()
    if isinstance(metrics, str) or not isinstance(metrics, Sequence):
        raise ScenarioError("metrics", metrics, "must be a list of summary metric names")
    for i, name in enumerate(metrics):
        if name not in known:
            raise ScenarioError(f"metrics[{i}]", name,
                                f"unknown metric; known: {', '.join(known)}")
    return tuple(metrics)


def _is_distribution_table(value: Any) -> bool:
    return isinstance(value, Mapping) and bool(value) and set(value) <= {"low", "high", "log"}


def _pairs(section: str, table: Any, leaf: Any = None) -> tuple[tuple[str, Any], ...]:
    """``{"rope": {"stiffness": v}}`` or ``{"rope.stiffness": v}`` -> ``(("rope.stiffness",
    v),)``; nested tables (TOML dotted keys) are flattened until ``leaf(value)`` or a
    non-table."""
    if isinstance(table, tuple | list):
        items: Iterable[tuple[str, Any]] = table
    elif isinstance(table, Mapping):
        items = table.items()
    else:
        raise ScenarioError(section, table, "must be a table of dotted scenario fields")
    out: list[tuple[str, Any]] = []
    for key, value in items:
        if not isinstance(key, str) or not key:
            raise ScenarioError(section, key, "keys must be dotted scenario field names")
        if isinstance(value, Mapping) and not (leaf is not None and leaf(value)):
            out.extend((f"{key}.{k}", v) for k, v in _pairs(f"{section}.{key}", value, leaf))
        else:
            out.append((key, value))
    if section.count(".") == 0:
        fields = [f for f, _ in out]
        for f in fields:
            if f == SEED_FIELD:
                raise ScenarioError(f"{section}.{f}", dict(out)[f],
                                    "set seeds with the top-level `seeds` list")
            if fields.count(f) > 1:
                raise ScenarioError(f"{section}.{f}", dict(out)[f], "is given twice")
    return tuple(out)


def _distribution(field: str, value: Any) -> Uniform | Choice:
    where = f"random.{field}"
    if isinstance(value, Uniform | Choice):
        return value
    if isinstance(value, list | tuple):
        if not value:
            raise ScenarioError(where, value, "a list of choices must not be empty")
        return Choice(tuple(value))
    if not isinstance(value, Mapping):
        raise ScenarioError(where, value, "must be {low = ..., high = ...} or a list of choices")
    missing = [k for k in ("low", "high") if k not in value]
    if missing:
        raise ScenarioError(f"{where}.{missing[0]}", value, "is missing")
    log = value.get("log", False)
    if not isinstance(log, bool):
        raise ScenarioError(f"{where}.log", log, "must be true or false")
    low, high = value["low"], value["high"]
    for key, bound in (("low", low), ("high", high)):
        flat = bound if isinstance(bound, list | tuple) else [bound]
        if not flat or not all(isinstance(b, int | float) and not isinstance(b, bool)
                               and math.isfinite(b) for b in flat):
            raise ScenarioError(f"{where}.{key}", bound, "must be a finite number or a list")
    if isinstance(low, list | tuple) != isinstance(high, list | tuple) or (
            isinstance(low, list | tuple) and len(low) != len(high)):
        raise ScenarioError(where, value, "low and high must both be numbers or same-length "
                            "lists")
    lows, highs = np.atleast_1d(low), np.atleast_1d(high)
    if np.any(lows > highs):
        raise ScenarioError(f"{where}.high", high, f"must be >= low ({low})")
    if log and np.any(lows <= 0):
        raise ScenarioError(f"{where}.low", low, "must be > 0 for a log-uniform draw")
    return Uniform(_as_tuple(low), _as_tuple(high), log)


def _as_tuple(value: Any) -> Any:
    return tuple(value) if isinstance(value, list | tuple) else value


def _check_distribution(field: str, dist: Uniform | Choice, base: Scenario) -> None:
    if isinstance(dist, Choice):
        for value in dist.values:
            _check_field("random", field, value, base)
        return
    integer = _is_integer_field(base.to_dict(), field)
    for key in ("low", "high"):
        bound = getattr(dist, key)
        if integer:
            bound = [int(b) for b in bound] if isinstance(bound, tuple) else int(bound)
        else:
            bound = list(bound) if isinstance(bound, tuple) else bound
        _check_field("random", field, bound, base, suffix=f".{key}")


def _check_field(section: str, field: str, value: Any, base: Scenario, suffix: str = "") -> None:
    """``base.with_values({field: value})`` or a ScenarioError naming ``section.field``."""
    try:
        base.with_values({field: value})
    except ScenarioError as exc:
        raise ScenarioError(f"{section}.{field}{suffix}", value, str(exc)) from exc


def _with(base: Scenario, values: Mapping[str, Any], section: str) -> Scenario:
    try:
        return base.with_values(values)
    except ScenarioError as exc:
        raise ScenarioError(f"{section}.{exc.field}", exc.value, exc.reason) from exc


def _lookup(data: Mapping[str, Any], dotted: str) -> Any:
    node: Any = data
    for part in dotted.split("."):
        node = node.get(part) if isinstance(node, Mapping) else None
    return node


def _is_integer_field(data: Mapping[str, Any], dotted: str) -> bool:
    value = _lookup(data, dotted)
    if isinstance(value, list) and value:
        value = value[0]
    return isinstance(value, int) and not isinstance(value, bool)


def _key(value: Any) -> str:
    return json.dumps(value, sort_keys=True)
