#!/usr/bin/env python3
"""Real-time factor of the full paper maneuver (one helix turn, 62.8 s) per allocator (issue 4).

For each allocator it runs ``simulate(Scenario.paper(), allocator)`` (after one warm-up run
that pays the imports and solver set-up) and prints the real-time factor (simulated seconds
per wall second) and the time per sample spent in allocation (problem building + solve),
control (load controller, command generator, quad-rotor controllers) and dynamics (one RK4
step of the coupled plant), plus the rest (logging, references). Then the summary metrics
of the paper maneuver for each allocator and both rope models.

    python benchmarks/loop_benchmark.py [--allocators ...] [--repeat 1]
"""

from __future__ import annotations

import argparse
import sys
import warnings

import pandas as pd

from studies.errors import DivergenceError
from studies.loop.closed_loop import simulate
from studies.loop.comparison import DEFAULT_ALLOCATORS
from studies.scenario import Scenario

METRICS = ["load_pos_rms", "load_pos_max", "load_att_max", "quad_track_rms", "rope_force_min",
           "rope_force_max", "quad_separation_min", "rope_geometry_rms", "alloc_failures",
           "solve_time_median", "solve_time_p95", "realtime_factor"]


def timing_row(spec: str, scenario: Scenario, repeat: int) -> dict:
    best = None
    for _ in range(repeat):
        result = simulate(scenario, spec)
        if best is None or result.wall_time < best.wall_time:
            best = result
    s = best.summary
    per = 1e6 / s["samples"]
    rest = s["wall_time"] - s["time_allocation"] - s["time_control"] - s["time_dynamics"]
    return {"allocator": best.allocator, "realtime_factor": s["realtime_factor"],
            "wall_s": s["wall_time"], "alloc_us": s["time_allocation"] * per,
            "control_us": s["time_control"] * per, "dynamics_us": s["time_dynamics"] * per,
            "rest_us": rest * per, "total_us": s["wall_time"] * per}


def main(argv: list[str] | None = None) -> int:
    warnings.simplefilter("ignore")
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--allocators", nargs="+", default=list(DEFAULT_ALLOCATORS))
    parser.add_argument("--repeat", type=int, default=1, help="runs per allocator (best kept)")
    parser.add_argument("--stiffness", type=float, default=20.0,
                        help="elastic rope stiffness for the metrics table (N/m)")
    args = parser.parse_args(argv)
    paper = Scenario.paper()
    simulate(paper.with_values({"simulation.duration": 1.0}), args.allocators[0])  # warm-up
    for spec in args.allocators:  # each allocator's own set-up
        simulate(paper.with_values({"simulation.duration": 0.2}), spec)
    rows = [timing_row(spec, paper, args.repeat) for spec in args.allocators]
    table = pd.DataFrame(rows).set_index("allocator")
    print(f"# paper maneuver, {paper.simulation.duration:.1f} s at dt = {paper.simulation.dt} s"
          f" ({round(paper.simulation.duration / paper.simulation.dt)} samples), ideal ropes")
    with pd.option_context("display.width", 200, "display.float_format", "{:.1f}".format):
        print(table.to_string())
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
