"""Where a batch keeps its files: ``FolderStore``, a local folder or any fsspec URL.

The batch runner (``studies.batch.runner``) touches its output only through these methods:

- ``runs_dir``: the ``Location`` the workers write ``<run_id>/`` into (they write their own
  files, marker last: ``studies.batch.worker``); it pickles, so a Dask worker on another
  machine writes straight into the same object store;
- ``marker(task)``: a run's verified completion marker, or ``None``; ``clear_marker``;
- ``write_table(name, frame, manifest=None)``: one result table (CSV, in one piece),
  and ``manifest.json`` with it when given;
- ``write_manifest`` / ``read_manifest``: ``manifest.json``;
- ``lock()``: a context manager holding the folder for one batch at a time;
- ``figures()``: a local folder to draw the figures in (``figures/`` itself, or a temporary
  one uploaded to the store afterwards).

The root is a local path (as before) or a URL (``s3://bucket/study``, ``memory://study``,
``file:///abs/path``; see ``studies.location``). Everything is read back through the same
filesystem, so resuming works the same on an object store as on a disk.

The lock: on a local disk ``fcntl.flock`` of ``.squadlift.lock`` (released when its process
ends, even by ``kill -9``). An object store has no locks, so there ``.squadlift.lock`` is a
lease: the holder's host, pid and a time it renews every ``LEASE / 3`` seconds. Another
batch is refused while the lease is fresh; a lease not renewed for ``LEASE`` seconds, or held
by a process of this host that no longer exists (a batch killed here), is free.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import tempfile
import threading
import time
import uuid
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from ..errors import ScenarioError
from ..files import json_text
from ..location import Location
from .manifest import MANIFEST
from .spec import RunTask
from .worker import MARKER, verified_marker

LOCK = ".squadlift.lock"
"""The lock file of a batch folder."""

LEASE = 60.0
"""Seconds an object store's lock lease stays valid without being renewed."""


class FolderStore:
    """A batch's output folder ``root``: ``manifest.json``, result tables, ``runs/<run_id>/``.

    Parameters
    ----------
    root : path, URL or Location
        The output folder (created when missing on a local disk), or any fsspec URL.
    metrics : sequence of str
        The metric names every marker must carry as numbers (``verified_marker``).
    storage_options : mapping, optional
        Passed to fsspec for a URL (for example ``{"endpoint_url": ...}`` for s3fs).
    lease : float
        Seconds of an object store's lock lease (see the module docstring).
    """

    def __init__(self, root: str | os.PathLike[str] | Location, metrics: Sequence[str],
                 storage_options: Mapping[str, Any] | None = None, lease: float = LEASE):
        self.root = Location.of(root, storage_options)
        self.runs_dir = self.root / "runs"
        self.metrics = tuple(metrics)
        self.lease = float(lease)

    @property
    def out(self) -> Path | Location:
        """The root as a ``Path`` on a local disk, else its ``Location``."""
        return self.root.local_path or self.root

    def marker(self, task: RunTask) -> dict[str, Any] | None:
        """The row of ``task``'s completion marker when it verifies, else ``None``."""
        return verified_marker(task, self.runs_dir / task.run_id, self.metrics)

    def clear_marker(self, task: RunTask) -> None:
        (self.runs_dir / task.run_id / MARKER).remove()

    def write_table(self, name: str, frame: pd.DataFrame,
                    manifest: dict[str, Any] | None = None) -> None:
        """Write the table ``name`` (CSV); with ``manifest``, ``manifest.json`` too, after
        it, in one ``Location.write_many`` (on a local disk: fsynced together)."""
        files = {name: frame.to_csv(index=False).encode("utf-8")}
        if manifest is not None:
            files[MANIFEST] = json_text(manifest).encode("utf-8")
        self.root.write_many(files)

    def write_manifest(self, manifest: dict[str, Any]) -> None:
        (self.root / MANIFEST).write_text(json_text(manifest))

    def read_manifest(self) -> dict[str, Any] | None:
        try:
            return json.loads((self.root / MANIFEST).read_text())
        except (OSError, ValueError):
            return None

    @contextlib.contextmanager
    def figures(self) -> Iterator[Path]:
        """A local folder for ``figures/``: the folder itself on a local disk; otherwise a
        temporary one whose files are uploaded under ``figures/`` when the block ends."""
        if self.root.is_local:
            yield Path(self.root.path) / "figures"
            return
        with tempfile.TemporaryDirectory(prefix="squadlift-figures-") as tmp:
            yield Path(tmp)
            for path in sorted(Path(tmp).rglob("*")):
                if path.is_file():
                    target = self.root / "figures" / path.relative_to(tmp).as_posix()
                    target.write_bytes(path.read_bytes())

    @contextlib.contextmanager
    def lock(self) -> Iterator[None]:
        """Hold the folder for this batch.

        Raises
        ------
        ScenarioError
            naming the folder when another batch holds it.
        """
        if self.root.is_local:
            with _flock(Path(self.root.path)):
                yield
        else:
            with _Lease(self.root / LOCK, self.lease):
                yield


@contextlib.contextmanager
def _flock(root: Path) -> Iterator[None]:
    import fcntl

    try:
        root.mkdir(parents=True, exist_ok=True)
        handle = open(root / LOCK, "a+", encoding="utf-8")  # noqa: SIM115
    except OSError as exc:
        raise ScenarioError("out", str(root), f"is not a writable folder: "
                            f"{exc.strerror or exc}") from exc
    with handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            raise ScenarioError("out", str(root), f"is in use by another batch "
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


class _Lease:
    """The lock of a folder on an object store: a renewed lease (see the module docstring)."""

    def __init__(self, path: Location, lease: float):
        self.path, self.lease = path, lease
        self.owner = uuid.uuid4().hex
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def _record(self) -> dict[str, Any]:
        return {"owner": self.owner, "host": socket.gethostname(), "pid": os.getpid(),
                "renewed": time.time(), "lease": self.lease}

    def _read(self) -> dict[str, Any] | None:
        try:
            held = json.loads(self.path.read_text())
        except (OSError, ValueError):
            return None
        return held if isinstance(held, dict) else None

    def _refuse(self, held: dict[str, Any]) -> ScenarioError:
        age = time.time() - float(held.get("renewed", 0.0))
        return ScenarioError("out", str(self.path.parent), (
            f"is in use by another batch (pid {held.get('pid')} on {held.get('host')}, "
            f"lease renewed {age:.0f} s ago); wait for it to finish, use another folder, "
            f"or wait {self.lease:g} s after it stopped"))

    def __enter__(self) -> _Lease:
        held = self._read()
        if held is not None and held.get("owner") != self.owner and _alive(held):
            raise self._refuse(held)
        try:
            self.path.write_text(json.dumps(self._record()))
        except OSError as exc:
            raise ScenarioError("out", str(self.path.parent),
                                f"is not writable: {exc}") from exc
        time.sleep(0.1)  # two batches starting together: the last write wins, once
        held = self._read()
        if held is None or held.get("owner") != self.owner:
            raise self._refuse(held or {})
        self._thread = threading.Thread(target=self._renew, name="squadlift-lease",
                                        daemon=True)
        self._thread.start()
        return self

    def _renew(self) -> None:
        while not self._stop.wait(self.lease / 3):
            with contextlib.suppress(OSError):
                self.path.write_text(json.dumps(self._record()))

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        held = self._read()
        if held is not None and held.get("owner") == self.owner:
            with contextlib.suppress(OSError):
                self.path.remove()


def _alive(held: dict[str, Any]) -> bool:
    """Whether the lease ``held`` still holds: renewed within its lease, and not by a
    process of this host that has ended."""
    try:
        renewed, lease = float(held["renewed"]), float(held.get("lease", LEASE))
    except (KeyError, TypeError, ValueError):
        return False
    if time.time() - renewed > lease:
        return False
    if held.get("host") == socket.gethostname():
        try:
            pid = int(held.get("pid", 0))
            if pid <= 0:
                return False
            os.kill(pid, 0)  # signal 0: only asks whether the process exists
        except ProcessLookupError:
            return False
        except (PermissionError, TypeError, ValueError, OverflowError):
            return True
    return True


__all__ = ["LEASE", "LOCK", "FolderStore"]
