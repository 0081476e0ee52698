"""The run tasks a batch expands to (``RunTask``), their ids (``run_id``) and the summary
metrics every run reports (``metric_names``); shared by sweeps and failure studies."""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
from collections.abc import Mapping
from typing import Any

from ..loop.result import SimulationLog, summarize
from .manifest import package_version


@functools.cache
def metric_names() -> tuple[str, ...]:
    """The keys of ``studies.loop.result.summarize``, in its order (asked of summarize itself, on a
    one-sample log, so that the list cannot drift from it; once per process)."""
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


__all__ = ["RunTask", "metric_names", "run_id"]
