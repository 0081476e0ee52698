"""Sweeps: spec validation, run ids, resuming (after kill -9 too), failures, dask = serial.

Scenarios are cut to well under a second of flight so that every sweep stays short.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from studies.batch.spec import TIMING_METRICS, SweepSpec, metric_names, run_id
from studies.batch.sweep import load_summary, run_sweep, summary_columns
from studies.batch.worker import MARKER, TRACEBACK
from studies.cli import main
from studies.errors import ScenarioError
from studies.scenario import Scenario

ROOT = Path(__file__).resolve().parent.parent

SMALL = """
allocators = ["pinv", "qp:backend=daqp"]
seeds = [0, 1]
[overrides]
simulation.duration = 0.3
[grid]
wind.amplitude = [[1, 1, 1], [3, 3, 3]]
"""


def markers(out: Path) -> dict[str, bytes]:
    return {p.parent.name: p.read_bytes() for p in (out / "runs").glob(f"*/{MARKER}")}


# -- the spec ------------------------------------------------------------------------------
@pytest.mark.parametrize(("text", "field"), [
    ('colour = "red"', "colour"),
    ("[grid]\nrope.stifness = [1.0, 2.0]", "grid.rope.stifness"),
    ("[grid]\nrope.stiffness = [50.0, -1.0]", "grid.rope.stiffness"),
    ("[grid]\nrope.stiffness = 50.0", "grid.rope.stiffness"),
    ("[grid]\nropes.stiffness = [50.0]", "grid.ropes.stiffness"),
    ("[grid]\nsimulation.seed = [1, 2]", "grid.simulation.seed"),
    ("[overrides]\nsimulation.duraton = 1.0", "overrides.simulation.duraton"),
    ("[overrides]\nrope.model = \"rubber\"", "overrides.rope.model"),
    ("[scenario]\nrope.stifness = 1.0", "scenario.rope.stifness"),
    ('allocators = ["nosuch"]', "allocators[0]"),
    ('allocators = ["socp", "qp:backend=nope"]', "allocators[1]"),
    ('allocators = ["socp", "socp:cone=inscribed"]', "allocators[1]"),
    ('mode = "lattice"', "mode"),
    ("seeds = [0, -1]", "seeds[1]"),
    ('metrics = ["load_pos_rsm"]', "metrics[0]"),
    ('mode = "random"\nsamples = 2\n[random]\nrope.stiffness = {low = 10.0}',
     "random.rope.stiffness.high"),
    ('mode = "random"\nsamples = 2\n[random]\nrope.stiffness = {low = -5.0, high = 10.0}',
     "random.rope.stiffness.low"),
    ('mode = "random"\n[random]\nrope.stiffness = {low = 5.0, high = 10.0}', "samples"),
    ('mode = "random"\nsamples = 2\n[grid]\nrope.stiffness = [5.0]', "grid"),
])
def test_malformed_spec_raises_scenario_error_naming_the_key(text, field):
    with pytest.raises(ScenarioError) as info:
        SweepSpec.from_toml(text)
    assert info.value.field == field
    assert field in str(info.value)


def test_base_scenario_path_is_relative_to_the_spec_file_and_its_errors_name_the_field(
        tmp_path):
    (tmp_path / "sub").mkdir()
    Scenario.paper().with_values({"rope.model": "elastic"}).save(tmp_path / "sub" / "s.toml")
    (tmp_path / "sub" / "spec.toml").write_text('scenario = "s.toml"\n')
    assert SweepSpec.from_toml(tmp_path / "sub" / "spec.toml").base.rope.model == "elastic"
    (tmp_path / "sub" / "s.toml").write_text("[rope]\nstifness = 3.0\n")
    with pytest.raises(ScenarioError) as info:
        SweepSpec.from_toml(tmp_path / "sub" / "spec.toml")
    assert info.value.field == "rope.stifness"


def test_grid_expands_points_then_seeds_then_allocators_with_overrides_applied():
    runs = SweepSpec.from_toml(SMALL).runs()
    assert len(runs) == 2 * 2 * 2
    assert [(r.params[0][1][0], r.seed, r.allocator) for r in runs[:4]] == [
        (1.0, 0, "pinv"), (1.0, 0, "qp:backend=daqp"), (1.0, 1, "pinv"),
        (1.0, 1, "qp:backend=daqp")]
    assert all(r.scenario["simulation"]["duration"] == 0.3 for r in runs)
    assert [r.scenario["simulation"]["seed"] for r in runs[:4]] == [0, 0, 1, 1]


def test_random_mode_is_seeded_within_bounds_and_integer_for_integer_fields():
    text = """mode = "random"
samples = 6
random_seed = {seed}
[random]
rope.stiffness = {{low = 50.0, high = 200.0, log = true}}
adaptive.hidden = {{low = 4, high = 12}}
rope.model = ["ideal", "elastic"]
"""
    a = SweepSpec.from_toml(text.format(seed=1)).points()
    assert a == SweepSpec.from_toml(text.format(seed=1)).points()
    assert a != SweepSpec.from_toml(text.format(seed=2)).points()
    assert all(50.0 <= p["rope.stiffness"] <= 200.0 for p in a)
    assert all(isinstance(p["adaptive.hidden"], int) and 4 <= p["adaptive.hidden"] <= 12
               for p in a)
    assert {p["rope.model"] for p in a} <= {"ideal", "elastic"}
    assert len(SweepSpec.from_toml(text.format(seed=1)).runs()) == 6


def test_run_ids_are_stable_and_change_with_every_determining_input():
    spec = SweepSpec.from_toml(SMALL)
    ids = [r.run_id for r in spec.runs()]
    assert len(set(ids)) == len(ids)
    assert ids == [r.run_id for r in SweepSpec.from_toml(SMALL).runs()]
    reordered = SMALL.replace("[overrides]\nsimulation.duration = 0.3",
                              "[overrides]\nwind.enabled = true\nsimulation.duration = 0.3")
    assert ids == [r.run_id for r in SweepSpec.from_toml(reordered).runs()]
    # the same ids from a fresh interpreter with another hash seed
    code = ("import sys; from studies.batch.spec import SweepSpec; "
            "print(' '.join(r.run_id for r in SweepSpec.from_toml(sys.stdin.read()).runs()))")
    fresh = subprocess.run([sys.executable, "-W", "ignore", "-c", code], input=SMALL,
                           capture_output=True, text=True, cwd=ROOT, check=True,
                           env=dict(os.environ, PYTHONHASHSEED="12345"))
    assert fresh.stdout.split() == ids
    scenario = spec.runs()[0].scenario
    label = spec.runs()[0].allocator_label
    base = run_id(scenario, label, 0, "1.0")
    changed = Scenario.from_dict(scenario, "").with_values({"rope.stiffness": 99.0}).to_dict()
    assert run_id(changed, label, 0, "1.0") != base
    assert run_id(scenario, "qp:backend=osqp,faces=8", 0, "1.0") != base
    assert run_id(scenario, label, 1, "1.0") != base
    assert run_id(scenario, label, 0, "1.1") != base
    assert run_id(dict(reversed(list(scenario.items()))), label, 0, "1.0") == base


# -- running -------------------------------------------------------------------------------
def test_a_run_that_raises_is_recorded_and_the_sweep_goes_on(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text("""allocators = ["pinv"]
[overrides]
simulation.duration = 0.3
failure_response.prioritised = false   # so that a 0.5 N bound has no first allocation
[grid]
simulation.divergence_limit = [100.0, 1e-6]
allocation.max_force = [1000.0, 0.5]
""")
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--jobs", "1", "--quiet", "--out", str(out)]) == 1
    summary = load_summary(out)
    assert list(summary.columns) == summary_columns(
        ["simulation.divergence_limit", "allocation.max_force"])
    assert list(summary.status) == ["ok", "error", "diverged", "error"]
    errors = summary[summary.status == "error"]
    assert errors.error.str.contains("no allocation").all()
    assert errors.load_pos_rms.isna().all()
    for rid in errors.run_id:
        assert "Traceback" in (out / "runs" / rid / TRACEBACK).read_text()
        assert (out / "runs" / rid / MARKER).is_file()
    diverged = summary[summary.status == "diverged"].iloc[0]
    assert "divergence_limit" in diverged.error
    assert 0 < diverged.samples < 15 and np.isfinite(diverged.load_pos_rms)
    assert (out / "runs" / diverged.run_id / "timeseries.parquet").is_file()
    ok = summary[summary.status == "ok"].iloc[0]
    assert ok.samples == 15 and ok.error == ""
    assert "error in" in capsys.readouterr().out
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["kind"] == "sweep" and len(manifest["runs"]) == 4
    assert {"numpy", "scipy", "cvxpy", "clarabel", "osqp", "daqp", "qpsolvers", "dask",
            "distributed", "python", "squadlift"} <= set(manifest["versions"])
    assert manifest["computed"] == 4 and manifest["failed"] == 3


def test_rerun_skips_complete_runs_computes_missing_ones_and_force_recomputes(tmp_path):
    out = tmp_path / "out"
    first = run_sweep(SweepSpec.from_toml(SMALL), out, progress=False)
    assert (first.computed, first.skipped, first.failed) == (8, 0, 0)
    figures = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert figures and "load_pos_rms_vs_wind-amplitude.png" in figures
    before = markers(out)
    removed = first.summary.run_id[3]
    (out / "runs" / removed / MARKER).unlink()
    again = run_sweep(SweepSpec.from_toml(SMALL), out, progress=False)
    assert (again.computed, again.skipped) == (1, 7)
    assert {k: v for k, v in markers(out).items() if k != removed} == \
        {k: v for k, v in before.items() if k != removed}
    keep = [c for c in again.summary.columns if c not in TIMING_METRICS]
    pd.testing.assert_frame_equal(again.summary[keep], first.summary[keep])
    forced = run_sweep(SweepSpec.from_toml(SMALL), out, force=True, progress=False,
                       figures=False)
    assert (forced.computed, forced.skipped) == (8, 0)
    assert all(markers(out)[k] != v for k, v in before.items())  # new wall times


def test_ctrl_c_keeps_finished_runs_writes_the_summary_and_exits_130(tmp_path, monkeypatch):
    import studies.batch.sweep as sweep

    real = sweep.execute_run
    calls = []

    def interrupted_on_the_third(task, runs_dir, *args):
        calls.append(task.run_id)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(task, runs_dir, *args)

    monkeypatch.setattr(sweep, "execute_run", interrupted_on_the_third)
    spec = tmp_path / "spec.toml"
    spec.write_text(SMALL)
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--jobs", "1", "--quiet", "--out", str(out)]) == 130
    summary = load_summary(out)
    assert list(summary.run_id) == calls[:2] and (summary.status == "ok").all()
    assert json.loads((out / "manifest.json").read_text())["interrupted"] is True
    monkeypatch.setattr(sweep, "execute_run", real)
    resumed = run_sweep(spec, out, progress=False, figures=False)
    assert (resumed.computed, resumed.skipped) == (6, 2)


def test_pool_workers_use_one_blas_thread_unless_the_environment_says_otherwise(monkeypatch):
    from studies.batch.executors import ProcessExecutor

    names = ["OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"]
    for name in names:
        monkeypatch.delenv(name, raising=False)
    with ProcessExecutor(1) as executor:
        seen = {task: value for task, value, _ in executor.map_unordered(os.getenv, names)}
    assert seen == dict.fromkeys(names, "1")
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    with ProcessExecutor(1) as executor:
        seen = {task: value for task, value, _ in executor.map_unordered(os.getenv, names)}
    assert seen["OPENBLAS_NUM_THREADS"] == "2" and seen["OMP_NUM_THREADS"] == "1"


def test_interrupting_the_process_pool_stops_its_workers_at_once():
    import multiprocessing

    from studies.batch.executors import ProcessExecutor

    before = set(multiprocessing.active_children())
    workers = []
    with pytest.raises(KeyboardInterrupt), ProcessExecutor(2) as executor:
        for _ in executor.map_unordered(time.sleep, [0.0, 120.0, 120.0, 120.0]):
            workers = [p for p in multiprocessing.active_children() if p not in before]
            raise KeyboardInterrupt
    assert len(workers) == 2
    # terminated, not left sleeping 120 s; the pool's own thread may reap a worker first,
    # so is_alive() can lag its death a little: allow that, well short of the 120 s
    deadline = time.monotonic() + 30
    while any(p.is_alive() for p in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(p.is_alive() for p in workers)


def test_sweep_killed_with_sigkill_restarts_computing_only_the_missing_runs(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text(SMALL.replace("simulation.duration = 0.3", "simulation.duration = 2.0")
                    .replace("seeds = [0, 1]", "seeds = [0, 1, 2]"))
    total = 12
    out = tmp_path / "out"
    cmd = [sys.executable, "-W", "ignore", "-m", "studies.cli", "sweep", str(spec), "--jobs",
           "2", "--quiet", "--out", str(out)]
    proc = subprocess.Popen(cmd, cwd=ROOT, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 90
        while len(markers(out)) < 2 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its pool workers
        proc.wait()
    done = markers(out)
    assert 2 <= len(done) < total, f"{len(done)} runs finished before the kill"
    resumed = run_sweep(spec, out, jobs=1, progress=False, figures=False)
    assert (resumed.computed, resumed.skipped, resumed.failed) == (total - len(done),
                                                                   len(done), 0)
    after = markers(out)
    assert {k: after[k] for k in done} == done  # nothing finished was lost or redone
    assert len(after) == total and (resumed.summary.status == "ok").all()


def test_local_cluster_with_two_workers_gives_the_serial_summary(tmp_path):
    spec = SweepSpec.from_toml(SMALL)
    serial = run_sweep(spec, tmp_path / "serial", progress=False, figures=False)
    dask = run_sweep(spec, tmp_path / "dask", dask="local", jobs=2, progress=False,
                     figures=False)
    assert dask.computed == serial.computed == 8
    for result in (serial, dask):  # say why, should a run fail on a busy machine
        assert (result.summary.status == "ok").all(), result.summary.error.tolist()
    keep = [c for c in serial.summary.columns if c not in TIMING_METRICS]
    assert set(metric_names()) - set(TIMING_METRICS) <= set(keep)
    pd.testing.assert_frame_equal(dask.summary[keep], serial.summary[keep], check_exact=True)
    assert list(dask.summary.run_id) == list(serial.summary.run_id)


def test_figures_command_redraws_a_sweep_folder(tmp_path):
    out = tmp_path / "out"
    run_sweep(SweepSpec.from_toml(SMALL.replace("seeds = [0, 1]", "seeds = [0]")), out,
              progress=False, figures=False)
    assert not (out / "figures").exists()
    assert main(["figures", str(out)]) == 0
    names = {p.name for p in (out / "figures").glob("*.png")}
    assert {f"{m}_vs_wind-amplitude.png" for m in SweepSpec().metrics} == names


def test_bad_jobs_or_dask_argument_is_named_before_anything_runs(tmp_path):
    with pytest.raises(ScenarioError, match="jobs"):
        run_sweep(SweepSpec.from_toml(SMALL), tmp_path / "out", jobs=0, progress=False)
    with pytest.raises(ScenarioError, match="dask"):
        run_sweep(SweepSpec.from_toml(SMALL), tmp_path / "out", dask=" ", progress=False)
    assert not (tmp_path / "out").exists()
