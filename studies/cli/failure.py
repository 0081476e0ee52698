"""``squadlift failure``: agents fail mid-maneuver; does the load recover?

    squadlift failure SPEC.toml [--out DIR] [--dask local|ADDRESS] [--jobs N] [--force]
                      [--no-figures] [-q]
"""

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

TABLE = (("allocator", "allocator"), ("ropes", "rope out"), ("kind", "kind"),
         ("failure_time", "at s"), ("detection_delay", "delay s"), ("rope_model", "rope"),
         ("force_limit", "bound"), ("response", "response"), ("seed", "seed"),
         ("outcome", "outcome"), ("recovery_time", "recovery s"),
         ("pos_err_peak", "pos peak m"), ("att_err_peak", "att peak rad"),
         ("survivor_tension_peak", "T peak N"), ("alloc_infeasible", "infeas"),
         ("alloc_ill_posed", "ill-posed"), ("survivor_tilt_max", "tilt max rad"))
"""``failure.csv`` column -> console header of ``squadlift failure``'s table."""


def recovered_line(frame) -> str:
    """``recovered: <allocator> k of n, ...`` for a ``failure.csv`` table, per allocator in
    the table's order, then in all (with seeds, each seed's run counts once)."""
    recovered = frame.outcome == "recovered"
    parts = [f"{label} {int(recovered[frame.allocator == label].sum())} of "
             f"{int((frame.allocator == label).sum())}"
             for label in dict.fromkeys(frame.allocator)]
    return (f"recovered: {', '.join(parts)}; in all {int(recovered.sum())} of "
            f"{len(frame)}")


def register(sub) -> None:
    """Add ``failure`` to ``sub`` (the ``add_subparsers()`` of the ``squadlift`` parser)."""
    fail = sub.add_parser(
        "failure", parents=[quiet_options(), parallel_options(), batch_options(),
                            timeseries_options()],
        formatter_class=FORMATTER,
        epilog=EXIT_CODES,
        help="agents fail mid-maneuver: does the load recover? (resumable, parallel)",
        description="Run the failure study of SPEC.toml (see studies/failure/study.py and "
        "examples/failure.toml): every allocator x failed agent x failure time x detection "
        "delay x kind x rope model x force limit x response x seed is one closed-loop run. Writes "
        "manifest.json, failure.csv (one row per run: recovery time, peak errors, survivor "
        "tensions, separation, infeasible / ill-posed samples, divergence), runs/<run_id>/ "
        "and figures/ (rope forces around the failure, load-error transients per "
        "allocator, outcomes). Running it again computes only what is missing.")
    fail.add_argument("spec", metavar="SPEC.toml", help="the failure-study spec")
    fail.add_argument("--out", default=None, metavar="DIR|URL",
                      help="output folder or fsspec URL, e.g. s3://bucket/study (default: "
                           "results/failure/<spec name>)")
    fail.add_argument("--no-figures", action="store_true", help="write the tables only")
    animate_option(fail)
    fail.set_defaults(handler=cmd_failure)


def cmd_failure(args: argparse.Namespace) -> int:
    from ..failure.study import FailureSpec, run_failure_study
    from .console import plain, table

    spec = FailureSpec.from_toml(Path(args.spec))
    out = output_folder(args.out) if args.out else Path("results") / "failure" / spec.name
    if args.animate and not isinstance(out, Path):
        from ..errors import ScenarioError

        raise ScenarioError("--animate", args.out, "needs a local --out folder")
    result = run_failure_study(spec, out, dask=args.dask, jobs=jobs(args), force=args.force,
                               max_runs=args.max_runs, timeseries=args.timeseries,
                               progress=not args.quiet, figures=not args.no_figures)
    frame = result.table
    if args.animate:
        animate_folders(batch_runs(out), args.quiet)
    print(f"{spec.name}: {len(frame)} runs ({result.computed} computed, {result.skipped} "
          f"already complete, {result.failed} raised)")
    present = [(c, h) for c, h in TABLE if c in frame]
    rows = [[plain(r[c]) for c, _ in present] for _, r in frame.iterrows()]
    print(table(rows, [h for _, h in present]))
    for _, row in frame[frame.status == "error"].head(5).iterrows():
        print(f"  error in {row.run_id} ({row.allocator}): {row.error}")
    print(recovered_line(frame))
    print(f"wrote {out}")
    return 1 if (frame.status == "error").any() else 0
