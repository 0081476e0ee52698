#!/usr/bin/env python3
"""Set-up and the project's two commands, with nothing but python3 (3.11+) on the machine.

    python3 tasks.py main [ARGS...]   compare the allocators on the paper scenario (the main job)
    python3 tasks.py test [ARGS...]   run the test suite (what .ci/run calls)
    python3 tasks.py lock             refresh constraints.txt from the tested .venv

Each creates ``.venv`` and installs the project (editable, with its test extras, and the
example plug-in package ``examples/smooth-allocator``) when the
virtual environment is missing or ``pyproject.toml`` or ``constraints.txt`` changed since the
last install. The install is constrained to ``constraints.txt``: the exact versions the test
suite passed with, so a fresh clone gets what was tested. ``lock`` rewrites it from the
current ``.venv`` (run it after a dependency change, once the suite is green there).
Extra arguments are passed on: to ``squadlift compare`` for ``main``, to pytest for ``test``.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
STAMP = VENV / ".squadlift-install-stamp"
CONSTRAINTS = ROOT / "constraints.txt"
PLUGIN = ROOT / "examples" / "smooth-allocator"
"""The example plug-in package, installed (editable) beside the project: notebook 02 and the
README compare it with the built-in allocators by its entry-point name ``smooth``."""
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")


def _fingerprint() -> str:
    digest = hashlib.sha256((ROOT / "pyproject.toml").read_bytes())
    digest.update((PLUGIN / "pyproject.toml").read_bytes())
    if CONSTRAINTS.exists():
        digest.update(CONSTRAINTS.read_bytes())
    return digest.hexdigest()


def ensure_environment() -> Path:
    """Create the virtual environment and install the project when needed; return its python."""
    python = BIN / ("python.exe" if os.name == "nt" else "python")
    if not python.exists():
        print(f"[tasks] creating virtual environment in {VENV}", flush=True)
        venv.EnvBuilder(with_pip=True, clear=True).create(VENV)
    if not STAMP.exists() or STAMP.read_text() != _fingerprint():
        print("[tasks] installing squadlift and its dependencies (once)", flush=True)
        constraints = ["-c", str(CONSTRAINTS)] if CONSTRAINTS.exists() else []
        subprocess.run(
            [str(python), "-m", "pip", "install", "--quiet", "-e", f"{ROOT}[test]",
             "-e", str(PLUGIN), *constraints],
            check=True,
            cwd=ROOT,
        )
        STAMP.write_text(_fingerprint())
    return python


def lock(python: Path) -> int:
    """Write ``constraints.txt``: every installed distribution but the project, pinned."""
    frozen = subprocess.run([str(python), "-m", "pip", "freeze", "--exclude-editable"],
                            check=True, capture_output=True, text=True, cwd=ROOT).stdout
    pins = sorted((line for line in frozen.splitlines()
                   if line and not line.startswith("#") and "==" in line),
                  key=str.lower)
    header = ("# The versions the test suite passed with; tasks.py installs with -c from it.\n"
              "# Refresh: python3 tasks.py lock (after a green python3 tasks.py test).\n")
    CONSTRAINTS.write_text(header + "\n".join(pins) + "\n", encoding="utf-8")
    print(f"[tasks] wrote {CONSTRAINTS} ({len(pins)} pins)", flush=True)
    STAMP.write_text(_fingerprint())  # the venv is what the file says
    return 0


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in {"main", "test", "lock"}:
        print(__doc__)
        return 2
    task, rest = argv[0], argv[1:]
    python = ensure_environment()
    if task == "lock":
        return lock(python)
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONHASHSEED="0")
    if task == "main":
        cmd = [str(BIN / "squadlift"), "compare", *rest]
    else:
        cmd = [str(python), "-m", "pytest", *rest]
    print("[tasks] " + " ".join(cmd), flush=True)
    return subprocess.run(cmd, cwd=ROOT, env=env).returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
