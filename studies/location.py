"""Where results go: a local folder or any fsspec URL, behind one small class.

``Location.of(target)`` takes a local path (``results/gusts``), a ``file://`` URL, or any
URL fsspec knows (``s3://bucket/study``, ``memory://study``, ``gcs://...``) and gives a
``Location``: a filesystem and a path on it. Everything a study writes and reads (a run's
files, the manifest, the tables, the completion markers, the batch lock) goes through it:

- local paths are written atomically (``studies.files.atomic_path``: a temporary sibling
  renamed into place, the umask's mode), exactly as before;
- on an object store one ``write_bytes`` is one PUT, which the store makes visible whole or
  not at all, so a completion marker written last still means "everything before it is
  there";
- a ``Location`` pickles (its fsspec filesystem does), so a Dask worker on another machine
  writes to the same store directly: the cluster needs no shared disk.

Credentials and endpoints are the filesystem's own business: for S3, s3fs reads the usual
``AWS_*`` variables (``AWS_ENDPOINT_URL`` for a non-AWS store), or pass ``storage_options``.

    out = Location.of("s3://bucket/study")
    (out / "runs" / run_id / "done.json").write_text(text)
"""

from __future__ import annotations

import os
import posixpath
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .errors import ScenarioError
from .files import write_bytes, write_files


class Location:
    """A path on an fsspec filesystem (see the module docstring).

    Parameters
    ----------
    fs : fsspec.AbstractFileSystem
        The filesystem.
    path : str
        The path on it (no protocol; for a local filesystem an absolute path).
    """

    def __init__(self, fs: Any, path: str):
        self.fs = fs
        self.path = path.rstrip("/") or "/"

    @classmethod
    def of(cls, target: str | os.PathLike[str] | Location,
           storage_options: Mapping[str, Any] | None = None) -> Location:
        """The location of ``target``: a ``Location`` (returned as it is), a local path or
        an fsspec URL.

        Raises
        ------
        ScenarioError
            naming the URL, when no fsspec filesystem serves its protocol (or the package
            that does is not installed).
        """
        if isinstance(target, Location):
            return target
        import fsspec

        text = os.fspath(target)
        if not is_url(text):
            from fsspec.implementations.local import LocalFileSystem

            return cls(LocalFileSystem(), str(Path(text).absolute()))
        try:
            fs, path = fsspec.core.url_to_fs(text, **dict(storage_options or {}))
        except (ImportError, ValueError) as exc:
            raise ScenarioError("out", text, f"has no usable filesystem: {exc}") from exc
        return cls(fs, path)

    # -- naming --------------------------------------------------------------------------
    @property
    def is_local(self) -> bool:
        """Whether the filesystem is this machine's disk."""
        return "file" in _protocols(self.fs) or "local" in _protocols(self.fs)

    @property
    def in_process(self) -> bool:
        """Whether the filesystem lives in this process only (``memory://``): other
        processes, a pool's or a Dask cluster's, cannot see what is written there."""
        return "memory" in _protocols(self.fs)

    @property
    def local_path(self) -> Path | None:
        """The local path, or ``None`` on any other filesystem."""
        return Path(self.path) if self.is_local else None

    @property
    def url(self) -> str:
        """The location as the user would write it: a local path, or ``protocol://path``."""
        if self.is_local:
            return self.path
        return self.fs.unstrip_protocol(self.path)

    @property
    def name(self) -> str:
        return posixpath.basename(self.path)

    @property
    def parent(self) -> Location:
        return Location(self.fs, posixpath.dirname(self.path))

    def __truediv__(self, name: str) -> Location:
        return Location(self.fs, posixpath.join(self.path, str(name)))

    def __str__(self) -> str:
        return self.url

    def __repr__(self) -> str:
        return f"Location({self.url!r})"

    def __fspath__(self) -> str:
        if not self.is_local:
            raise TypeError(f"{self.url} is not a local path")
        return self.path

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Location) and other.url == self.url

    def __hash__(self) -> int:
        return hash(self.url)

    # -- files ---------------------------------------------------------------------------
    def write_bytes(self, data: bytes) -> Location:
        """Write the file whole: atomically on a local disk, one PUT on an object store."""
        if self.is_local:
            write_bytes(self.path, data)
        else:
            self.fs.pipe_file(self.path, bytes(data))
        return self

    def write_many(self, files: Mapping[str, bytes]) -> list[Location]:
        """Write the files ``{name: data}`` into this folder, each whole, the LAST one only
        once every other one is complete (a completion marker goes last). On a local disk
        all are written atomically and together (``studies.files.write_files``: fsynced at
        once, then renamed into place in order); on an object store one PUT each, all but
        the last issued together (``fsspec``'s ``pipe``), then the last. Returns their
        locations, in order."""
        where = [self / name for name in files]
        data = [bytes(value) for value in files.values()]
        if self.is_local:
            write_files({w.path: d for w, d in zip(where, data, strict=True)})
        elif where:
            if len(where) > 1:
                self.fs.pipe({w.path: d for w, d in zip(where[:-1], data[:-1], strict=True)})
            self.fs.pipe_file(where[-1].path, data[-1])
        return where

    def write_text(self, text: str) -> Location:
        return self.write_bytes(text.encode("utf-8"))

    def read_bytes(self) -> bytes:
        """The file's bytes (``FileNotFoundError`` when there is none)."""
        return self.fs.cat_file(self.path)

    def read_text(self) -> str:
        return self.read_bytes().decode("utf-8")

    def open(self, mode: str = "rb") -> Any:
        return self.fs.open(self.path, mode)

    def exists(self) -> bool:
        try:
            return bool(self.fs.exists(self.path))
        except OSError:
            return False

    def is_file(self) -> bool:
        try:
            return bool(self.fs.isfile(self.path))
        except OSError:
            return False

    def is_dir(self) -> bool:
        try:
            return bool(self.fs.isdir(self.path))
        except OSError:
            return False

    def size(self) -> int:
        """The file's size in bytes, 0 when it is missing."""
        try:
            info = self.fs.info(self.path)
        except (OSError, ValueError):
            return 0
        return int(info.get("size") or 0) if info.get("type") != "directory" else 0

    def remove(self) -> None:
        """Remove the file; nothing when it is missing."""
        try:
            self.fs.rm_file(self.path)
        except FileNotFoundError:
            pass
        except OSError:
            if self.exists():
                raise

    def mkdir(self) -> Location:
        """Create the folder (and its parents) on a filesystem that has folders."""
        self.fs.makedirs(self.path, exist_ok=True)
        return self

    def files(self) -> list[Location]:
        """The files directly in this folder (none when it is missing)."""
        try:
            entries = self.fs.ls(self.path, detail=True)
        except (FileNotFoundError, NotADirectoryError):
            return []
        return [Location(self.fs, e["name"]) for e in entries if e.get("type") == "file"]

    def glob(self, pattern: str) -> list[Location]:
        """The paths under this folder matching ``pattern`` (``runs/*/done.json``), sorted."""
        found = self.fs.glob(posixpath.join(self.path, pattern))
        return [Location(self.fs, p) for p in sorted(found)]

    def glob_sizes(self, pattern: str) -> dict[str, int]:
        """``{path: size in bytes}`` of the files under this folder matching ``pattern``,
        from one listing (no request per file on an object store)."""
        found = self.fs.glob(posixpath.join(self.path, pattern), detail=True)
        return {self.fs._strip_protocol(path): int(info.get("size") or 0)
                for path, info in found.items() if info.get("type", "file") == "file"}

    def invalidate(self) -> None:
        """Forget what the filesystem cached of this folder (object stores cache listings)."""
        invalidate = getattr(self.fs, "invalidate_cache", None)
        if invalidate is not None:
            invalidate(self.path)


def is_url(target: str | os.PathLike[str]) -> bool:
    """Whether ``target`` names a URL (``scheme://...``) rather than a local path."""
    text = os.fspath(target)
    scheme, sep, _ = text.partition("://")
    return bool(sep) and scheme.replace("+", "").replace("-", "").isalnum() and len(scheme) > 1


def _protocols(fs: Any) -> tuple[str, ...]:
    protocol = fs.protocol
    return (protocol,) if isinstance(protocol, str) else tuple(protocol)
