"""Several allocators in the SAME closed loop on one scenario, side by side.

``compare(scenario, allocators)`` runs ``simulate`` once per allocator (each a spec string
such as ``"socp:cone=linearized"``) and returns a ``Comparison``: ``table`` (one row per
allocator and option set: tracking errors, rope forces, quad separation, failures, solve
time median and p95, real-time factor, mean (14) objective and its ratio to the best) and
the ``SimulationResult`` of each. A run that diverges keeps its partial result, and its row
says so in ``error``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from ..errors import DivergenceError
from ..files import write_csv
from ..scenario.model import Scenario
from .allocators import check_allocators
from .closed_loop import simulate
from .result import SimulationResult

DEFAULT_ALLOCATORS = (
    "sqp",
    "socp:cone=inscribed,backend=clarabel",
    "socp:cone=linearized,backend=clarabel",
    "qp:backend=osqp",
    "qp:backend=daqp",
    "pinv",
)
"""The paper's SQP, both convex cones, the QP on OSQP and DAQP, and the pseudo-inverse."""

COLUMNS = (
    "allocator", "completed", "error", "load_pos_rms", "load_pos_max", "load_att_rms",
    "load_att_max", "quad_track_rms", "quad_track_max", "rope_geometry_rms", "rope_force_min",
    "rope_force_max", "quad_separation_min", "alloc_failures", "alloc_max_sphere",
    "objective_mean", "objective_ratio", "solve_time_median_ms", "solve_time_p95_ms",
    "realtime_factor", "wall_time", "samples",
)
"""``comparison.csv``'s columns, in order (lengths in m, angles in rad, forces in N)."""


@dataclass(frozen=True, eq=False)
class Comparison:
    scenario: Scenario
    table: pd.DataFrame
    results: dict[str, SimulationResult]

    def write(self, folder: str | os.PathLike[str], timeseries: bool = True,
              timeseries_format: str = "parquet") -> Path:
        """``comparison.csv`` and, per allocator, ``runs/<index>-<name>/`` (see
        ``SimulationResult.save``; its tables in ``timeseries_format``, ``"parquet"`` or
        ``"csv"``); figures are ``studies.plots.run``' business."""
        out = Path(folder)
        write_csv(out / "comparison.csv", self.table)
        if timeseries:
            for k, (label, result) in enumerate(self.results.items()):
                result.save(out / "runs" / run_folder_name(k, label), timeseries_format)
        return out


def run_folder_name(index: int, label: str) -> str:
    """A file-system-safe folder name for the ``index``-th run of allocator ``label``."""
    safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in label)
    return f"{index:02d}-{safe}"


def compare(scenario: Scenario, allocators: Sequence[str] = DEFAULT_ALLOCATORS,
            progress: Callable[[str, int, int], None] | None = None) -> Comparison:
    """Run every allocator on ``scenario``; ``progress(label, done, total)`` per 1 %.

    Raises
    ------
    ScenarioError
        naming ``allocators[i]`` when a spec does not construct or repeats an allocator.
    """
    check_allocators(list(allocators))
    results: dict[str, SimulationResult] = {}
    for spec in allocators:
        callback = None if progress is None else (lambda d, t, s=spec: progress(s, d, t))
        try:
            result = simulate(scenario, spec, progress=callback)
        except DivergenceError as exc:
            result = exc.partial
        results[result.allocator if result.allocator not in results else spec] = result
    return Comparison(scenario, comparison_table(results), results)


def comparison_table(results: dict[str, SimulationResult]) -> pd.DataFrame:
    """One row per run, ``COLUMNS`` in order."""
    rows = []
    for label, result in results.items():
        s = result.summary
        objective = result.timeseries.alloc_objective
        rows.append({
            **{key: s.get(key, float("nan")) for key in COLUMNS if key in s},
            "allocator": label,
            "completed": result.completed,
            "error": result.error or "",
            "objective_mean": float(objective.mean()) if len(objective) else float("nan"),
            "solve_time_median_ms": 1e3 * s.get("solve_time_median", float("nan")),
            "solve_time_p95_ms": 1e3 * s.get("solve_time_p95", float("nan")),
        })
    table = pd.DataFrame(rows)
    feasible = table.alloc_max_sphere <= 1e-6
    best = table.objective_mean[feasible].min() if feasible.any() else float("nan")
    table["objective_ratio"] = table.objective_mean / best
    return table.reindex(columns=list(COLUMNS))
