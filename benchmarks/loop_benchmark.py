#!/usr/bin/env python3
"""Real-time factor of the full paper maneuver (one helix turn, 62.8 s) per allocator, the time
per sample of each stage of the loop, and the numba compile time.

1. Compile time: a fresh interpreter with an empty numba cache (``NUMBA_CACHE_DIR`` set to a
   new folder) runs a 0.2 s simulation, against the same with the cache filled; the
   difference is what the first run on a machine pays (later runs load the cache from disk).
2. For each allocator it runs ``simulate(Scenario.paper(), allocator)`` (after a warm-up run
   that pays the imports and solver set-up) and prints the real-time factor (simulated
   seconds per wall second) and the microseconds per sample in each stage of
   ``studies.loop.timer.STAGES`` (wrench, allocate, command, quads, plant, record), the
   allocator's own ``solve`` time inside the allocate stage (``solve_us``), what the
   allocate stage costs beyond it (``alloc_over_us``: the problem update, the fallback and
   the force lag), and the part of the sample that is not ``solve`` (``not_solver_us``);
   these are means over the samples. ``alloc_over_med_us`` and ``not_solver_med_us`` are the
   same per-sample differences' medians, which a shared machine's interruptions move less.
   Each timed run starts after a full garbage collection (the warm-up's garbage is not
   collected inside the timed loop).
3. The summary metrics of the paper maneuver for each allocator and both rope models.

    python benchmarks/loop_benchmark.py [--allocators ...] [--repeat 1] [--skip-compile]
"""

from __future__ import annotations

import argparse
import gc
import os
import subprocess
import sys
import tempfile
import time
import warnings

import numpy as np
import pandas as pd

import studies.loop.closed_loop as closed_loop
from allocation import make_allocator
from studies.errors import DivergenceError
from studies.loop.closed_loop import simulate
from studies.loop.comparison import DEFAULT_ALLOCATORS
from studies.loop.timer import STAGES, StageTimer
from studies.scenario import Scenario

METRICS = ["load_pos_rms", "load_pos_max", "load_att_max", "quad_track_rms", "rope_force_min",
           "rope_force_max", "quad_separation_min", "rope_geometry_rms", "alloc_failures",
           "solve_time_median", "solve_time_p95", "realtime_factor"]


class _TimedSolver:
    """Wraps an allocator's ``solve`` to keep its own ``solve_time`` of every call."""

    def __init__(self, spec: str):
        self.solver = make_allocator(spec)
        self.times: list[float] = []
        original = self.solver.solve

        def solve(problem):
            result = original(problem)
            self.times.append(result.solve_time)
            return result

        self.solver.solve = solve  # type: ignore[method-assign]


class _KeptTimer(StageTimer):
    """``simulate``'s stage timer, kept for its per-sample laps (``last``)."""

    last: StageTimer | None = None

    def __init__(self, steps: int):
        super().__init__(steps)
        _KeptTimer.last = self


def timing_row(spec: str, scenario: Scenario, repeat: int) -> dict:
    best, best_solve, best_laps = None, np.zeros(0), np.zeros((0, len(STAGES)))
    closed_loop.StageTimer = _KeptTimer  # type: ignore[misc]
    try:
        for _ in range(repeat):
            timed = _TimedSolver(spec)
            gc.collect()  # the set-up's garbage is not collected inside the timed loop
            result = simulate(scenario, timed.solver)
            if best is None or result.wall_time < best.wall_time:
                # the first call is the start's (before the timed samples)
                best, best_solve = result, np.array(timed.times[1:])
                best_laps = _KeptTimer.last.times
    finally:
        closed_loop.StageTimer = StageTimer  # type: ignore[misc]
    s = best.summary
    per = 1e6 / s["samples"]
    row = {"allocator": best.allocator, "realtime_factor": s["realtime_factor"],
           "total_us": s["wall_time"] * per}
    row.update({f"{name}_us": s[f"time_{name}"] * per for name in STAGES})
    row["solve_us"] = best_solve.sum() * per
    row["alloc_over_us"] = row["allocate_us"] - row["solve_us"]
    row["not_solver_us"] = row["total_us"] - row["solve_us"]
    allocate = best_laps[:, STAGES.index("allocate")]
    row["alloc_over_med_us"] = 1e6 * float(np.median(allocate - best_solve))
    row["not_solver_med_us"] = 1e6 * float(np.median(best_laps.sum(axis=1) - best_solve))
    return row


_COMPILE_PROBE = """
import time, warnings
warnings.simplefilter("ignore")
start = time.perf_counter()
from studies.loop.closed_loop import simulate
from studies.scenario import Scenario
simulate(Scenario.paper().with_values({"simulation.duration": 0.2}), "qp:backend=daqp")
elastic = {"simulation.duration": 0.2, "rope.model": "elastic", "rope.stiffness": 20.0,
           "rope.damping": 5.0}
simulate(Scenario.paper().with_values(elastic), "qp:backend=daqp")
print(time.perf_counter() - start)
"""


def compile_time() -> tuple[float, float]:
    """``(cold, warm)`` seconds of a fresh interpreter's first two short runs (ideal and
    elastic ropes) with an empty numba cache and with the filled one."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        runs = [float(subprocess.run([sys.executable, "-c", _COMPILE_PROBE], env=env,
                                     capture_output=True, text=True, check=True).stdout)
                for _ in range(2)]
    return runs[0], runs[1]


def main(argv: list[str] | None = None) -> int:
    warnings.simplefilter("ignore")
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--allocators", nargs="+", default=list(DEFAULT_ALLOCATORS))
    parser.add_argument("--repeat", type=int, default=1, help="runs per allocator (best kept)")
    parser.add_argument("--stiffness", type=float, default=20.0,
                        help="elastic rope stiffness for the metrics table (N/m)")
    parser.add_argument("--skip-compile", action="store_true",
                        help="do not measure the numba compile time")
    parser.add_argument("--skip-metrics", action="store_true",
                        help="do not print the summary metrics tables")
    args = parser.parse_args(argv)
    print(f"# load average before: {os.getloadavg()}")
    if not args.skip_compile:
        start = time.perf_counter()
        cold, warm = compile_time()
        print(f"# numba compile (first run on a machine, empty cache): {cold - warm:.1f} s "
              f"(fresh interpreter, two 0.2 s runs: {cold:.1f} s cold cache, {warm:.1f} s "
              f"warm cache; measured in {time.perf_counter() - start:.0f} s)")
    paper = Scenario.paper()
    simulate(paper.with_values({"simulation.duration": 1.0}), args.allocators[0])  # warm-up
    for spec in args.allocators:  # each allocator's own set-up
        simulate(paper.with_values({"simulation.duration": 0.2}), spec)
    rows = [timing_row(spec, paper, args.repeat) for spec in args.allocators]
    table = pd.DataFrame(rows).set_index("allocator")
    print(f"# paper maneuver, {paper.simulation.duration:.1f} s at dt = {paper.simulation.dt} s"
          f" ({round(paper.simulation.duration / paper.simulation.dt)} samples), ideal ropes")
    with pd.option_context("display.width", 250, "display.max_columns", 30,
                           "display.float_format", "{:.1f}".format):
        print(table.to_string())
    print(f"# load average after the timing runs: {os.getloadavg()}")
    if args.skip_metrics:
        return 0
    for model in ("ideal", "elastic"):
        scenario = paper if model == "ideal" else paper.with_values(
            {"rope.model": "elastic", "rope.stiffness": args.stiffness,
             "rope.damping": 0.35 * 2 * (args.stiffness * paper.quad.mass) ** 0.5})
        metrics = []
        for spec in args.allocators:
            try:
                result = simulate(scenario, spec)
                err = ""
            except DivergenceError as exc:
                result, err = exc.partial, exc.partial.error
            metrics.append({"allocator": result.allocator, **{k: result.summary.get(k)
                                                              for k in METRICS},
                            "error": err})
        print(f"\n# summary metrics, {model} ropes"
              + (f" (k = {args.stiffness} N/m)" if model == "elastic" else ""))
        with pd.option_context("display.width", 250, "display.max_columns", 30,
                               "display.float_format", "{:.4g}".format):
            print(pd.DataFrame(metrics).set_index("allocator").to_string())
    return 0


if __name__ == "__main__":
    sys.exit(main())
