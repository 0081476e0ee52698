"""The notebooks in notebooks/: committed without outputs, parametrised for papermill, and
each one runs top to bottom (small parameters) and writes the files it says it writes.

The executions need a Jupyter kernel named ``python3`` that runs THIS interpreter (the venv
with squadlift installed). ipykernel's wheel installs that kernelspec into the venv
(``<venv>/share/jupyter/kernels/python3``); if it is missing, the ``kernel`` fixture
registers it with ``python -m ipykernel install --sys-prefix``.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import nbformat
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
NAMES = ("01_paper_reproduction", "02_compare_allocators", "03_parametric_study")
KERNEL = "python3"


def _read(name: str) -> nbformat.NotebookNode:
    return nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)


def _code_cells(nb: nbformat.NotebookNode) -> list[nbformat.NotebookNode]:
    return [cell for cell in nb.cells if cell.cell_type == "code"]


# -- the committed files ---------------------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
def test_committed_notebook_is_stripped_and_parametrised(name):
    nb = _read(name)
    nbformat.validate(nb)
    cells = _code_cells(nb)
    assert cells, "no code cells"
    assert "parameters" in cells[0].metadata.get("tags", []), \
        "the first code cell must be tagged `parameters` (papermill)"
    for k, cell in enumerate(cells):
        assert cell.outputs == [], f"code cell {k} has outputs: strip them before committing"
        assert cell.execution_count is None, f"code cell {k} has an execution count"
        assert "injected-parameters" not in cell.metadata.get("tags", []), \
            "a papermill output notebook was committed (it has an injected-parameters cell)"
    assert "papermill" not in nb.metadata, "a papermill output notebook was committed"
    assert nb.metadata.kernelspec.name == KERNEL
    assert sum(cell.cell_type == "markdown" for cell in nb.cells) >= 3, "explain what is shown"


# -- executing them ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def kernel() -> str:
    """The ``python3`` kernel, registered into the venv when it is missing."""
    from jupyter_client.kernelspec import KernelSpecManager, NoSuchKernel

    try:
        spec = KernelSpecManager().get_kernel_spec(KERNEL)
    except NoSuchKernel:
        subprocess.run([sys.executable, "-m", "ipykernel", "install", "--sys-prefix",
                        "--name", KERNEL], check=True, capture_output=True)
        spec = KernelSpecManager().get_kernel_spec(KERNEL)
    # jupyter_client runs a bare "python" as sys.executable; anything else is another
    # interpreter (a user-level kernelspec shadowing the venv's) without squadlift in it
    executable = spec.argv[0]
    if executable not in ("python", "python3") and Path(executable) != Path(sys.executable):
        pytest.fail(f"kernel {KERNEL!r} ({spec.resource_dir}) runs {executable}, not "
                    f"{sys.executable}; run `{sys.executable} -m ipykernel install "
                    f"--sys-prefix` and remove the other spec")
    return KERNEL


def _execute(name: str, tmp_path: Path, kernel: str, **parameters) -> nbformat.NotebookNode:
    import papermill as pm

    output = tmp_path / f"{name}.out.ipynb"
    pm.execute_notebook(NOTEBOOKS / f"{name}.ipynb", output, parameters=parameters,
                        kernel_name=kernel, cwd=str(ROOT), progress_bar=False,
                        log_output=False)
    return nbformat.read(output, as_version=4)


def _images(nb: nbformat.NotebookNode) -> int:
    return sum("image/png" in out.get("data", {}) for cell in _code_cells(nb)
               for out in cell.outputs)


def _views(nb: nbformat.NotebookNode) -> list[str]:
    """The inline views (``studies.plots.viewer``) a notebook shows: their HTML."""
    pages = [out.get("data", {}).get("text/html", "") for cell in _code_cells(nb)
             for out in cell.outputs]
    return ["".join(p) if isinstance(p, list) else p for p in pages
            if "squadlift-data" in "".join(p)]


def _assert_files(folder: Path, names: list[str]) -> None:
    missing = [n for n in names if not (folder / n).is_file() or (folder / n).stat().st_size == 0]
    assert not missing, f"not written under {folder}: {missing}"


@pytest.mark.slow
def test_paper_reproduction_runs_and_writes(tmp_path, kernel):
    out = tmp_path / "01"
    nb = _execute("01_paper_reproduction", tmp_path, kernel, duration=2.5, out=str(out))
    run_files = ["timeseries.parquet", "summary.json", "scenario.toml",
                 "adaptive_weights.parquet",
                 "rope_forces.png", "maneuver_3d.png", "tracking_error.png"]
    _assert_files(out, ["scenario.toml", "summary.csv"])
    _assert_files(out / "ideal", [*run_files, "adaptive_weights.png"])
    _assert_files(out / "elastic", run_files)
    summary = pd.read_csv(out / "summary.csv").set_index("run")
    assert list(summary.index) == ["ideal ropes", "elastic ropes"]
    assert bool(summary.loc["ideal ropes", "completed"])
    assert float(summary.loc["ideal ropes", "simulated_time"]) == pytest.approx(2.5)
    assert _images(nb) == 7  # four of the ideal run, three of the elastic one
    views = _views(nb)
    assert len(views) == 1 and views[0].startswith("<iframe srcdoc=")
    assert "ideal ropes" in views[0] and "elastic ropes" in views[0]


@pytest.mark.slow
def test_compare_allocators_runs_and_writes(tmp_path, kernel):
    out = tmp_path / "02"
    nb = _execute("02_compare_allocators", tmp_path, kernel, duration=2.5,
                  allocators=["sqp", "qp:backend=daqp", "smooth"], resolve_every=10,
                  plugin_sweep_amplitudes=[1.0, 3.0], plugin_sweep_duration=0.4,
                  plugin_failure_time=0.3, plugin_failure_duration=0.6, jobs=1, out=str(out))
    _assert_files(out, ["scenario.toml", "comparison.csv", "compare_rope_forces.png",
                        "compare_tracking.png", "compare_solve_times.png",
                        "objective_vs_solve_time.png", "same_problems.csv",
                        "same_problems_objective.png", "plugin_checks.csv",
                        "force_changes.csv", "plugin_sweep.png", "plugin_failure.csv"])
    table = pd.read_csv(out / "comparison.csv")
    assert list(table.allocator) == ["sqp", "qp:backend=daqp,faces=8", "smooth"]
    assert table.completed.all()
    assert len(list((out / "runs").glob("*/timeseries.parquet"))) == 3
    same = pd.read_csv(out / "same_problems.csv")
    assert len(same) == 13  # samples 0, 10, ..., 120 of the 125
    assert "smooth" in same.columns
    # the example plug-in: its checklist passes, and it ran in the sweep and failure study
    checks = pd.read_csv(out / "plugin_checks.csv")
    assert checks.passed.all() and len(checks) == 9
    assert list(pd.read_csv(out / "force_changes.csv").allocator) == list(table.allocator)
    sweep = pd.read_csv(out / "plugin_sweep" / "summary.csv")
    assert len(sweep) == 6 and (sweep.status == "ok").all()
    assert {"smooth", "smooth:weight=0.5"} <= set(sweep.allocator_label)
    failure = pd.read_csv(out / "plugin_failure.csv")
    assert list(failure.allocator_label) == ["sqp", "smooth"]
    assert _images(nb) == 6


@pytest.mark.slow
def test_parametric_study_runs_and_writes(tmp_path, kernel):
    out = tmp_path / "03"
    nb = _execute("03_parametric_study", tmp_path, kernel, duration=2.5,
                  gust_amplitudes=[1.0, 2.0], rope_stiffnesses=[100.0],
                  allocators=["sqp", "qp:backend=daqp"], jobs=2, progress=False,
                  out=str(out))
    metrics = ["load_pos_max", "rope_force_min", "load_att_max", "quad_separation_min"]
    _assert_files(out, ["sweep.toml", "manifest.json", "summary.csv", "completion.png",
                        "load_pos_max_table.csv", "load_error_vs_time.png",
                        *(f"{m}.png" for m in metrics)])
    summary = pd.read_csv(out / "summary.csv")
    assert len(summary) == 4  # 2 gust amplitudes x 1 stiffness x 2 allocators
    assert set(summary["rope.stiffness"]) == {100.0}
    assert set(summary.allocator) == {"sqp", "qp:backend=daqp"}
    assert set(summary.status) <= {"ok", "diverged"}  # a diverged run is a result, an error not
    assert len(list((out / "runs").glob("*/done.json"))) == 4
    assert list((out / "figures").glob("*.png")), "run_sweep wrote no figures"
    assert _images(nb) == 2 + len(metrics)  # completion, the metrics, the study query
    queried = [o for cell in nb.cells if cell.get("id") == "nb03-17"
               for o in cell.get("outputs", []) if o.get("name") == "stdout"]
    assert queried and "".join(queried[0]["text"]).startswith(
        f"{int((summary.status == 'ok').sum())} runs")
