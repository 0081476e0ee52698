"""A run's tables on disk: Parquet by default, exact, the same columns as the CSV; CSV on
request; folders written as CSV before still load; bad files are named."""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
import pandas.testing as pdt
import pytest

from studies.cli import main
from studies.errors import ScenarioError
from studies.location import Location
from studies.loop.closed_loop import simulate
from studies.loop.result import SimulationResult
from studies.loop.run_files import read_frame, read_table, table_file
from studies.scenario import Scenario


@pytest.fixture(scope="module")
def result() -> SimulationResult:
    return simulate(Scenario.paper().with_values({"simulation.duration": 0.4}), "pinv")


def test_a_saved_run_is_parquet_by_default_and_loads_back_exactly(result, tmp_path):
    folder = result.save(tmp_path / "run")
    names = {p.name for p in (tmp_path / "run").iterdir()}
    assert names == {"timeseries.parquet", "adaptive_weights.parquet", "summary.json",
                     "scenario.toml"}
    back = SimulationResult.load(folder)
    pdt.assert_frame_equal(back.timeseries, result.timeseries, check_exact=True)
    assert list(back.timeseries.columns) == list(result.timeseries.columns)
    np.testing.assert_array_equal(back.weights, result.weights)
    assert back.summary["load_pos_rms"] == result.summary["load_pos_rms"]
    assert back.allocator == result.allocator and back.scenario == result.scenario


def test_csv_on_request_has_the_same_columns_and_a_resave_keeps_one_format(result, tmp_path):
    result.save(tmp_path / "run", timeseries="csv")
    csv = pd.read_csv(tmp_path / "run" / "timeseries.csv")
    assert list(csv.columns) == list(result.timeseries.columns)
    assert not (tmp_path / "run" / "timeseries.parquet").exists()
    result.save(tmp_path / "run")
    assert not (tmp_path / "run" / "timeseries.csv").exists()
    parquet = pd.read_parquet(tmp_path / "run" / "timeseries.parquet")
    assert list(parquet.columns) == list(csv.columns)
    np.testing.assert_allclose(parquet.select_dtypes("number").to_numpy(dtype=float),
                               csv.select_dtypes("number").to_numpy(dtype=float), rtol=1e-12)


def test_a_folder_written_as_csv_before_parquet_still_loads_and_draws(result, tmp_path):
    old = result.to_csv(tmp_path / "old")
    assert (old / "timeseries.csv").is_file() and table_file(old, "timeseries").name \
        == "timeseries.csv"
    back = SimulationResult.load(old)
    assert list(back.timeseries.columns) == list(result.timeseries.columns)
    np.testing.assert_allclose(back.weights, result.weights, rtol=1e-12)
    assert main(["figures", str(old)]) == 0
    assert (old / "figures" / "rope_forces.png").is_file()


def test_columns_are_projected_for_parquet_and_csv_alike(result, tmp_path):
    result.save(tmp_path / "p")
    result.to_csv(tmp_path / "c")
    for folder in (tmp_path / "p", tmp_path / "c"):
        frame = read_table(folder, "timeseries", columns=["t", "F1", "nosuch"])
        assert list(frame.columns) == ["t", "F1"]
        ropes = read_table(folder, "timeseries", columns=lambda c: c.startswith("T"))
        assert list(ropes.columns) == ["T1_x", "T1_y", "T1_z", "T1", "T2_x", "T2_y", "T2_z",
                                       "T2", "T3_x", "T3_y", "T3_z", "T3", "T4_x", "T4_y",
                                       "T4_z", "T4"]


@pytest.mark.parametrize("content", [b"", b"PAR1 not really"])
def test_an_empty_or_broken_parquet_file_is_named_in_the_error(result, tmp_path, content):
    folder = tmp_path / "run"
    result.save(folder)
    (folder / "timeseries.parquet").write_bytes(content)
    with pytest.raises(ScenarioError, match="timeseries.parquet"):
        SimulationResult.load(folder)


def test_a_folder_without_a_time_series_names_the_missing_file(result, tmp_path):
    folder = tmp_path / "run"
    result.save(folder)
    (folder / "timeseries.parquet").unlink()
    with pytest.raises(ScenarioError, match="timeseries.parquet.*missing"):
        SimulationResult.load(folder)


def test_a_bad_format_is_refused_naming_the_field(result, tmp_path):
    with pytest.raises(ScenarioError, match="timeseries.*feather"):
        result.save(tmp_path / "run", timeseries="feather")
    assert not (tmp_path / "run").exists()


def test_a_run_saves_to_and_loads_from_an_fsspec_url(result):
    url = "memory://squadlift-test/run"
    saved = result.save(url)
    assert isinstance(saved, Location) and not saved.is_local
    back = SimulationResult.load(url)
    pdt.assert_frame_equal(back.timeseries, result.timeseries, check_dtype=False)
    frame = read_frame(saved / "timeseries.parquet", columns=["t"])
    assert list(frame.columns) == ["t"]
    saved.fs.rm(saved.path, recursive=True)


def test_run_and_compare_write_csv_with_the_option(tmp_path):
    short = ["--set", "simulation.duration=0.2", "--quiet"]
    assert main(["run", *short, "--allocator", "pinv", "--timeseries", "csv",
                 "--out", str(tmp_path / "run")]) == 0
    assert (tmp_path / "run" / "timeseries.csv").is_file()
    assert (tmp_path / "run" / "adaptive_weights.csv").is_file()
    assert not (tmp_path / "run" / "timeseries.parquet").exists()
    copy = tmp_path / "copy"
    shutil.copytree(tmp_path / "run", copy)
    assert main(["figures", str(copy)]) == 0


def test_the_parquet_table_is_the_one_pyarrow_builds_from_pandas():
    import pyarrow as pa

    from studies.loop.run_files import arrow_table

    frame = pd.DataFrame({"t": [0.0, 0.02, 0.04], "x": [1.0, np.nan, -2.5],
                          "sat": np.array([0, 1, 3], dtype=np.int8),
                          "iters": np.array([5, 6, 7], dtype=np.int32),
                          "env": [True, False, True], "status": ["optimal", "ok", "x"],
                          "y": [np.inf, 0.0, 1e-300]})
    built = arrow_table(frame)
    reference = pa.Table.from_pandas(frame, preserve_index=False).replace_schema_metadata(None)
    assert built.schema.equals(reference.schema)
    assert built.equals(reference)
    assert built.column("x").null_count == 1  # NaN as null, as from_pandas writes it


def test_a_run_written_with_the_earlier_parquet_settings_still_loads(result, tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    folder = tmp_path / "zstd"
    result.save(folder)
    for stem in ("timeseries", "adaptive_weights"):  # zstd, every column's statistics
        frame = pd.read_parquet(folder / f"{stem}.parquet")
        table = pa.Table.from_pandas(frame, preserve_index=False)
        pq.write_table(table, folder / f"{stem}.parquet", compression="zstd",
                       compression_level=1, use_byte_stream_split=[
                           f.name for f in table.schema if pa.types.is_floating(f.type)])
    back = SimulationResult.load(folder)
    pdt.assert_frame_equal(back.timeseries, result.timeseries, check_exact=True)
    np.testing.assert_array_equal(back.weights, result.weights)


def test_write_files_writes_every_file_or_none(tmp_path):
    from studies.files import write_files

    written = write_files({tmp_path / "a" / "x.bin": b"x", tmp_path / "a" / "y.bin": b"yy"})
    assert [p.read_bytes() for p in written] == [b"x", b"yy"]
    (tmp_path / "blocker").write_text("a file, not a folder")
    with pytest.raises(OSError):
        write_files({tmp_path / "b" / "first.bin": b"1",
                     tmp_path / "blocker" / "second.bin": b"2"})
    assert not (tmp_path / "b" / "first.bin").exists()
    assert [p.name for p in (tmp_path / "b").iterdir()] == []  # no temporary file left


def test_a_batch_run_that_cannot_be_saved_leaves_no_completion_marker(tmp_path, monkeypatch):
    from studies.batch.spec import SweepSpec
    from studies.batch.worker import MARKER, execute_run, read_marker

    spec = SweepSpec(base=Scenario.paper(), allocators=("pinv",), seeds=(0,), name="m",
                     overrides={"simulation.duration": 0.1})
    task = spec.runs()[0]

    def broken(self, timeseries="parquet"):
        raise OSError("disk full")

    monkeypatch.setattr(SimulationResult, "files", broken)
    with pytest.raises(OSError, match="disk full"):
        execute_run(task, tmp_path)
    assert not (tmp_path / task.run_id / MARKER).exists()
    monkeypatch.undo()
    row = execute_run(task, tmp_path)
    assert read_marker(tmp_path / task.run_id) == row and row["status"] == "ok"
    assert (tmp_path / task.run_id / "timeseries.parquet").is_file()
