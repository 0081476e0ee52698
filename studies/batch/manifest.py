"""``manifest.json``: what produced a result folder, so a table can be traced to its inputs.

Every folder that ``squadlift run``, ``compare`` and ``sweep`` write holds one. It records
``kind`` (``"run"``, ``"compare"``, ``"sweep"``), ``created`` (UTC, ISO 8601), the command
line, the versions of squadlift and of the packages that change numbers (``VERSIONED``) and
of Python, the platform, and ``git`` (the commit, and whether tracked files differ from it)
when the package is imported from a git checkout; the caller adds the inputs (scenario,
allocators, sweep spec, runs).

    manifest = build_manifest("run", scenario=scenario.to_dict(), allocator="socp")
    write_manifest(folder, manifest)
"""

from __future__ import annotations

import datetime
import functools
import os
import platform
import subprocess
import sys
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from ..files import write_json

VERSIONED = ("squadlift", "numpy", "scipy", "pandas", "cvxpy", "clarabel", "osqp", "daqp",
             "qpsolvers", "dask", "distributed", "matplotlib")
"""The distributions whose versions a manifest records (``None`` when not installed)."""

MANIFEST = "manifest.json"


@functools.cache
def package_version() -> str:
    """squadlift's installed version (``0+unknown`` from a source tree never installed).
    Read once per process (every run id holds it), like ``versions``."""
    try:
        return version("squadlift")
    except PackageNotFoundError:
        return "0+unknown"


def versions() -> dict[str, str | None]:
    """``{distribution: version}`` for ``VERSIONED``, plus ``python`` (a new dict each call,
    read once per process: the versions of what this process has loaded)."""
    return dict(_versions())


@functools.cache
def _versions() -> dict[str, str | None]:
    out: dict[str, str | None] = {}
    for name in VERSIONED:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    out["python"] = platform.python_version()
    return out


def git_info(source: Path | None = None) -> dict[str, Any] | None:
    """``{"commit": sha, "dirty": bool}`` when ``source`` (default: this package's parent
    folder) is the top of a git checkout that tracks ``studies/__init__.py``; else ``None``.

    Read-only: ``rev-parse`` and ``status`` with ``GIT_OPTIONAL_LOCKS=0`` (no index refresh).
    """
    root = (source or Path(__file__).resolve().parent.parent).resolve()
    env = dict(os.environ, GIT_OPTIONAL_LOCKS="0")

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", "-C", str(root), *args], capture_output=True,
                                  text=True, timeout=10, env=env, check=False)
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout.strip() if done.returncode == 0 else None

    top = git("rev-parse", "--show-toplevel")
    if top is None or Path(top).resolve() != root:
        return None  # not a checkout, or a site-packages copy that merely sits inside one
    if git("ls-files", "--error-unmatch", "studies/__init__.py") is None:
        return None
    commit = git("rev-parse", "HEAD")
    if commit is None:
        return None
    status = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": bool(status) if status is not None else None}


def now() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return datetime.datetime.now(datetime.UTC).replace(microsecond=0).isoformat()


def build_manifest(kind: str, *, argv: list[str] | None = None, **content: Any) -> dict[str, Any]:
    """The manifest of a ``kind`` folder; ``content`` (the inputs) is merged in last."""
    return {
        "kind": kind,
        "created": now(),
        "command": list(sys.argv if argv is None else argv),
        "versions": versions(),
        "git": git_info(),
        "platform": {"system": platform.platform(), "machine": platform.machine(),
                     "cpus": os.cpu_count()},
        **content,
    }


def write_manifest(folder: str | os.PathLike[str], manifest: dict[str, Any]) -> Path:
    """Write ``folder/manifest.json`` atomically; returns its path."""
    return write_json(Path(folder) / MANIFEST, manifest)


def read_manifest(folder: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The manifest of ``folder``, or ``None`` when it has none (or it is unreadable)."""
    import json

    path = Path(folder) / MANIFEST
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
