"""One sweep run, executed where the work is (in-process, a pool process or a dask worker).

``execute_run(task, runs_dir)`` simulates ``task`` and writes ``runs_dir/<run_id>/`` itself,
so a parent that dies loses nothing finished: the ``SimulationResult`` files (see
``SimulationResult.files``: Parquet tables, or CSV with ``timeseries="csv"``; for a
divergence, the partial result), ``traceback.txt`` when the run raised, and LAST the
completion marker ``done.json`` holding the run's summary row. On a local disk they are
written in one ``Location.write_many``: every file to a temporary sibling, all fsynced at
once (one wait for the disk per run, not one per file), then renamed into place with the
marker last, so a marker is only ever seen beside complete, durable files (a crash,
``kill -9`` or power loss before its rename leaves the run unmarked: it is computed again).
``runs_dir`` is a local folder or any fsspec location (``studies.location.Location``): a
Dask worker writes its run straight into the study's object store, the run's files first
and the marker's PUT after them, which is the run's completion.
It returns that row as read back from the marker (so a row is the same whether it was just
computed or read on resume). Row: ``RunTask.row()``, ``status`` (``"ok"``, ``"diverged"``,
``"error"``), ``error`` (the message, ``""`` when ok), then every summary metric
(``sweep_spec.metric_names()``; NaN, written as null, when the run has none).
"""

from __future__ import annotations

import json
import math
import os
import traceback
from collections.abc import Sequence
from typing import Any

# fsspec and pyarrow.parquet: what saving a run needs, imported with this module (on a Dask
# worker: when it first unpickles a task) rather than inside the worker's first run
import fsspec  # noqa: F401
import pyarrow.parquet  # noqa: F401
import tomli_w

from ..errors import DivergenceError
from ..files import json_text
from ..location import Location
from ..loop.closed_loop import simulate
from ..loop.run_files import TIMESERIES, check_format, table_file
from ..scenario.model import Scenario
from .spec import RunTask, metric_names

MARKER = "done.json"
TRACEBACK = "traceback.txt"
STATUSES = ("ok", "diverged", "error")


def execute_run(task: RunTask, runs_dir: str | os.PathLike[str] | Location,
                timeseries: str = "parquet") -> dict[str, Any]:
    """Run ``task``, write its folder (marker last) and return its summary row.

    ``timeseries``: the format of the run's tables (``"parquet"`` or ``"csv"``)."""
    check_format(timeseries)
    folder = Location.of(runs_dir) / task.run_id
    clear_run(folder)
    result = None
    files: dict[str, bytes] = {}
    try:
        scenario = Scenario.from_dict(task.scenario, "")
        result = simulate(scenario, task.allocator)
        status, message = "ok", ""
    except DivergenceError as exc:
        result, status, message = exc.partial, "diverged", str(exc)
    except Exception as exc:  # noqa: BLE001 - a run that raises is recorded, not fatal
        status, message = "error", f"{type(exc).__name__}: {exc}"
        files[TRACEBACK] = traceback.format_exc().encode("utf-8")
    if result is not None:
        files.update(result.files(timeseries))
    else:
        files["scenario.toml"] = tomli_w.dumps(task.scenario).encode("utf-8")
    summary = result.summary if result is not None else {}
    row = {**task.row(), "status": status, "error": message,
           **{name: summary.get(name, math.nan) for name in metric_names()}}
    files[MARKER] = json_text(row).encode("utf-8")
    folder.write_many(files)  # the marker last: renamed (or PUT) once the rest is there
    return read_marker(folder) or row


def clear_run(folder: str | os.PathLike[str] | Location) -> None:
    """Remove the marker first, then every other file a previous attempt left."""
    folder = Location.of(folder)
    (folder / MARKER).remove()
    folder.invalidate()
    for path in folder.files():
        path.remove()
    if folder.is_local:
        folder.mkdir()


def read_marker(folder: str | os.PathLike[str] | Location) -> dict[str, Any] | None:
    """The row in ``folder``'s completion marker, or ``None`` when the run is not complete
    (no marker, or one that cannot be read)."""
    try:
        row = json.loads((Location.of(folder) / MARKER).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(row, dict) or row.get("status") not in STATUSES:
        return None
    return {k: (math.nan if v is None else v) for k, v in row.items()}


def verified_marker(task: RunTask, folder: str | os.PathLike[str] | Location,
                    metrics: Sequence[str] | None = None) -> dict[str, Any] | None:
    """The row of ``folder``'s marker when it is ``task``'s finished run, else ``None`` (the
    run is computed again). It must name ``task.run_id``, carry ``task``'s parameters
    (allocator, seed, swept values) exactly, hold a number or null for every metric (of
    ``metrics``, default ``metric_names()``), and its run files must be there: for ``ok``
    and ``diverged`` a non-empty time series (``timeseries.parquet``, or ``timeseries.csv``
    of a folder written before) and a ``summary.json`` whose metrics are the marker's; for
    ``error`` the ``traceback.txt`` (or, when the run never built a scenario,
    ``scenario.toml``)."""
    folder = Location.of(folder)
    row = read_marker(folder)
    if row is None or row.get("run_id") != task.run_id:
        return None
    for key, value in _plain_json(task.row()).items():
        if not _same(row.get(key), value):
            return None
    names = metric_names() if metrics is None else metrics
    for name in names:
        value = row.get(name, math.nan)
        if isinstance(value, bool) or not isinstance(value, int | float):
            return None
    if row["status"] == "error":
        ok = any(_non_empty(folder / name) for name in (TRACEBACK, "scenario.toml"))
        return row if ok else None
    folder.invalidate()  # an object store's cached listing may predate the run
    series = table_file(folder, TIMESERIES)
    if series is None or not _non_empty(series):
        return None
    try:
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(summary, dict):
        return None
    for name in names:
        saved = summary.get(name)
        if not _same(row.get(name), math.nan if saved is None else saved):
            return None
    return row


def _plain_json(values: dict[str, Any]) -> dict[str, Any]:
    """``values`` as a marker holds them after its JSON round trip (tuples as lists, NaN as
    null, read back as NaN)."""
    text = json.dumps(_nan_to_none(values))
    return {k: (math.nan if v is None else v) for k, v in json.loads(text).items()}


def _nan_to_none(value: Any) -> Any:
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, dict):
        return {k: _nan_to_none(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_nan_to_none(v) for v in value]
    return value


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b or (
        isinstance(a, int | float) and isinstance(b, int | float)
        and not isinstance(a, bool) and not isinstance(b, bool) and a == b)


def _non_empty(path: Location) -> bool:
    return path.size() > 0


def failure_row(task: RunTask, exc: BaseException) -> dict[str, Any]:
    """The row of a run whose worker never returned (it died, or the executor failed): an
    ``"error"`` without a marker, so the next invocation retries it."""
    return {**task.row(), "status": "error",
            "error": f"{type(exc).__name__}: {exc}" or type(exc).__name__,
            **{name: math.nan for name in metric_names()}}


def split_finished(tasks: list[RunTask], runs_dir: str | os.PathLike[str] | Location,
                   force: bool = False
                   ) -> tuple[dict[str, dict[str, Any]], list[RunTask]]:
    """``(rows of the runs already complete, by run id; the tasks still to run)``; with
    ``force`` nothing counts as complete."""
    rows: dict[str, dict[str, Any]] = {}
    todo: list[RunTask] = []
    for task in tasks:
        row = None if force else read_marker(Location.of(runs_dir) / task.run_id)
        if row is None:
            todo.append(task)
        else:
            rows[task.run_id] = row
    return rows, todo
