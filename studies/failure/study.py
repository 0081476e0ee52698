"""The failure study: an agent fails mid-maneuver and the survivors must carry the load.

    result = run_failure_study("examples/failure.toml", "results/failure", jobs=2)
    result.table          # one row per run (FAILURE_COLUMNS); also out/failure.csv

The spec (``FailureSpec``, ``studies.failure.spec``) crosses allocators x failed agents x
failure times x detection delays x kinds x rope models x force limits x responses; each
combination is one closed-loop run of the base scenario with one ``FailureEvent`` per failed
agent. Each run's metrics and outcome (recovered, load only, not recovered, diverged,
error) are ``studies.failure.metrics``' ``failure_metrics``.

The output folder: ``manifest.json``, ``failure.csv`` (one tidy row per run),
``runs/<run_id>/`` (the run's files from ``studies.batch.worker.execute_run``: timeseries
and adaptive weights (Parquet, or CSV with ``timeseries="csv"``), summary, scenario, the
completion marker, and ``failure.json``: these metrics and the
settings they were computed with), ``figures/`` (``studies.plots.failure``). Runs are
resumable exactly as sweep runs are (same run ids, markers, executors: serial, local
processes or dask); metrics whose settings changed are recomputed from the saved time
series without simulating again.
"""

from __future__ import annotations

import dataclasses
import io
import math
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from ..batch.executors import make_executor
from ..batch.runner import Batch, announce, check_size, run_batch
from ..batch.store import FolderStore
from ..batch.tasks import RunTask, metric_names
from ..batch.worker import execute_run, failure_row
from ..files import json_text
from ..location import Location
from ..loop.run_files import TIMESERIES, check_format, read_frame, table_file
from ..scenario.model import Scenario
from .choices import LimitChoice, ResponseChoice, RopeChoice
from .metrics import (
    DEFAULT_MAX_TILT,
    FAILURE_COLUMNS,
    FOUND,
    IDENTITY_COLUMNS,
    METRIC_COLUMNS,
    MIN_FLOOR,
    MIN_SEPARATION,
    RecoverySettings,
    failure_metrics,
    gust_error_bound,
    metric_columns_needed,
)
from .spec import KINDS, FailureSpec

CSV = "failure.csv"
METRICS_FILE = "failure.json"


def execute_failure_run(task: RunTask, runs_dir: str | os.PathLike[str] | Location,
                        settings: RecoverySettings,
                        timeseries: str = "parquet") -> dict[str, Any]:
    """Run ``task`` with ``sweep_worker.execute_run`` (its folder, marker last), then compute
    and save its failure metrics (``failure.json``); returns the run's ``failure.csv`` row."""
    row = execute_run(task, runs_dir, timeseries)
    return {**row, **run_metrics(Location.of(runs_dir) / task.run_id, task, settings, row)}


def run_metrics(folder: str | os.PathLike[str] | Location, task: RunTask,
                settings: RecoverySettings, row: Mapping[str, Any]) -> dict[str, Any]:
    """The failure metrics of a completed run folder: read from ``failure.json`` when it
    holds them for these ``settings``, else computed from the saved time series (Parquet,
    or the CSV of a folder written before) and saved."""
    import json

    folder = Location.of(folder)
    wanted = dataclasses.asdict(settings)
    path = folder / METRICS_FILE
    try:
        saved = json.loads(path.read_text())
        if saved.get("settings") == wanted and set(saved.get("metrics", {})) == set(
                METRIC_COLUMNS):
            return {k: (math.nan if v is None else v) for k, v in saved["metrics"].items()}
    except (OSError, ValueError):
        pass
    scenario = Scenario.from_dict(task.scenario, "")
    status = row.get("status")
    series = table_file(folder, TIMESERIES)
    if status == "error" or series is None:
        metrics: dict[str, Any] = dict.fromkeys(METRIC_COLUMNS, math.nan)
        metrics.update(outcome="error", recovered=False, diverged=False)
    else:
        ts = read_frame(series, columns=metric_columns_needed(scenario.n))
        metrics = failure_metrics(ts, scenario.failures, scenario.n, settings,
                                  diverged=status == "diverged", scenario=scenario)
    path.write_text(json_text({"settings": wanted, "metrics": metrics}))
    return metrics


@dataclasses.dataclass(frozen=True, eq=False)
class FailureResult:
    """What ``run_failure_study`` did: ``table`` (``FAILURE_COLUMNS``, the spec's order),
    ``out``, and the counts of runs ``computed`` now, ``skipped`` (complete before) and
    ``failed`` (computed now whose status is ``error``; a diverged run is a result)."""

    table: pd.DataFrame
    out: Path | Location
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
    data = io.BytesIO((Location.of(folder) / CSV).read_bytes())
    frame = pd.read_csv(data, dtype={"agents": str, "ropes": str})
    frame["error"] = ["" if not isinstance(v, str) else v for v in frame["error"]]
    return frame


def run_failure_study(spec: FailureSpec | str | os.PathLike[str],
                      out: str | os.PathLike[str] | Location, *, dask: Any = None,
                      jobs: int = 1, force: bool = False, progress: bool = True,
                      figures: bool = True, max_runs: int | None = None,
                      timeseries: str = "parquet",
                      storage_options: Mapping[str, Any] | None = None) -> FailureResult:
    """Run (or resume) the failure study ``spec`` into ``out``; see the module docstring.

    ``dask``, ``jobs``: where runs execute (``studies.batch.executors.make_executor``); ``force``:
    recompute complete runs; ``progress``: a tqdm bar on stderr; ``figures``: draw
    ``figures/`` at the end (``studies.plots.failure.write_failure_figures``); ``max_runs``:
    the most runs it may make (default ``studies.batch.runner.MAX_RUNS``); ``timeseries``:
    the runs' table format (``"parquet"`` or ``"csv"``); ``out``: a folder or any fsspec URL
    (``storage_options`` for its filesystem), as in ``studies.batch.sweep.run_sweep``.

    Raises
    ------
    ScenarioError
        for a bad spec, more runs than ``max_runs``, or a folder another batch holds.
    """
    check_format(timeseries)
    if not isinstance(spec, FailureSpec):
        spec = FailureSpec.from_toml(Path(spec))
    executor = make_executor(dask, jobs)
    count = spec.count()
    check_size(count, max_runs, "runs")
    duration = dict(spec.overrides).get("simulation.duration",
                                              spec.base.simulation.duration)
    announce(spec.name, count, duration, progress and count > 100)
    tasks = spec.runs()
    store = FolderStore(out, metric_names(), storage_options)
    runs_dir = store.runs_dir
    settings = spec.recovery
    batch = Batch(
        kind="failure", name=spec.name, tasks=tasks, work=execute_failure_run,
        args=(settings, timeseries), table=failure_table, table_file=CSV,
        error_row=lambda task, exc: {**failure_row(task, exc), "outcome": "error",
                                     "recovered": False, "diverged": False},
        failed=lambda row: row.get("status") == "error",
        resumed=lambda task, row: {**row, **run_metrics(runs_dir / task.run_id, task,
                                                        settings, row)},
        manifest={"spec": spec.to_dict(), "timeseries": timeseries,
                  "runs": [{"run_id": t.run_id, "allocator": t.allocator,
                            "allocator_label": t.allocator_label, "params": dict(t.params)}
                           for t in tasks]})
    result = run_batch(batch, store, executor, force=force, progress=progress)
    frame = result.table
    if figures and len(frame):
        from ..plots.failure import write_failure_figures

        with store.figures() as folder:
            write_failure_figures(folder, frame, runs_dir)
    return FailureResult(frame, store.out, result.computed, result.skipped, result.failed)


# the study's public names, wherever they are defined (``studies.failure.study`` held them all)
__all__ = ["CSV", "DEFAULT_MAX_TILT", "FAILURE_COLUMNS", "FOUND", "IDENTITY_COLUMNS", "KINDS",
           "METRICS_FILE", "METRIC_COLUMNS", "MIN_FLOOR", "MIN_SEPARATION", "FailureResult",
           "FailureSpec", "LimitChoice", "RecoverySettings", "ResponseChoice", "RopeChoice",
           "execute_failure_run", "failure_metrics", "failure_table", "gust_error_bound",
           "load_failure_table", "metric_columns_needed", "run_failure_study", "run_metrics"]
