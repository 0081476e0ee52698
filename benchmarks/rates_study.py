#!/usr/bin/env python3
"""Rate-aware allocation on the INTACT paper maneuver: how far it moves the summary metrics.

For each allocator it runs ``simulate(Scenario.paper(), spec)`` without rate options and with
them (``--rate-weight``, ``--max-change``, ``--max-turn``; defaults are the suggested values
of ``allocation.rates``), and prints each physical summary metric of both runs and the
relative change ``|with - without| / |without|``. The target: at most 1 %.

    python benchmarks/rates_study.py [--allocators ...] [--duration 62.83]
"""

from __future__ import annotations

import argparse
import sys
import warnings

import pandas as pd

from studies.loop.closed_loop import simulate
from studies.scenario import Scenario

METRICS = ["load_pos_rms", "load_pos_max", "load_att_rms", "load_att_max", "quad_track_rms",
           "quad_track_max", "rope_force_min", "rope_force_max", "quad_separation_min",
           "rope_geometry_rms", "rope_geometry_max"]
ALLOCATORS = ["sqp", "socp:cone=inscribed", "socp:cone=linearized", "qp:backend=daqp",
              "qp:backend=osqp"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--allocators", nargs="+", default=ALLOCATORS)
    parser.add_argument("--rate-weight", type=float, default=0.01)
    parser.add_argument("--max-change", type=float, default=2.0)
    parser.add_argument("--max-turn", type=float, default=0.05)
    parser.add_argument("--duration", type=float, default=None,
                        help="s; default the paper's one helix turn")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")
    scenario = Scenario.paper()
    if args.duration is not None:
        scenario = scenario.with_values({"simulation.duration": args.duration})
    extra = (f"rate_weight={args.rate_weight},max_change={args.max_change},"
             f"max_turn={args.max_turn}")
    rows, worst = [], 0.0
    for spec in args.allocators:
        limited = spec + ("," if ":" in spec else ":") + extra
        base = simulate(scenario, spec).summary
        with_rates = simulate(scenario, limited).summary
        for metric in METRICS:
            a, b = float(base[metric]), float(with_rates[metric])
            rel = abs(b - a) / abs(a) if a else (0.0 if a == b else float("inf"))
            worst = max(worst, rel) if rel == rel else worst
            rows.append({"allocator": spec, "metric": metric, "without": a, "with": b,
                         "relative_change": rel})
        rows.append({"allocator": spec, "metric": "solve_time_median (s)",
                     "without": base["solve_time_median"],
                     "with": with_rates["solve_time_median"], "relative_change": float("nan")})
    frame = pd.DataFrame(rows)
    with pd.option_context("display.max_rows", None, "display.width", 120):
        print(f"rate options: {extra}; {scenario.simulation.duration:g} s intact paper maneuver")
        print(frame.to_string(index=False, float_format=lambda v: f"{v:.6g}"))
    print(f"largest relative change of a physical metric: {worst:.3%} (target <= 1%)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
