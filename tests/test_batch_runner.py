"""The one batch runner under sweeps and failure studies: a marker counts only when it is
the run's own, a folder serves one batch at a time, --force and Ctrl-C behave the same in
both studies, and a batch too large is refused before it expands."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from studies.batch.spec import SweepSpec
from studies.batch.store import FolderStore
from studies.batch.sweep import load_summary, run_sweep
from studies.batch.worker import MARKER
from studies.cli import main
from studies.errors import ScenarioError
from studies.failure import FailureSpec, load_failure_table, run_failure_study

SWEEP = """
allocators = ["pinv"]
seeds = [0, 1]
[overrides]
simulation.duration = 0.2
[grid]
wind.amplitude = [[1, 1, 1], [2, 2, 2]]
"""
FAILURE = """
allocators = ["pinv"]
times = [0.1]
delays = [0.0, 0.05]
[overrides]
simulation.duration = 0.2
"""


@pytest.fixture(scope="module")
def swept(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sweep") / "out"
    first = run_sweep(SweepSpec.from_toml(SWEEP), out, progress=False, figures=False)
    assert (first.computed, first.skipped) == (4, 0)
    return out


def fresh_copy(swept: Path, tmp_path: Path) -> Path:
    out = tmp_path / "out"
    shutil.copytree(swept, out)
    return out


def marker(out: Path, run_id: str) -> Path:
    return out / "runs" / run_id / MARKER


def resume(out: Path):
    return run_sweep(SweepSpec.from_toml(SWEEP), out, progress=False, figures=False)


def test_a_marker_copied_from_another_run_is_recomputed(swept, tmp_path):
    out = fresh_copy(swept, tmp_path)
    ids = list(load_summary(out).run_id)
    shutil.copy(marker(out, ids[0]), marker(out, ids[1]))
    again = resume(out)
    assert (again.computed, again.skipped) == (1, 3)
    assert list(again.summary.run_id) == ids  # every run once, none twice


def test_an_edited_parameter_in_a_marker_is_recomputed(swept, tmp_path):
    out = fresh_copy(swept, tmp_path)
    before = load_summary(out).set_index("run_id")
    rid = before.index[2]
    row = json.loads(marker(out, rid).read_text())
    row["wind.amplitude"] = [9, 9, 9]
    marker(out, rid).write_text(json.dumps(row))
    again = resume(out)
    assert (again.computed, again.skipped) == (1, 3)
    after = load_summary(out).set_index("run_id")
    assert after.loc[rid, "wind.amplitude"] == before.loc[rid, "wind.amplitude"]


def test_an_edited_metric_or_a_non_numeric_one_is_recomputed_not_believed(swept, tmp_path):
    out = fresh_copy(swept, tmp_path)
    first = load_summary(out)
    ids = list(first.run_id)
    edited = json.loads(marker(out, ids[0]).read_text())
    edited["load_pos_rms"] = 123.0
    marker(out, ids[0]).write_text(json.dumps(edited))
    broken = json.loads(marker(out, ids[1]).read_text())
    broken["load_pos_rms"] = "fast"
    marker(out, ids[1]).write_text(json.dumps(broken))
    again = resume(out)
    assert (again.computed, again.skipped) == (2, 2)
    assert 123.0 not in set(again.summary.load_pos_rms)
    assert again.summary.load_pos_rms.dtype.kind == "f"


def test_a_marker_whose_run_files_are_empty_is_recomputed(swept, tmp_path):
    out = fresh_copy(swept, tmp_path)
    rid = load_summary(out).run_id[3]
    (out / "runs" / rid / "timeseries.parquet").write_text("")
    again = resume(out)
    assert (again.computed, again.skipped) == (1, 3)
    assert (out / "runs" / rid / "timeseries.parquet").stat().st_size > 0


def test_a_folder_another_batch_holds_is_refused_naming_it(swept, tmp_path, capsys):
    out = fresh_copy(swept, tmp_path)
    spec = tmp_path / "spec.toml"
    spec.write_text(SWEEP)
    with FolderStore(out, ()).lock():
        with pytest.raises(ScenarioError, match="in use"):
            resume(out)
        assert main(["sweep", str(spec), "-q", "--jobs", "1", "--out", str(out)]) == 2
    assert str(out) in capsys.readouterr().err
    assert resume(out).skipped == 4  # free again once the holder is done


def test_the_failure_study_force_recomputes_and_an_interrupt_writes_a_full_manifest(
        tmp_path, monkeypatch):
    import studies.failure.study as study

    spec = FailureSpec.from_toml(FAILURE)
    out = tmp_path / "study"
    first = run_failure_study(spec, out, progress=False, figures=False)
    assert (first.computed, first.skipped) == (2, 0)
    forced = run_failure_study(spec, out, force=True, progress=False, figures=False)
    assert (forced.computed, forced.skipped) == (2, 0)

    real = study.execute_failure_run

    def interrupted(task, runs_dir, *args):
        raise KeyboardInterrupt

    monkeypatch.setattr(study, "execute_failure_run", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_failure_study(spec, out, force=True, progress=False, figures=False)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["interrupted"] is True
    assert {"finished", "computed", "skipped", "failed", "total"} <= set(manifest)
    monkeypatch.setattr(study, "execute_failure_run", real)
    assert len(load_failure_table(out)) == 0  # --force cleared every marker first
    resumed = run_failure_study(spec, out, progress=False, figures=False)
    assert (resumed.computed, resumed.skipped) == (2, 0)


def test_a_huge_grid_is_refused_at_once_with_its_count_unless_allowed(tmp_path, capsys):
    text = ('allocators = ["pinv", "qp:backend=daqp"]\nseeds = [0, 1]\n[grid]\n'
            'rope.length = [1, 2, 3, 4, 5]\n')
    assert SweepSpec.from_toml(text).count() == 20
    with pytest.raises(ScenarioError, match="20 runs"):
        SweepSpec.from_toml(text, max_runs=10)
    with pytest.raises(ScenarioError, match="20 runs"):
        run_sweep(SweepSpec.from_toml(text), tmp_path / "out", max_runs=10, progress=False)
    assert not (tmp_path / "out").exists()
    spec = tmp_path / "huge.toml"
    spec.write_text('allocators = ["pinv"]\n[grid]\n'
                    f'rope.length = [{", ".join(str(v + 1) for v in range(11000))}]\n')
    code = main(["sweep", str(spec), "-q", "--out", str(tmp_path / "cli")])
    assert code == 2 and "11000 runs" in capsys.readouterr().err


def test_a_large_batch_says_its_size_at_once(capsys):
    from studies.batch.runner import announce

    announce("big", 2000, 62.8, True)
    err = capsys.readouterr().err
    assert "2000 runs" in err and "1.256e+05 s" in err


def test_a_failure_study_counts_every_response_in_its_size():
    from studies.failure import FailureSpec

    spec = FailureSpec.from_toml('allocators = ["pinv", "sqp"]\nagents = [0]\ntimes = [1.0]\n'
                                 'delays = [0.0, 0.1]\nresponses = ["none", "flyable", '
                                 '{ envelope = false }]\n')
    assert spec.count() == len(spec.runs()) == 12
