"""One sweep run, executed where the work is (in-process, a pool process or a dask worker).

``execute_run(task, runs_dir)`` simulates ``task`` and writes ``runs_dir/<run_id>/`` itself,
so a parent that dies loses nothing finished: the ``SimulationResult`` files (see
``SimulationResult.to_csv``; for a divergence, the partial result), ``traceback.txt`` when
the run raised, and LAST the completion marker ``done.json`` holding the run's summary row.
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
from pathlib import Path
from typing import Any

import tomli_w

from ..errors import DivergenceError
from ..files import write_json, write_text
from ..loop.closed_loop import simulate
from ..scenario.model import Scenario
from .spec import RunTask, metric_names

MARKER = "done.json"
TRACEBACK = "traceback.txt"
STATUSES = ("ok", "diverged", "error")


def execute_run(task: RunTask, runs_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """Run ``task``, write its folder (marker last) and return its summary row."""
    folder = Path(runs_dir) / task.run_id
    clear_run(folder)
    result = None
    try:
        scenario = Scenario.from_dict(task.scenario, "")
        result = simulate(scenario, task.allocator)
        status, message = "ok", ""
    except DivergenceError as exc:
        result, status, message = exc.partial, "diverged", str(exc)
    except Exception as exc:  # noqa: BLE001 - a run that raises is recorded, not fatal
        status, message = "error", f"{type(exc).__name__}: {exc}"
        write_text(folder / TRACEBACK, traceback.format_exc())
    if result is not None:
        result.to_csv(folder)
    else:
        write_text(folder / "scenario.toml", tomli_w.dumps(task.scenario))
    summary = result.summary if result is not None else {}
    row = {**task.row(), "status": status, "error": message,
           **{name: summary.get(name, math.nan) for name in metric_names()}}
    write_json(folder / MARKER, row)
    return read_marker(folder) or row


def clear_run(folder: Path) -> None:
    """Remove the marker first, then every other file a previous attempt left."""
    (folder / MARKER).unlink(missing_ok=True)
    if folder.is_dir():
        for path in folder.iterdir():
            if path.is_file():
                path.unlink(missing_ok=True)
    folder.mkdir(parents=True, exist_ok=True)


def read_marker(folder: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The row in ``folder``'s completion marker, or ``None`` when the run is not complete
    (no marker, or one that cannot be read)."""
    try:
        row = json.loads((Path(folder) / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(row, dict) or row.get("status") not in STATUSES:
        return None
    return {k: (math.nan if v is None else v) for k, v in row.items()}


def failure_row(task: RunTask, exc: BaseException) -> dict[str, Any]:
    """The row of a run whose worker never returned (it died, or the executor failed): an
    ``"error"`` without a marker, so the next invocation retries it."""
    return {**task.row(), "status": "error",
            "error": f"{type(exc).__name__}: {exc}" or type(exc).__name__,
            **{name: math.nan for name in metric_names()}}


def split_finished(tasks: list[RunTask], runs_dir: Path, force: bool = False
                   ) -> tuple[dict[str, dict[str, Any]], list[RunTask]]:
    """``(rows of the runs already complete, by run id; the tasks still to run)``; with
    ``force`` nothing counts as complete."""
    rows: dict[str, dict[str, Any]] = {}
    todo: list[RunTask] = []
    for task in tasks:
        row = None if force else read_marker(runs_dir / task.run_id)
        if row is None:
            todo.append(task)
        else:
            rows[task.run_id] = row
    return rows, todo
