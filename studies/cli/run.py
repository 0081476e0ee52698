"""``squadlift run``: simulate one scenario in closed loop with one allocator."""

from __future__ import annotations

import argparse
import sys

from .animate import ANIMATION, animate_folders, animate_option
from .options import (
    EXIT_CODES,
    FORMATTER,
    command_line,
    load_scenario,
    quiet_options,
    scenario_options,
    timeseries_options,
    writable_folder,
)


def register(sub) -> None:
    """Add ``run`` to ``sub`` (the ``add_subparsers()`` of the ``squadlift`` parser)."""
    run = sub.add_parser(
        "run", parents=[scenario_options(), quiet_options(), timeseries_options()],
        formatter_class=FORMATTER,
        epilog=EXIT_CODES, help="simulate one scenario with one allocator",
        description="Simulate one scenario in closed loop with one allocator; write the run "
        "folder (timeseries.parquet, adaptive_weights.parquet, summary.json, scenario.toml; "
        "--timeseries csv for the tables as CSV), "
        "figures/ and manifest.json, and print the summary metrics.")
    run.add_argument("--allocator", default="socp", metavar="SPEC",
                     help="allocator spec, e.g. qp:backend=daqp (default: socp; see "
                          "`squadlift allocators`)")
    run.add_argument("--out", default="results/run", metavar="DIR",
                     help="output folder (default: results/run)")
    run.add_argument("--describe", action="store_true",
                     help="print the scenario's fields (field, value, why) and exit")
    animate_option(run)
    run.set_defaults(handler=cmd_run)


def cmd_run(args: argparse.Namespace) -> int:
    from allocation import make_allocator

    from ..batch.manifest import build_manifest, write_manifest
    from ..errors import DivergenceError
    from ..loop.closed_loop import simulate
    from .console import SampleProgress, describe_table, summary_table
    from .figures import run_figures

    scenario = load_scenario(args.scenario, args.set)
    if args.describe:
        print(describe_table(scenario.describe()))
        return 0
    allocator = make_allocator(args.allocator)
    out = writable_folder(args.out)
    bar = SampleProgress(f"{scenario.name} / {allocator.label}", not args.quiet)
    try:
        result = simulate(scenario, allocator, progress=bar)
    except DivergenceError as exc:
        result = exc.partial
    finally:
        bar.close()
    result.save(out, timeseries=args.timeseries)
    run_figures(out / "figures", result.timeseries, result.weights, result.scenario,
                f"{scenario.name} / {result.allocator}")
    if args.animate:
        animate_folders([(out, out / "figures" / ANIMATION)], args.quiet)
    write_manifest(out, build_manifest(
        "run", argv=command_line(args), scenario=scenario.to_dict(), allocator=args.allocator,
        allocator_label=result.allocator, error=result.error))
    print(f"{scenario.name} with {result.allocator}")
    print(summary_table(result.summary))
    print(f"wrote {out}")
    if result.error is not None:
        print(f"squadlift: diverged: {result.error}", file=sys.stderr)
        return 1
    return 0
