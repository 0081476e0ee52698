"""``squadlift compare``: every chosen allocator on one scenario, side by side."""

from __future__ import annotations

import argparse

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
    """Add ``compare`` to ``sub`` (the ``add_subparsers()`` of the ``squadlift`` parser)."""
    cmp = sub.add_parser(
        "compare", parents=[scenario_options(), quiet_options(), timeseries_options()],
        formatter_class=FORMATTER,
        epilog=EXIT_CODES, help="every chosen allocator on one scenario, side by side",
        description="Run several allocators in the same closed loop on one scenario; print "
        "the comparison table; write comparison.csv (columns: "
        "studies.loop.comparison.COLUMNS), runs/<k>-<allocator>/, figures/ and "
        "manifest.json. With no arguments: the paper scenario and every default allocator "
        "(the README's main job).")
    cmp.add_argument("--allocators", nargs="+", metavar="SPEC", default=None,
                     help="allocator specs (default: studies.loop.DEFAULT_ALLOCATORS)")
    cmp.add_argument("--out", default="results/compare", metavar="DIR",
                     help="output folder (default: results/compare)")
    animate_option(cmp)
    cmp.set_defaults(handler=cmd_compare)


def cmd_compare(args: argparse.Namespace) -> int:
    from ..batch.manifest import build_manifest, write_manifest
    from ..loop.allocators import check_allocators
    from ..loop.comparison import DEFAULT_ALLOCATORS, compare
    from .console import CompareProgress, compare_table
    from .figures import compare_figures

    scenario = load_scenario(args.scenario, args.set)
    specs = list(args.allocators or DEFAULT_ALLOCATORS)
    check_allocators(specs, "--allocators")  # before the first simulation
    out = writable_folder(args.out)
    bar = CompareProgress(len(specs), not args.quiet)
    try:
        comparison = compare(scenario, specs, progress=bar)
    finally:
        bar.close()
    comparison.write(out, timeseries_format=args.timeseries)
    compare_figures(out, {label: (r.timeseries, r.weights, r.scenario)
                          for label, r in comparison.results.items()})
    if args.animate:
        from ..loop.comparison import run_folder_name

        names = [run_folder_name(k, label) for k, label in enumerate(comparison.results)]
        animate_folders([(out / "runs" / name, out / "figures" / name / ANIMATION)
                         for name in names], args.quiet)
    write_manifest(out, build_manifest(
        "compare", argv=command_line(args), scenario=scenario.to_dict(), allocators=specs,
        labels=list(comparison.results)))
    print(f"{scenario.name}: {len(specs)} allocators, "
          f"{scenario.simulation.duration:g} s simulated")
    print(compare_table(comparison.table))
    print(f"wrote {out}")
    return 0
