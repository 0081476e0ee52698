"""The ``squadlift`` command end to end, on scenarios cut to 0.6 s of flight."""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from allocation import available_allocators, make_allocator
from studies.batch.spec import SweepSpec
from studies.cli import main
from studies.cli.allocators import EXAMPLE_SPECS
from studies.loop.comparison import COLUMNS, run_folder_name
from studies.scenario import Scenario
from studies.scenario.assignments import parse_assignments, parse_value

ROOT = Path(__file__).resolve().parent.parent
SHORT = ["--set", "simulation.duration=0.6", "--quiet"]
PAIR = ["pinv", "qp:backend=daqp"]


def run_cli(argv: list[str]) -> tuple[int, str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(argv)
    return code, out.getvalue()


@pytest.fixture(scope="module")
def compared(tmp_path_factory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("compare") / "cmp"
    code, text = run_cli(["compare", *SHORT, "--allocators", *PAIR, "--out", str(out)])
    assert code == 0
    return out, text


@pytest.fixture(scope="module")
def ran(tmp_path_factory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("run") / "run"
    code, text = run_cli(["run", *SHORT, "--allocator", "pinv", "--out", str(out)])
    assert code == 0
    return out, text


def test_compare_writes_the_documented_table_runs_figures_and_manifest(compared):
    out, _ = compared
    table = pd.read_csv(out / "comparison.csv")
    assert list(table.columns) == list(COLUMNS)
    assert len(table) == 2 and table.completed.all()
    numeric = table.drop(columns=["allocator", "completed", "error"])
    assert np.isfinite(numeric.to_numpy(dtype=float)).all()
    for k, label in enumerate(table.allocator):
        run = out / "runs" / run_folder_name(k, label)
        for name in ("timeseries.parquet", "adaptive_weights.parquet", "summary.json",
                     "scenario.toml"):
            assert (run / name).is_file()
        assert (out / "figures" / run_folder_name(k, label) / "rope_forces.png").is_file()
    for name in ("compare_rope_forces.png", "compare_solve_times.png", "compare_tracking.png"):
        assert (out / "figures" / name).stat().st_size > 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["kind"] == "compare" and manifest["allocators"] == PAIR
    assert manifest["scenario"]["simulation"]["duration"] == 0.6
    assert {"squadlift", "numpy", "scipy", "cvxpy", "clarabel", "osqp", "daqp", "qpsolvers",
            "dask", "distributed", "python"} <= set(manifest["versions"])


def test_compare_prints_the_console_table(compared):
    out, text = compared
    lines = text.splitlines()
    header = next(line for line in lines if line.startswith("allocator"))
    for title in ("pos rms m", "F min N", "F max N", "sep min m", "failures", "solve med ms",
                  "solve p95 ms", "x real time"):
        assert title in header
    labels = pd.read_csv(out / "comparison.csv").allocator
    assert all(any(line.startswith(label + " ") for line in lines) for label in labels)


def test_run_writes_the_run_folder_figures_manifest_and_prints_the_summary(ran):
    out, text = ran
    for name in ("timeseries.parquet", "adaptive_weights.parquet", "summary.json",
                 "scenario.toml", "manifest.json", "figures/rope_forces.png",
                 "figures/maneuver_3d.png", "figures/tracking_error.png",
                 "figures/adaptive_weights.png"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["samples"] == 30 and summary["allocator"] == "pinv"
    assert any(line.startswith("load_pos_rms ") for line in text.splitlines())
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["kind"] == "run" and manifest["allocator_label"] == "pinv"
    assert manifest["git"] is None or len(manifest["git"]["commit"]) == 40


def test_set_values_are_read_as_toml_literals_or_else_as_text(tmp_path):
    assert parse_assignments(["rope.model=elastic", "wind.amplitude=[1,1,1]",
                              "rope.stiffness=50", "wind.enabled=false"]) == {
        "rope.model": "elastic", "wind.amplitude": [1, 1, 1], "rope.stiffness": 50,
        "wind.enabled": False}
    assert parse_value('"quoted"') == "quoted"
    out = tmp_path / "never"
    code, text = run_cli(["run", "--set", "rope.model=elastic", "--set",
                          "wind.amplitude=[1,1,1]", "--describe", "--out", str(out)])
    assert code == 0 and not out.exists()
    rows = {line.split()[0]: line.split()[1:] for line in text.splitlines() if line.strip()}
    assert rows["rope.model"][0] == "elastic"
    assert " ".join(rows["wind.amplitude"]).startswith("[1, 1, 1]")
    assert "rope.stiffness" in rows


@pytest.mark.parametrize("command", [None, "run", "compare", "sweep", "figures", "allocators"])
def test_help_works_for_every_subcommand(command, capsys):
    with pytest.raises(SystemExit) as info:
        main(([command] if command else []) + ["--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith("usage: squadlift") and "exit codes" in text


def test_misspelt_scenario_key_exits_2_with_one_line_naming_it(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[rope]\nstifness = 50.0\n")
    done = subprocess.run([sys.executable, "-m", "studies.cli", "run", str(bad), "--quiet",
                           "--out", str(tmp_path / "out")], capture_output=True, text=True,
                          cwd=ROOT)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("squadlift: error: rope.stifness")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(("argv", "needle"), [
    (["run", "--set", "rope.stifness=5"], "rope.stifness"),
    (["run", "--set", "justtext"], "--set"),
    (["run", "--allocator", "qp:backend=nope"], "backend"),
    (["compare", "--allocators", "pinv", "nosuch"], "nosuch"),
    (["run", "missing.toml"], "missing.toml"),
    (["sweep", "missing.toml"], "missing.toml"),
    (["figures", "no/such/folder"], "RESULT_DIR"),
])
def test_bad_input_exits_2_naming_what_was_wrong(argv, needle, tmp_path, capsys):
    assert main([*argv, "--quiet"] if argv[0] != "figures" else argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("squadlift: error:") and needle in err[-1]


def test_figures_redraws_a_run_folder_without_simulating(ran):
    out, _ = ran
    stamp = (out / "timeseries.parquet").stat().st_mtime_ns
    for png in (out / "figures").glob("*.png"):
        png.unlink()
    code, text = run_cli(["figures", str(out)])
    assert code == 0 and "run folder" in text
    assert {p.name for p in (out / "figures").glob("*.png")} == {
        "rope_forces.png", "maneuver_3d.png", "tracking_error.png", "adaptive_weights.png"}
    assert (out / "timeseries.parquet").stat().st_mtime_ns == stamp


def test_figures_redraws_a_compare_folder(compared):
    out, _ = compared
    (out / "figures" / "compare_tracking.png").unlink()
    (out / "figures" / "00-pinv" / "maneuver_3d.png").unlink()
    code, text = run_cli(["figures", str(out)])
    assert code == 0 and "compare folder" in text
    assert (out / "figures" / "compare_tracking.png").is_file()
    assert (out / "figures" / "00-pinv" / "maneuver_3d.png").is_file()


def test_allocators_lists_every_allocator_and_its_examples_construct():
    code, text = run_cli(["allocators"])
    assert code == 0
    for name in available_allocators():
        assert any(line.startswith(name + " ") for line in text.splitlines())
    for specs in EXAMPLE_SPECS.values():
        for spec in specs:
            assert f"--allocator {spec}" in text
            make_allocator(spec)


def test_examples_load_and_plan():
    examples = ROOT / "examples"
    assert Scenario.from_toml(examples / "paper.toml") == Scenario.paper()
    assert Scenario.from_toml(examples / "elastic.toml").rope.model == "elastic"
    spec = SweepSpec.from_toml(examples / "gust_sweep.toml")
    assert spec.base.rope.model == "elastic"
    assert spec.parameters == ("wind.amplitude", "rope.stiffness")
    assert len(spec.runs()) == 3 * 3 * len(spec.allocators)


@pytest.mark.parametrize("name", sorted(p.name for p in (ROOT / "examples").glob("failure*.toml")))
def test_every_failure_example_loads_and_plans_its_runs(name):
    from studies.failure.spec import FailureSpec

    spec = FailureSpec.from_toml(ROOT / "examples" / name)
    runs = spec.runs()
    assert len(runs) == spec.count() > 0
    assert len({task.run_id for task in runs}) == len(runs)
