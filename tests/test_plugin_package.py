"""The example plug-in package (``examples/smooth-allocator``) installed by pip into a
temporary folder and used by name from another process: listed by ``squadlift
allocators``, flown by ``compare``, and resolved by the workers of a sweep with ``--jobs 2``
and with ``--dask local`` (a real LocalCluster), by its entry point and by its class path."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from studies.batch.spec import TIMING_METRICS

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "smooth-allocator"
VERSION = "0.1.0+tmp"
SPEC = """\
name = "plugin_sweep"
allocators = ["socp", "smooth", "squadlift_smooth:SmoothAllocator:weight=0.3"]
seeds = [0]
[overrides]
simulation.duration = 0.3
[grid]
wind.amplitude = [[1, 1, 1], [3, 3, 3]]
"""

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> dict[str, str]:
    """The environment of a process that sees the package installed in a temporary folder
    (a copy whose version says so), ahead of anything else on the path."""
    tmp = tmp_path_factory.mktemp("plugin")
    source = tmp / "source"
    shutil.copytree(EXAMPLE, source, ignore=shutil.ignore_patterns("*.egg-info", "build"))
    project = source / "pyproject.toml"
    project.write_text(project.read_text().replace('version = "0.1.0"',
                                                   f'version = "{VERSION}"'))
    target = tmp / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                    "--disable-pip-version-check", "--target", str(target), str(source)],
                   check=True, capture_output=True)
    assert (target / "squadlift_smooth.py").is_file()
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(target), str(ROOT)]),
                MPLBACKEND="Agg")


def squadlift(env, *argv, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-W", "ignore", "-m", "studies.cli", *argv],
                          env=env, cwd=cwd, capture_output=True, text=True, timeout=600)


def test_the_installed_package_is_listed_with_its_origin(installed):
    done = squadlift(installed, "allocators")
    assert done.returncode == 0, done.stderr
    assert (f"smooth  (default: smooth; plug-in squadlift-smooth {VERSION}, "
            "squadlift_smooth:SmoothAllocator)") in done.stdout
    assert "options: weight=0.05, solver=CLARABEL" in done.stdout
    assert "socp  (default: socp:cone=inscribed,backend=clarabel" in done.stdout


def test_compare_flies_the_plugin_beside_the_built_in_allocators(installed, tmp_path):
    done = squadlift(installed, "compare", "--quiet", "--set", "simulation.duration=0.4",
                     "--allocators", "sqp", "socp", "smooth", "--out", str(tmp_path / "c"))
    assert done.returncode == 0, done.stderr
    table = pd.read_csv(tmp_path / "c" / "comparison.csv")
    assert list(table.allocator) == ["sqp", "socp:cone=inscribed,backend=clarabel", "smooth"]
    assert table.completed.all()
    assert (tmp_path / "c" / "figures" / "compare_rope_forces.png").is_file()


def test_bad_plugin_options_exit_2_with_one_line(installed):
    done = squadlift(installed, "run", "--quiet", "--allocator", "smooth:weight=-1")
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "squadlift: error: weight=-1: must be a number >= 0"]


def test_sweep_workers_resolve_the_plugin_with_jobs_and_dask(installed, tmp_path):
    spec = tmp_path / "plugin_sweep.toml"
    spec.write_text(SPEC)
    summaries = {}
    for name, extra in (("jobs", ["--jobs", "2"]), ("dask", ["--dask", "local", "--jobs", "2"])):
        out = tmp_path / name
        done = squadlift(installed, "sweep", str(spec), "--quiet", "--out", str(out), *extra)
        assert done.returncode == 0, done.stderr
        summary = pd.read_csv(out / "summary.csv")
        assert (summary.status == "ok").all(), summary.error.tolist()
        summaries[name] = summary
    summary = summaries["jobs"]
    assert sorted(set(summary.allocator_label)) == sorted(
        ["socp:cone=inscribed,backend=clarabel", "smooth",
         "squadlift_smooth:SmoothAllocator:weight=0.3"])
    keep = [c for c in summary.columns if c not in TIMING_METRICS]
    pd.testing.assert_frame_equal(summaries["dask"][keep], summary[keep], check_exact=True)
