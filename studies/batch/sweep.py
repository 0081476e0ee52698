"""Sweeps: many runs (scenario points x seeds x allocators), resumable, in parallel.

    result = run_sweep("examples/gust_sweep.toml", "results/gusts", jobs=2)
    result.summary            # one row per run (see below); also out/summary.csv
    result.computed, result.skipped, result.failed

The spec (``studies.batch.spec.SweepSpec``: TOML or built in Python) is expanded and every
run's scenario validated before anything runs. The output folder:

- ``manifest.json``: the spec, versions, git commit, time and every run with its parameters
  (``studies.batch.manifest``), written before the first run and completed at the end;
- ``summary.csv``: one tidy row per run, in the spec's order: ``run_id``, ``allocator`` (as
  written), ``allocator_label`` (canonical), ``seed``, each swept parameter (its dotted name),
  ``status`` (``ok`` / ``diverged`` / ``error``), ``error`` (the message) and every summary
  metric (``sweep_spec.metric_names()``; ``TIMING_METRICS`` measure the machine). Refreshed
  as runs complete (at most every ``REFRESH`` seconds) and at the end;
- ``runs/<run_id>/``: the run's files (``timeseries.parquet``, ``adaptive_weights.parquet``,
  or their CSV with ``timeseries="csv"``), the completion marker ``done.json`` last
  (``studies.batch.worker``); ``studies.dataset.read_study`` reads every run's time series
  as one table, with the run's parameters as columns;
- ``figures/``: each metric of the spec against each swept parameter, per allocator.

The loop is ``studies.batch.runner.run_batch``, shared with the failure study. Resuming:
runs whose marker verifies (its run id, parameters, numeric metrics and run files:
``worker.verified_marker``) are read, not recomputed (``force=True`` recomputes them all),
so running a sweep again after Ctrl-C or ``kill -9`` computes only what is missing. A run
that raises is recorded as ``error`` (its traceback in ``runs/<id>/traceback.txt``) and the
sweep goes on; a ``DivergenceError`` is ``diverged``, with the partial run's metrics. A
worker that dies is an ``error`` without a marker (retried next time). On Ctrl-C the work
not started is cancelled, ``summary.csv`` is written with what finished, and
``KeyboardInterrupt`` propagates (``squadlift sweep`` exits 130).

Where runs execute (``studies.batch.executors``): ``jobs=1`` in this process; ``jobs=N`` in N local
processes; ``dask="local"`` on a LocalCluster of ``jobs`` single-threaded workers; ``dask=
"tcp://host:8786"`` (or a ``distributed.Client``) on a running cluster. The same worker
function (``worker.execute_run``) runs in every case and writes its run's files itself.
``out`` is a local folder or any fsspec URL (``s3://bucket/study``, ``memory://study``;
``storage_options`` go to fsspec): the workers then write to the store directly, so a
cluster needs no shared disk, and resuming reads the markers back from the store. A second
batch on a folder that one is using is refused (``store.FolderStore.lock``). More than
``spec.MAX_RUNS`` runs are refused unless ``max_runs`` allows them.
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from ..errors import ScenarioError
from ..location import Location
from ..loop.run_files import check_format
from .executors import make_executor
from .manifest import read_manifest
from .runner import REFRESH, Batch, announce, check_size, run_batch
from .spec import TIMING_METRICS, SweepSpec, metric_names
from .store import FolderStore
from .worker import execute_run, failure_row

SUMMARY = "summary.csv"

__all__ = ["REFRESH", "SUMMARY", "TIMING_METRICS", "SweepResult", "SweepSpec",
           "load_summary", "run_sweep", "summary_columns", "summary_frame"]


@dataclass(frozen=True, eq=False)
class SweepResult:
    """What ``run_sweep`` did: ``summary`` (every run's row, the spec's order), ``out``, and
    the counts of runs ``computed`` now, ``skipped`` (complete before) and ``failed``
    (computed now with status ``error`` or ``diverged``)."""

    summary: pd.DataFrame
    out: Path | Location
    computed: int
    skipped: int
    failed: int


def summary_columns(parameters: Iterable[str]) -> list[str]:
    """``summary.csv``'s columns, in order."""
    return ["run_id", "allocator", "allocator_label", "seed", *parameters, "status", "error",
            *metric_names()]


def summary_frame(rows: Iterable[dict[str, Any]], parameters: Iterable[str]) -> pd.DataFrame:
    """The tidy table of ``rows`` (columns ``summary_columns(parameters)``)."""
    columns = summary_columns(parameters)
    frame = pd.DataFrame([{c: row.get(c, math.nan) for c in columns} for row in rows],
                         columns=columns)
    frame["error"] = _messages(frame["error"])
    return frame


def load_summary(folder: str | os.PathLike[str]) -> pd.DataFrame:
    """``summary.csv`` of a sweep folder (error messages as strings, empty when ok)."""
    frame = pd.read_csv(io.BytesIO((Location.of(folder) / SUMMARY).read_bytes()))
    if "error" in frame:
        frame["error"] = _messages(frame["error"])
    return frame


def _messages(column: pd.Series) -> list[str]:
    """Error messages as strings, ``""`` for none (CSV reads an empty one as NaN)."""
    return ["" if isinstance(v, float) and math.isnan(v) else str(v) for v in column]


def run_sweep(spec: SweepSpec | str | os.PathLike[str],
              out: str | os.PathLike[str] | Location, *, dask: Any = None, jobs: int = 1,
              force: bool = False, progress: bool = True, figures: bool = True,
              max_runs: int | None = None, timeseries: str = "parquet",
              storage_options: Mapping[str, Any] | None = None) -> SweepResult:
    """Run (or resume) the sweep ``spec`` into ``out``; see the module docstring.

    ``spec``: a ``SweepSpec`` or a spec file; ``dask``: ``None``, ``"local"``, a scheduler
    address or a ``distributed.Client``; ``jobs``: worker processes (``dask=None`` or
    ``"local"``; 1 = serial in-process); ``force``: recompute complete runs; ``progress``: a
    tqdm bar on stderr (shown after one second); ``figures``: draw ``figures/`` at the end;
    ``max_runs``: the most runs it may make (default ``runner.MAX_RUNS``); ``timeseries``:
    the runs' table format (``"parquet"`` or ``"csv"``); ``out``: a folder or fsspec URL,
    ``storage_options`` its filesystem's options. ``SweepResult.out`` is a ``Path`` for a
    local folder, else the ``Location``.

    Raises
    ------
    ScenarioError
        for a bad spec, more runs than ``max_runs``, a bad ``timeseries`` or ``out``, or a
        folder another batch holds.
    """
    check_format(timeseries)
    if not isinstance(spec, SweepSpec):
        spec = SweepSpec.from_toml(Path(spec), max_runs=max_runs)
    executor = make_executor(dask, jobs)  # validates jobs / dask before anything runs
    count = spec.count()
    check_size(count, spec.max_runs if max_runs is None else max_runs,
               "grid" if spec.mode == "grid" else "samples")
    duration = dict(spec.overrides).get("simulation.duration",
                                              spec.base.simulation.duration)
    announce(spec.name, count, duration, progress and count > 100)
    tasks = spec.runs()
    store = FolderStore(out, metric_names(), storage_options)
    parameters = list(spec.parameters)
    batch = Batch(
        kind="sweep", name=spec.name, tasks=tasks, work=execute_run, args=(timeseries,),
        table=lambda rows: summary_frame(rows, parameters), table_file=SUMMARY,
        error_row=failure_row, failed=lambda row: row.get("status") != "ok",
        manifest={"spec": spec.to_dict(), "parameters": parameters,
                  "metrics": list(spec.metrics), "timeseries": timeseries,
                  "runs": [{"run_id": t.run_id, "allocator": t.allocator,
                            "allocator_label": t.allocator_label, "seed": t.seed,
                            "params": dict(t.params)} for t in tasks]})
    result = run_batch(batch, store, executor, force=force, progress=progress)
    summary = result.table
    if figures and len(summary):
        from ..plots.sweep import write_sweep_figures

        with store.figures() as folder:
            write_sweep_figures(folder, summary, parameters, spec.metrics)
    return SweepResult(summary, store.out, result.computed, result.skipped, result.failed)


def sweep_folder_figures(folder: str | os.PathLike[str]) -> list[Path]:
    """Redraw ``figures/`` of a sweep folder from its ``summary.csv`` and manifest."""
    from ..plots.sweep import write_sweep_figures

    src = Path(folder)
    summary = load_summary(src)
    manifest = read_manifest(src) or {}
    parameters = manifest.get("parameters")
    if parameters is None:  # the columns between seed and status
        cols = list(summary.columns)
        if "seed" not in cols or "status" not in cols:
            raise ScenarioError("RESULT_DIR", str(src), f"{SUMMARY} is not a sweep summary")
        parameters = cols[cols.index("seed") + 1:cols.index("status")]
    metrics = manifest.get("metrics") or list(SweepSpec().metrics)
    return write_sweep_figures(src / "figures", summary, parameters, metrics)
