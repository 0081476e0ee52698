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
import itertools
import json
import math
import os
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np

from allocation import make_allocator

from ..errors import ScenarioError
from ..loop.allocators import check_allocators  # noqa: F401  (re-exported)
from ..loop.timer import STAGES
from ..scenario.model import Scenario
from .distributions import (
    Choice,
    Uniform,
    check_distribution,
    distribution,
    is_distribution_table,
)
from .spec_base import (
    FOLDER_NAME,
    MAX_RUNS,
    StudySpec,
    base_scenario,
    check_field,
    check_folder_name,
    check_size,
    check_str,
    dotted_pairs,
    is_integer_field,
    lookup,
    read_spec,
    with_section,
)
from .tasks import RunTask, metric_names, run_id

TOP_LEVEL = ("name", "description", "scenario", "mode", "allocators", "seeds", "samples",
             "random_seed", "metrics", "overrides", "grid", "random", "max_runs")
MODES = ("grid", "random")
DEFAULT_METRICS = ("load_pos_rms", "load_att_rms", "rope_force_max", "quad_separation_min",
                   "solve_time_median")
TIMING_METRICS = ("solve_time_median", "solve_time_p95", "time_allocation", "time_control",
                  "time_dynamics", *(f"time_{stage}" for stage in STAGES), "wall_time",
                  "realtime_factor")
"""Summary metrics that measure the machine, not the run (they differ between repeats)."""
SEED_FIELD = "simulation.seed"



@dataclasses.dataclass(frozen=True)
class SweepSpec(StudySpec):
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

    KIND: ClassVar[str] = "sweep"
    TOP_LEVEL: ClassVar[tuple[str, ...]] = TOP_LEVEL
    LISTS: ClassVar[tuple[str, ...]] = ("allocators", "seeds", "metrics")
    TABLES: ClassVar[tuple[str, ...]] = ("overrides", "grid", "random")

    def __post_init__(self) -> None:
        put = object.__setattr__
        if not isinstance(self.base, Scenario):
            raise ScenarioError("scenario", type(self.base).__name__, "must be a Scenario")
        check_folder_name("name", self.name)
        check_str("description", self.description)
        if self.mode not in MODES:
            raise ScenarioError("mode", self.mode, f"must be one of {list(MODES)}")
        put(self, "allocators", check_allocators(self.allocators))
        seeds = self.seeds if self.seeds is not None else (self.base.simulation.seed,)
        put(self, "seeds", check_seeds(seeds))
        put(self, "metrics", _check_metrics(self.metrics))
        put(self, "overrides", _pairs("overrides", self.overrides))
        put(self, "grid", _pairs("grid", self.grid))
        put(self, "random", tuple((f, distribution(f, v)) for f, v in
                                  _pairs("random", self.random, is_distribution_table)))
        self._check_mode_keys()
        if all(isinstance(v, list | tuple) for _, v in self.grid):
            check_size(self.count(), self.max_runs, "grid" if self.mode == "grid"
                       else "samples")
        base = self.base
        for field, value in self.overrides:
            check_field("overrides", field, value, base)
        base = with_section(base, dict(self.overrides), "overrides")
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
                check_field("grid", field, value, base)
            if len({_key(v) for v in values}) != len(values):
                raise ScenarioError(f"grid.{field}", values, "repeats a value")
        for field, dist in self.random:
            check_distribution(field, dist, base)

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

    # -- constructors (``StudySpec``) -------------------------------------------------------
    @classmethod
    def from_toml(cls, source: str | os.PathLike[str], max_runs: int | None = None
                  ) -> SweepSpec:
        """A spec file (a path; a scenario path in it is relative to the file) or TOML text
        (relative to the working directory); ``max_runs`` replaces the spec's own."""
        return super().from_toml(source, max_runs=max_runs)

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
        columns = {field: [dist.draw(rng, is_integer_field(base, field))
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
        base = with_section(self.base, dict(self.overrides), "overrides")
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
                params = tuple((f, lookup(data, f)) for f in point)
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


def check_seeds(seeds: Any) -> tuple[int, ...]:
    """``seeds`` as a tuple of distinct integers ``>= 0``; raises ``ScenarioError`` naming
    ``seeds`` (or the entry) and the value."""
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



def _pairs(section: str, table: Any, leaf: Any = None) -> tuple[tuple[str, Any], ...]:
    """``dotted_pairs`` of a sweep section: the seed is set by the top-level ``seeds``."""
    return dotted_pairs(section, table, leaf,
                        {SEED_FIELD: "set seeds with the top-level `seeds` list"})


def _key(value: Any) -> str:
    return json.dumps(value, sort_keys=True)


# the sweep spec's names and, re-exported, those of the run tasks and of every study's spec
__all__ = ["DEFAULT_METRICS", "FOLDER_NAME", "MAX_RUNS", "MODES", "SEED_FIELD", "TIMING_METRICS",
           "TOP_LEVEL", "Choice", "RunTask", "SweepSpec", "Uniform", "base_scenario",
           "check_allocators", "check_folder_name", "check_size", "metric_names", "read_spec",
           "run_id"]
