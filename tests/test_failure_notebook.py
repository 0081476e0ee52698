"""notebooks/04_failure_study.ipynb: committed without outputs, parametrised for papermill,
and it runs top to bottom with tiny parameters (one allocator, a cut at 1 s of a 2 s flight,
a coarse survivability map) and writes what it says it writes.

The execution needs a Jupyter kernel named ``python3`` that runs THIS interpreter (see
tests/test_notebooks.py, whose ``kernel`` fixture this module reuses).
"""

from __future__ import annotations

from pathlib import Path

import nbformat
import pandas as pd
import pytest

from tests.test_notebooks import KERNEL, kernel  # noqa: F401 - the fixture

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "notebooks" / "04_failure_study.ipynb"


def _code_cells(nb: nbformat.NotebookNode) -> list[nbformat.NotebookNode]:
    return [cell for cell in nb.cells if cell.cell_type == "code"]


def test_the_committed_notebook_is_stripped_and_parametrised():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)
    cells = _code_cells(nb)
    assert "parameters" in cells[0].metadata.get("tags", [])
    for k, cell in enumerate(cells):
        assert cell.outputs == [], f"code cell {k} has outputs: strip them before committing"
        assert cell.execution_count is None, f"code cell {k} has an execution count"
        assert "injected-parameters" not in cell.metadata.get("tags", [])
    assert "papermill" not in nb.metadata
    assert nb.metadata.kernelspec.name == KERNEL
    assert sum(cell.cell_type == "markdown" for cell in nb.cells) >= 3
    for name in ("duration", "failure_times", "delays", "allocators", "ropes", "force_limits",
                 "rope_counts", "jobs", "out"):
        assert f"\n{name}:" in "\n" + cells[0].source, f"parameter {name} missing"


@pytest.mark.slow
def test_the_failure_notebook_runs_and_writes(tmp_path, kernel):  # noqa: F811
    import papermill as pm

    out = tmp_path / "04"
    output = tmp_path / "04.out.ipynb"
    pm.execute_notebook(NOTEBOOK, output, kernel_name=kernel, cwd=str(ROOT),
                        progress_bar=False, log_output=False, parameters={
                            "duration": 2.0, "failure_times": [1.0], "delays": [0.0, 0.1],
                            "allocators": ["sqp"], "ropes": ["ideal"],
                            "force_limits": ["none"], "helix_samples": 4, "grid_points": 3,
                            "rope_counts": [6],
                            "jobs": 1, "progress": False, "out": str(out)})
    nb = nbformat.read(output, as_version=4)
    for name in ("failure.toml", "failure.csv", "manifest.json", "outcomes.png",
                 "transients_00.png", "transients_01.png", "forces_00.png", "forces_01.png",
                 "survivability_helix_none.png", "survivability_attitude_thrust.png",
                 "survivability_none/survivability.csv",
                 "survivability_thrust/survivability_summary.csv", "redundancy.csv"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    table = pd.read_csv(out / "failure.csv")
    assert list(table.detection_delay) == [0.0, 0.1] and set(table.allocator) == {"sqp"}
    assert set(table.status) <= {"ok", "diverged"}
    assert len(list((out / "runs").glob("*/failure.json"))) == 2
    redundancy = pd.read_csv(out / "redundancy.csv")
    assert set(redundancy.ropes) == {4, 6} and set(redundancy["ropes out"]) == {0, 1, 2}
    images = sum("image/png" in o.get("data", {}) for c in _code_cells(nb) for o in c.outputs)
    assert images == 1 + 2 + 2 + 2 * 2  # outcomes, transients, forces, helix + attitude x 2
    views = [o["data"]["text/html"] for c in _code_cells(nb) for o in c.outputs
             if "squadlift-data" in "".join(o.get("data", {}).get("text/html", ""))]
    assert len(views) == 1 and "iframe srcdoc" in "".join(views[0])
