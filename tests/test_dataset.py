"""One study, one table: every run's time series with run_id, allocator and the swept
parameters as columns, runs picked by parameter and columns by name without reading the
rest, for sweeps and failure studies, Parquet and CSV folders alike."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pytest

from studies.batch.spec import SweepSpec
from studies.batch.sweep import load_summary, run_sweep
from studies.dataset import StudyDataset, read_study
from studies.errors import ScenarioError
from studies.failure import FailureSpec, run_failure_study
from studies.loop.result import SimulationResult

SWEEP = """
allocators = ["pinv", "qp:backend=daqp"]
seeds = [0]
[overrides]
simulation.duration = 0.3
[grid]
wind.amplitude = [[1, 1, 1], [3, 3, 3]]
"""
FAILURE = """
allocators = ["pinv"]
times = [0.1]
delays = [0.0, 0.05]
[overrides]
simulation.duration = 0.2
"""


@pytest.fixture(scope="module")
def sweep_out(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("study") / "sweep"
    run_sweep(SweepSpec.from_toml(SWEEP), out, progress=False, figures=False)
    return out


def test_every_run_is_one_block_with_its_parameters_and_its_own_samples(sweep_out):
    frame = read_study(sweep_out)
    summary = load_summary(sweep_out)
    assert list(frame.columns[:5]) == ["run_id", "allocator", "allocator_label", "seed",
                                       "wind.amplitude"]
    assert list(dict.fromkeys(frame.run_id)) == list(summary.run_id)  # the study's order
    assert set(frame["wind.amplitude"]) == {(1.0, 1.0, 1.0), (3.0, 3.0, 3.0)}
    for rid, block in frame.groupby("run_id", sort=False):
        saved = SimulationResult.load(sweep_out / "runs" / rid).timeseries
        np.testing.assert_array_equal(block.load_pos_err.to_numpy(),
                                      saved.load_pos_err.to_numpy())
        np.testing.assert_array_equal(block.t.to_numpy(), saved.t.to_numpy())
        row = summary.set_index("run_id").loc[rid]
        assert set(block.allocator) == {row.allocator}


def test_where_columns_and_filter_pick_runs_columns_and_samples(sweep_out):
    frame = read_study(sweep_out, columns=["t", "load_pos_err"],
                       where={"wind.amplitude": [3, 3, 3], "allocator": "pinv"},
                       filter=pc.field("t") >= 0.1)
    assert list(frame.columns) == ["run_id", "allocator", "allocator_label", "seed",
                                   "wind.amplitude", "t", "load_pos_err"]
    assert frame.run_id.nunique() == 1 and set(frame.allocator) == {"pinv"}
    assert frame.t.min() >= 0.1 - 1e-12 and len(frame) == 10
    both = read_study(sweep_out, columns=["t"],
                      where={"wind.amplitude": [[1, 1, 1], [3, 3, 3]],
                             "allocator_label": lambda a: a.startswith("qp")})
    assert both.run_id.nunique() == 2 and set(both.allocator) == {"qp:backend=daqp"}


def test_runs_left_out_by_where_are_never_opened(sweep_out, tmp_path):
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(sweep_out, out)
    study = StudyDataset(out)
    victim = study.select({"allocator": "pinv"}).run_id.iloc[0]
    (out / "runs" / victim / "timeseries.parquet").write_bytes(b"PAR1" + b"\0" * 64)
    kept = study.to_pandas(["t"], where={"allocator": "qp:backend=daqp"})
    assert kept.run_id.nunique() == 2
    with pytest.raises(pa.ArrowInvalid):
        study.to_pandas(["t"], where={"run_id": victim})


def test_a_failure_study_reads_with_its_failure_parameters(tmp_path):
    out = tmp_path / "failure"
    run_failure_study(FailureSpec.from_toml(FAILURE), out, progress=False, figures=False)
    study = StudyDataset(out)
    assert {"agents", "failure_time", "detection_delay", "kind"} <= set(study.parameters)
    assert "seed" not in study.runs and set(study.runs.status) == {"ok"}
    frame = study.to_pandas(["t", "F1"], where={"detection_delay": 0.05})
    assert frame.run_id.nunique() == 1 and set(frame.detection_delay) == {0.05}
    assert list(frame.columns[-2:]) == ["t", "F1"]


def test_a_csv_study_reads_as_the_same_table(sweep_out, tmp_path):
    out = tmp_path / "csv"
    run_sweep(SweepSpec.from_toml(SWEEP), out, progress=False, figures=False,
              timeseries="csv")
    assert not list(out.glob("runs/*/timeseries.parquet"))
    csv = read_study(out, columns=["t", "load_pos_err", "alloc_status"])
    parquet = read_study(sweep_out, columns=["t", "load_pos_err", "alloc_status"])
    assert list(csv.columns) == list(parquet.columns)
    pd.testing.assert_series_equal(csv.run_id, parquet.run_id)
    np.testing.assert_allclose(csv.load_pos_err, parquet.load_pos_err, rtol=1e-12)
    assert list(csv.alloc_status.astype(str)) == list(parquet.alloc_status.astype(str))


@pytest.mark.parametrize(("kwargs", "needle"), [
    ({"where": {"wind.amplitud": 1}}, "wind.amplitud"),
    ({"columns": ["t", "load_pos_errr"]}, "load_pos_errr"),
])
def test_an_unknown_parameter_or_column_is_refused_naming_it(sweep_out, kwargs, needle):
    with pytest.raises(ScenarioError, match=needle):
        read_study(sweep_out, **kwargs)


def test_a_folder_without_runs_is_refused_naming_it(tmp_path):
    with pytest.raises(ScenarioError, match="no run with a time series"):
        read_study(tmp_path)


def test_a_failure_study_in_an_fsspec_store_resumes_and_reads_back_from_it():
    import fsspec

    from studies.failure import load_failure_table

    url = "memory://squadlift-dataset/failure"
    try:
        first = run_failure_study(FailureSpec.from_toml(FAILURE), url, progress=False)
        again = run_failure_study(FailureSpec.from_toml(FAILURE), url, progress=False)
        assert (first.computed, again.computed, again.skipped) == (2, 0, 2)
        table = load_failure_table(url)
        assert list(table.run_id) == list(first.table.run_id)
        frame = read_study(url, columns=["t", "load_pos_err"])
        assert frame.run_id.nunique() == 2 and set(frame.kind) == {"rope_cut"}
        fs = fsspec.filesystem("memory")
        assert fs.glob("/squadlift-dataset/failure/figures/*.png")
        assert fs.glob("/squadlift-dataset/failure/runs/*/failure.json")
    finally:
        fsspec.filesystem("memory").rm("/squadlift-dataset", recursive=True)


def test_a_memory_store_is_refused_for_workers_that_cannot_see_it(tmp_path):
    spec = SweepSpec.from_toml(SWEEP)
    with pytest.raises(ScenarioError, match="out.*memory.*2 local processes"):
        run_sweep(spec, "memory://squadlift-dataset/pool", jobs=2, progress=False)
    import fsspec

    assert not fsspec.filesystem("memory").exists("/squadlift-dataset/pool")
