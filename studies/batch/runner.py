"""One resumable batch runner for sweeps and failure studies.

A study hands ``run_batch`` a ``Batch``: its tasks (``RunTask``, each with a run id), the
worker function that computes one task's row where the work is, how rows become its table,
and what its manifest adds. The runner does the rest, the same for every study:

- the folder lock (``FolderStore.lock``): a second batch on the same folder is refused;
- resume: a task whose completion marker verifies (``worker.verified_marker``: its run id,
  its parameters, numeric metrics, its run files) is read, not recomputed; ``force``
  removes every marker first and recomputes everything;
- executors (``executors.make_executor``): serial, local processes, dask.distributed;
- progress (a tqdm bar on stderr after one second), the table refreshed at most every
  ``REFRESH`` seconds as runs complete, and ``manifest.json`` written before the first run
  and completed at the end with ``finished``, ``interrupted``, ``computed``, ``skipped`` and
  ``failed``;
- Ctrl-C: work not started is cancelled, runs that finished meanwhile are collected from
  their markers, the table and the manifest are written, and ``KeyboardInterrupt``
  propagates; ``kill -9`` loses nothing finished either (each worker writes its own run,
  marker last), and its lock goes with its process.
"""

from __future__ import annotations

import contextlib
import math
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from ..errors import ScenarioError
from .manifest import build_manifest, now
from .spec import MAX_RUNS, RunTask, check_size  # noqa: F401  (re-exported)
from .store import FolderStore

REFRESH = 1.0
"""Seconds between two refreshes of the table while runs complete."""


@dataclass(frozen=True, eq=False)
class Batch:
    """What a study supplies to ``run_batch``.

    Parameters
    ----------
    kind : str
        ``"sweep"`` or ``"failure"`` (the manifest's ``kind``).
    name : str
        The label of the progress bar.
    tasks : sequence of RunTask
        Every run, in the table's order.
    work : callable
        ``work(task, runs_dir, *args) -> row``, run by the executor (picklable);
        ``runs_dir`` is the store's ``Location`` (a local folder or any fsspec URL).
    table : callable
        ``table(rows) -> DataFrame``: the study's table of finished rows, in order.
    table_file : str
        The table's file name in the folder (``summary.csv``, ``failure.csv``).
    error_row : callable
        ``error_row(task, exc) -> row`` for a run whose worker never returned.
    failed : callable
        ``failed(row) -> bool``: whether a computed row counts as failed.
    resumed : callable, optional
        ``resumed(task, row) -> row``: completes a row read from a marker (default: as is).
    args : tuple
        Extra arguments of ``work``.
    manifest : dict
        What the study adds to ``manifest.json``.
    """

    kind: str
    name: str
    tasks: Sequence[RunTask]
    work: Callable[..., dict[str, Any]]
    table: Callable[[Iterable[dict[str, Any]]], pd.DataFrame]
    table_file: str
    error_row: Callable[[RunTask, BaseException], dict[str, Any]]
    failed: Callable[[dict[str, Any]], bool]
    resumed: Callable[[RunTask, dict[str, Any]], dict[str, Any]] | None = None
    args: tuple[Any, ...] = ()
    manifest: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class BatchResult:
    """What ``run_batch`` did: ``table`` (every finished run, the tasks' order) and the
    counts of runs ``computed`` now, ``skipped`` (complete before) and ``failed``."""

    table: pd.DataFrame
    computed: int
    skipped: int
    failed: int


def announce(name: str, count: int, simulated: float, enabled: bool) -> None:
    """Say at once how large a batch is, before its scenarios are expanded and checked."""
    if enabled:
        print(f"{name}: {count} runs, {count * simulated:.4g} s of flight to simulate "
              f"({simulated:g} s each); checking every run's scenario", file=sys.stderr)


def run_batch(batch: Batch, store: FolderStore, executor: Any, *, force: bool = False,
              progress: bool = True) -> BatchResult:
    """Run (or resume) ``batch`` into ``store`` on ``executor``; see the module docstring.

    Raises
    ------
    ScenarioError
        when another batch holds the folder, or the folder is ``memory://`` (one process's
        memory) and the executor runs elsewhere.
    KeyboardInterrupt
        after the finished runs are saved (Ctrl-C).
    """
    from .executors import SerialExecutor

    if store.root.in_process and not isinstance(executor, SerialExecutor):
        raise ScenarioError("out", str(store.root), "lives in this process's memory, which "
                            f"{executor.description} cannot reach: use jobs=1 (serial) or "
                            "a shared location (a folder, s3://...)")
    tasks = list(batch.tasks)
    with store.lock():
        rows: dict[str, dict[str, Any]] = {}
        todo: list[RunTask] = []
        for task in tasks:
            row = None if force else store.marker(task)
            if row is None:
                todo.append(task)
            else:
                rows[task.run_id] = _resumed(batch, task, row)
        skipped = len(tasks) - len(todo)
        manifest = build_manifest(batch.kind, **batch.manifest,
                                  executor=executor.description, force=force,
                                  total=len(tasks))
        writer = _TableWriter(store, batch, tasks)
        counts = {"computed": 0, "failed": 0}
        bar = _progress_bar(len(todo), batch.name, progress)
        try:
            # connect (or start the cluster) before writing anything; nothing to do, none
            with executor if todo else contextlib.nullcontext():
                for task in todo:
                    store.clear_marker(task)
                writer.write(rows, manifest)
                done = (executor.map_unordered(batch.work, todo, store.runs_dir,
                                               *batch.args) if todo else ())
                for task, row, exc in done:
                    if exc is not None or not isinstance(row, dict):
                        row = batch.error_row(task, exc or RuntimeError(
                            "the worker returned no row"))
                    rows[task.run_id] = row
                    counts["computed"] += 1
                    counts["failed"] += bool(batch.failed(row))
                    writer.maybe_write(rows)
                    bar.update(1)
                    if counts["failed"]:
                        bar.set_postfix(failed=counts["failed"], refresh=False)
        except KeyboardInterrupt:
            for task in todo:  # runs that finished while the parent was being interrupted
                if task.run_id not in rows and (row := store.marker(task)) is not None:
                    rows[task.run_id] = _resumed(batch, task, row)
            writer.write(rows, _finished(manifest, counts, skipped, interrupted=True))
            raise
        finally:
            bar.close()
        table = writer.write(rows, _finished(manifest, counts, skipped, interrupted=False))
    return BatchResult(table, counts["computed"], skipped, counts["failed"])


def _resumed(batch: Batch, task: RunTask, row: dict[str, Any]) -> dict[str, Any]:
    return row if batch.resumed is None else batch.resumed(task, row)


def _finished(manifest: dict[str, Any], counts: dict[str, int], skipped: int,
              interrupted: bool) -> dict[str, Any]:
    return {**manifest, "finished": now(), "interrupted": interrupted, **counts,
            "skipped": skipped}


class _TableWriter:
    """Writes the batch's table in the tasks' order (finished runs only), throttled."""

    def __init__(self, store: FolderStore, batch: Batch, tasks: list[RunTask]):
        self.store, self.batch, self.order = store, batch, [t.run_id for t in tasks]
        self.last = -math.inf

    def write(self, rows: dict[str, dict[str, Any]],
              manifest: dict[str, Any] | None = None) -> pd.DataFrame:
        """The table of ``rows`` (and ``manifest.json`` after it, when given)."""
        frame = self.batch.table(rows[r] for r in self.order if r in rows)
        self.store.write_table(self.batch.table_file, frame, manifest)
        self.last = time.monotonic()
        return frame

    def maybe_write(self, rows: dict[str, dict[str, Any]]) -> None:
        if time.monotonic() - self.last >= REFRESH:
            self.write(rows)


def _progress_bar(total: int, name: str, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, desc=name, unit="run", file=sys.stderr, disable=not enabled,
                delay=1.0, dynamic_ncols=True)
