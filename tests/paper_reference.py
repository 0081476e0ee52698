"""The stored reference of the paper maneuver: summary metrics of every default allocator and
their time series over the first 10 s (``tests/reference/``).

``tests/test_simulate.py`` compares today's closed loop against it within 1e-6 relative. A
change made ON PURPOSE to the closed loop's behaviour rewrites the reference in the same commit
(with the reason in the commit message):

    .venv/bin/python -m tests.paper_reference --write
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from studies.loop.closed_loop import simulate
from studies.loop.comparison import DEFAULT_ALLOCATORS
from studies.loop.result import SimulationResult
from studies.scenario import Scenario

FOLDER = Path(__file__).resolve().parent / "reference"
METRICS_FILE = FOLDER / "paper_metrics.json"
SERIES_FILE = FOLDER / "paper_timeseries.npz"
SERIES_SECONDS = 10.0
SERIES_STRIDE = 5
"""Every 5th sample (0.1 s apart) of the first 10 s is stored: enough to see any drift, and
the file stays small."""
RTOL = 1e-6

TIMING_METRICS = frozenset({"solve_time_median", "solve_time_p95", "time_allocation",
                            "time_control", "time_dynamics", "wall_time", "realtime_factor"})
"""Wall-clock metrics: measured, never pinned."""

SOLVER_NOISE = 1e-9
"""Absolute floor of the comparison for quantities at the solvers' own tolerance (the (10)
and (12) violations are 1e-12..1e-7: relative agreement means nothing there)."""


def series_columns(n: int) -> list[str]:
    """The time-series columns pinned: the load's state and reference, the wrench, and per
    agent the allocated force, the quad-rotor's position, its rotor speeds and weight norms."""
    cols = [f"load_{a}" for a in ("x", "y", "z", "phi", "theta", "psi", "vx", "vy", "vz",
                                  "dphi", "dtheta", "dpsi")]
    cols += [f"ref_{a}" for a in ("x", "y", "z", "phi", "theta", "psi")]
    cols += [f"wrench_{a}" for a in ("fx", "fy", "fz", "tx", "ty", "tz")]
    for i in range(1, n + 1):
        cols += [f"F{i}_{a}" for a in "xyz"] + [f"q{i}_{a}" for a in "xyz"]
        cols += [f"q{i}_w{j}" for j in range(1, 5)] + [f"q{i}_Wxi", f"q{i}_Weta"]
    return cols


def pinned_metrics(result: SimulationResult) -> dict[str, float]:
    """The summary metrics that are not wall-clock timings."""
    return {k: v for k, v in result.summary.items()
            if k not in TIMING_METRICS and not k.startswith("time_")}


def pinned_series(result: SimulationResult, n: int) -> np.ndarray:
    """``(samples, columns)`` of ``series_columns``, every ``SERIES_STRIDE``-th sample over the
    first ``SERIES_SECONDS``."""
    ts = result.timeseries
    first = ts.loc[ts.t < SERIES_SECONDS - 1e-9, series_columns(n)]
    return first.to_numpy(dtype=float)[::SERIES_STRIDE]


def write(runs: dict[str, SimulationResult], n: int) -> None:
    FOLDER.mkdir(exist_ok=True)
    metrics = {spec: pinned_metrics(r) for spec, r in runs.items()}
    METRICS_FILE.write_text(json.dumps(metrics, indent=1, sort_keys=True) + "\n")
    np.savez_compressed(SERIES_FILE, columns=np.array(series_columns(n)),
                        allocators=np.array(list(runs)),
                        **{f"series_{i}": pinned_series(r, n)
                           for i, r in enumerate(runs.values())})


def load() -> tuple[dict[str, dict[str, float]], dict[str, np.ndarray], list[str]]:
    """``(metrics per allocator, series per allocator, column names)`` as stored."""
    metrics = json.loads(METRICS_FILE.read_text())
    with np.load(SERIES_FILE) as data:
        columns = [str(c) for c in data["columns"]]
        series = {str(spec): data[f"series_{i}"] for i, spec in enumerate(data["allocators"])}
    return metrics, series, columns


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="rewrite the stored reference")
    args = parser.parse_args(argv)
    paper = Scenario.paper()
    runs = {spec: simulate(paper, spec) for spec in DEFAULT_ALLOCATORS}
    if args.write:
        write(runs, paper.n)
        print(f"wrote {METRICS_FILE} and {SERIES_FILE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
