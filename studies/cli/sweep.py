"""``squadlift sweep``: many runs from a sweep spec, resumable, in parallel."""

from __future__ import annotations

import argparse
from pathlib import Path

from .animate import animate_folders, animate_option, batch_runs
from .options import (
    EXIT_CODES,
    FORMATTER,
    batch_options,
    jobs,
    output_folder,
    parallel_options,
    quiet_options,
    timeseries_options,
)


def register(sub) -> None:
    """Add ``sweep`` to ``sub`` (the ``add_subparsers()`` of the ``squadlift`` parser)."""
    swp = sub.add_parser(
        "sweep", parents=[quiet_options(), parallel_options(), batch_options(),
                          timeseries_options()],
        formatter_class=FORMATTER,
        epilog=EXIT_CODES, help="many runs from a sweep spec, resumable, in parallel",
        description="Run the sweep of SPEC.toml (see studies.batch.spec and "
        "examples/gust_sweep.toml): manifest.json, summary.csv (one row per run), "
        "runs/<run_id>/ and figures/. Running it again computes only the runs not yet "
        "complete; Ctrl-C or kill -9 keeps every finished run.")
    swp.add_argument("spec", metavar="SPEC.toml", help="the sweep spec file")
    swp.add_argument("--out", default=None, metavar="DIR|URL",
                     help="output folder or fsspec URL, e.g. s3://bucket/study (default: "
                          "results/sweeps/<spec name>)")
    animate_option(swp)
    swp.set_defaults(handler=cmd_sweep)


def cmd_sweep(args: argparse.Namespace) -> int:
    from ..batch.spec import SweepSpec
    from ..batch.sweep import run_sweep
    from .console import table

    spec = SweepSpec.from_toml(Path(args.spec), max_runs=args.max_runs)
    out = output_folder(args.out) if args.out else Path("results") / "sweeps" / spec.name
    if args.animate and not isinstance(out, Path):
        from ..errors import ScenarioError

        raise ScenarioError("--animate", args.out, "needs a local --out folder")
    result = run_sweep(spec, out, dask=args.dask, jobs=jobs(args), force=args.force,
                       max_runs=args.max_runs, progress=not args.quiet,
                       timeseries=args.timeseries)
    summary = result.summary
    if args.animate:
        animate_folders(batch_runs(out), args.quiet)
    print(f"{spec.name}: {len(summary)} runs ({result.computed} computed, {result.skipped} "
          f"already complete, {result.failed} of those computed not ok)")
    rows = []
    for label, group in summary.groupby("allocator", sort=False):
        ok = group[group.status == "ok"]
        rows.append([label, int((group.status == "ok").sum()),
                     int((group.status == "diverged").sum()),
                     int((group.status == "error").sum()),
                     float(ok.load_pos_rms.mean()) if len(ok) else float("nan"),
                     float(ok.solve_time_median.median() * 1e3) if len(ok) else float("nan")])
    print(table(rows, ["allocator", "ok", "diverged", "error", "mean pos rms m",
                       "solve med ms"]))
    for _, row in summary[summary.status == "error"].head(5).iterrows():
        print(f"  error in {row.run_id} ({row.allocator}): {row.error}")
    print(f"wrote {out}")
    return 1 if (summary.status == "error").any() else 0
