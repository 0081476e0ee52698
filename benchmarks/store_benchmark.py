"""What a run costs on disk, and what reading a study back costs: Parquet against CSV.

    .venv/bin/python benchmarks/store_benchmark.py [--repeats 5] [--runs 100]

1. One paper maneuver (Section 7, 62.8 s, the default allocator) is simulated once; then the
   SAME result is saved ``--repeats`` times in each format, alternating (``SimulationResult.save``
   with ``timeseries="parquet"`` and ``"csv"``: both tables, ``summary.json``,
   ``scenario.toml``), in one process, so the ratios compare like with like on a noisy
   machine. Reported: the bytes of each table and of the whole run folder, and the median
   wall time of one save. Targets (the study-scale issue): at most 1.5 MB and 0.1 s a run.
2. A study of ``--runs`` runs is laid out as a sweep writes it (``manifest.json`` listing each
   run with a swept parameter, ``runs/<run_id>/``): every run is a copy of the run above
   (the reader's cost depends on the files, not on their numbers). ``studies.dataset.
   read_study(folder, columns=["load_pos_err"])`` is timed (first call, pyarrow already
   imported, then the median of three), against the loop it replaces,
   ``pandas.read_csv(usecols=...)`` over the CSV copies of a tenth of the runs, scaled to
   all. Target: one column of 100 runs in under 1 s.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import tempfile
import time
import warnings
from pathlib import Path

import pandas as pd

from studies.dataset import read_study
from studies.loop.closed_loop import simulate
from studies.loop.result import SimulationResult
from studies.scenario import Scenario

MB = 1e6


def folder_bytes(folder: Path) -> dict[str, int]:
    return {p.name: p.stat().st_size for p in folder.iterdir() if p.is_file()}


def time_saves(result: SimulationResult, root: Path, repeats: int
               ) -> dict[str, tuple[list[float], dict[str, int]]]:
    times: dict[str, list[float]] = {"parquet": [], "csv": []}
    sizes: dict[str, dict[str, int]] = {}
    for k in range(repeats):
        for fmt in ("parquet", "csv"):
            folder = root / f"{fmt}-{k}"
            start = time.perf_counter()
            result.save(folder, timeseries=fmt)
            times[fmt].append(time.perf_counter() - start)
            sizes[fmt] = folder_bytes(folder)
    return {fmt: (times[fmt], sizes[fmt]) for fmt in times}


def lay_out_study(source: Path, root: Path, runs: int, fmt: str) -> Path:
    study = root / f"study-{fmt}"
    listed = []
    for k in range(runs):
        rid = f"run{k:04d}"
        shutil.copytree(source, study / "runs" / rid)
        listed.append({"run_id": rid, "allocator": "socp", "allocator_label": "socp",
                       "seed": 0, "params": {"wind.amplitude": [float(k % 4)] * 3}})
    (study / "manifest.json").write_text(json.dumps({
        "kind": "sweep", "parameters": ["wind.amplitude"], "runs": listed}))
    return study


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--allocator", default="socp")
    args = parser.parse_args()
    warnings.filterwarnings("ignore")

    scenario = Scenario.paper()
    start = time.perf_counter()
    result = simulate(scenario, args.allocator)
    simulated = time.perf_counter() - start
    rows, cols = result.timeseries.shape
    print(f"paper maneuver, {args.allocator}: {rows} samples x {cols} columns, weights "
          f"{result.weights.shape}; simulated in {simulated:.2f} s (first run: with numba's "
          "cache load)")

    with tempfile.TemporaryDirectory(prefix="squadlift-store-bench-") as tmp:
        root = Path(tmp)
        saves = time_saves(result, root, args.repeats)
        print(f"\n1. one run's files, {args.repeats} saves of each format, alternating")
        print(f"{'format':8} {'timeseries MB':>14} {'weights MB':>11} {'folder MB':>10} "
              f"{'save s (median)':>16} {'min':>7} {'max':>7}")
        medians, totals = {}, {}
        for fmt, (times, sizes) in saves.items():
            medians[fmt] = statistics.median(times)
            totals[fmt] = sum(sizes.values())
            print(f"{fmt:8} {sizes[f'timeseries.{fmt}'] / MB:14.3f} "
                  f"{sizes[f'adaptive_weights.{fmt}'] / MB:11.3f} {totals[fmt] / MB:10.3f} "
                  f"{medians[fmt]:16.3f} {min(times):7.3f} {max(times):7.3f}")
        print(f"CSV / Parquet: {totals['csv'] / totals['parquet']:.1f}x the bytes, "
              f"{medians['csv'] / medians['parquet']:.1f}x the write time")
        mb, secs = totals["parquet"] / MB, medians["parquet"]
        print(f"target <= 1.5 MB per run: {'met' if mb <= 1.5 else 'MISSED'} ({mb:.2f} MB); "
              f"target <= 0.1 s per run: {'met' if secs <= 0.1 else 'MISSED'} ({secs:.3f} s)")
        back = SimulationResult.load(root / "parquet-0")
        exact = back.timeseries.select_dtypes("number").equals(
            result.timeseries.select_dtypes("number"))
        print(f"Parquet round trip exact (every numeric column bit for bit): {exact}")

        print(f"\n2. the study reader: one column of {args.runs} runs")
        study = lay_out_study(root / "parquet-0", root, args.runs, "parquet")
        import pyarrow.compute  # noqa: F401  (imported once per process; not the reader's cost)
        import pyarrow.dataset  # noqa: F401

        first_start = time.perf_counter()
        frame = read_study(study, columns=["load_pos_err"])
        first = time.perf_counter() - first_start
        again = []
        for _ in range(3):
            start = time.perf_counter()
            read_study(study, columns=["load_pos_err"])
            again.append(time.perf_counter() - start)
        print(f"read_study(columns=['load_pos_err']): {frame.shape[0]} rows x "
              f"{frame.shape[1]} columns ({frame.run_id.nunique()} runs); first call "
              f"{first:.3f} s, then median {statistics.median(again):.3f} s")
        some = max(1, args.runs // 10)
        csv_study = lay_out_study(root / "csv-0", root, some, "csv")
        start = time.perf_counter()
        parts = [pd.read_csv(p / "timeseries.csv", usecols=["load_pos_err"])
                 for p in sorted((csv_study / "runs").iterdir())]
        loop = (time.perf_counter() - start) * args.runs / some
        print(f"the loop it replaces, pandas.read_csv(usecols) over CSV runs: {some} runs "
              f"read, {loop:.2f} s scaled to {args.runs} ({len(parts)} frames); "
              f"{loop / first:.0f}x the first read_study call")
        print(f"target < 1 s for one column of {args.runs} runs: "
              f"{'met' if first < 1.0 else 'MISSED'} ({first:.3f} s)")


if __name__ == "__main__":
    main()
