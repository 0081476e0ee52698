"""Where a batch keeps its files: ``FolderStore``, a local folder, behind a small interface.

The batch runner (``studies.batch.runner``) touches its output only through these methods,
so another store (Parquet tables, an fsspec URL) replaces this class, not the runner:

- ``runs_dir``: the folder the workers write ``<run_id>/`` into (they write their own files,
  marker last: ``studies.batch.worker``);
- ``marker(task)``: a run's verified completion marker, or ``None``; ``clear_marker``;
- ``write_table(name, frame)``: one result table (CSV, atomically);
- ``write_manifest`` / ``read_manifest``: ``manifest.json``;
- ``lock()``: a context manager holding the folder for one batch at a time.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from ..errors import ScenarioError
from ..files import write_csv
from .manifest import read_manifest, write_manifest
from .spec import RunTask
from .worker import MARKER, verified_marker

LOCK = ".squadlift.lock"
"""The lock file of a batch folder (``fcntl.flock``: released when its process ends, even by
``kill -9``)."""


class FolderStore:
    """A batch's output folder ``root``: ``manifest.json``, result tables, ``runs/<run_id>/``.

    Parameters
    ----------
    root : path
        The output folder (created when missing).
    metrics : sequence of str
        The metric names every marker must carry as numbers (``verified_marker``).
    """

    def __init__(self, root: str | os.PathLike[str], metrics: Sequence[str]):
        self.root = Path(root)
        self.runs_dir = self.root / "runs"
        self.metrics = tuple(metrics)

    def marker(self, task: RunTask) -> dict[str, Any] | None:
        """The row of ``task``'s completion marker when it verifies, else ``None``."""
        return verified_marker(task, self.runs_dir / task.run_id, self.metrics)

    def clear_marker(self, task: RunTask) -> None:
        (self.runs_dir / task.run_id / MARKER).unlink(missing_ok=True)

    def write_table(self, name: str, frame: pd.DataFrame) -> None:
        write_csv(self.root / name, frame)

    def write_manifest(self, manifest: dict[str, Any]) -> None:
        write_manifest(self.root, manifest)

    def read_manifest(self) -> dict[str, Any] | None:
        return read_manifest(self.root)

    @contextlib.contextmanager
    def lock(self) -> Iterator[None]:
        """Hold the folder for this batch.

        Raises
        ------
        ScenarioError
            naming the folder when another batch holds it.
        """
        import fcntl

        try:
            self.root.mkdir(parents=True, exist_ok=True)
            handle = open(self.root / LOCK, "a+", encoding="utf-8")  # noqa: SIM115
        except OSError as exc:
            raise ScenarioError("out", str(self.root), f"is not a writable folder: "
                                f"{exc.strerror or exc}") from exc
        with handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                handle.seek(0)
                holder = handle.read().strip() or "another process"
                raise ScenarioError("out", str(self.root), f"is in use by another batch "
                                    f"({holder}); wait for it to finish or use another "
                                    "folder") from None
            handle.seek(0)
            handle.truncate()
            handle.write(json.dumps({"pid": os.getpid()}))
            handle.flush()
            try:
                yield
            finally:
                fcntl.flock(handle, fcntl.LOCK_UN)
