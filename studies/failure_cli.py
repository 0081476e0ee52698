"""The ``squadlift failure`` and ``squadlift survivability`` commands.

    squadlift failure SPEC.toml [--out DIR] [--dask local|ADDRESS] [--jobs N] [--force]
                      [--no-figures] [-q]
    squadlift survivability [SCENARIO.toml] [--set KEY=VALUE ...] [--allocators SPEC ...]
                      [--failures AGENTS ...] [--grid GRID.toml] [--out DIR]
                      [--dask local|ADDRESS] [--jobs N] [--no-figures] [-q]

``add_failure_commands(subparsers)`` adds both to the ``squadlift`` parser (the
``subparsers`` of ``studies.cli.build_parser``); each sets ``handler`` like the other
commands, so ``studies.cli.main`` runs them and turns a ``ScenarioError`` (a bad spec, grid
or option) into exit 2 with one line ``squadlift: error: <message>``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tomllib
from pathlib import Path
from typing import Any

from .assignments import parse_assignments
from .errors import ScenarioError

DEFAULT_JOBS = 2
SURVIVABILITY_ALLOCATORS = ("sqp", "socp:cone=inscribed", "socp:cone=linearized",
                            "qp:backend=daqp")
"""The exact program and the three inner approximations."""
TABLE = (("allocator", "allocator"), ("ropes", "rope out"), ("kind", "kind"),
         ("failure_time", "at s"), ("detection_delay", "delay s"), ("rope_model", "rope"),
         ("force_limit", "bound"), ("outcome", "outcome"), ("recovery_time", "recovery s"),
         ("pos_err_peak", "pos peak m"), ("att_err_peak", "att peak rad"),
         ("survivor_tension_peak", "T peak N"), ("alloc_infeasible", "infeas"),
         ("alloc_ill_posed", "ill-posed"), ("survivor_tilt_max", "tilt max rad"))
"""``failure.csv`` column -> console header of ``squadlift failure``'s table."""
EXIT_CODES = """exit codes: 0 done; 1 some runs raised (failure); 2 bad input (spec, scenario, grid,
allocator, file); 130 interrupted (Ctrl-C; finished runs are kept)."""


def add_failure_commands(subparsers: Any) -> None:
    """Add ``failure`` and ``survivability`` to ``subparsers`` (``add_subparsers()``)."""
    formatter = argparse.RawDescriptionHelpFormatter
    quiet = argparse.ArgumentParser(add_help=False)
    quiet.add_argument("-q", "--quiet", action="store_true",
                       help="no progress bars (they go to stderr, for work over a second)")
    where = argparse.ArgumentParser(add_help=False)
    where.add_argument("--dask", default=None, metavar="local|ADDRESS",
                       help="run on dask.distributed: `local` starts a LocalCluster of --jobs "
                            "single-threaded workers; an address (tcp://host:8786) connects "
                            "to a running scheduler (its workers must see DIR)")
    where.add_argument("--jobs", type=int, default=None, metavar="N",
                       help=f"worker processes (default {DEFAULT_JOBS}; 1 = serially in this "
                            "process)")
    where.add_argument("--no-figures", action="store_true", help="write the tables only")

    fail = subparsers.add_parser(
        "failure", parents=[quiet, where], formatter_class=formatter, epilog=EXIT_CODES,
        help="agents fail mid-maneuver: does the load recover? (resumable, parallel)",
        description="Run the failure study of SPEC.toml (see studies/failure.py and "
        "examples/failure.toml): every allocator x failed agent x failure time x detection "
        "delay x kind x rope model x force limit is one closed-loop run. Writes "
        "manifest.json, failure.csv (one row per run: recovery time, peak errors, survivor "
        "tensions, separation, infeasible / ill-posed samples, divergence), runs/<run_id>/ "
        "and figures/ (rope forces around the failure, load-error transients per "
        "allocator, outcomes). Running it again computes only what is missing.")
    fail.add_argument("spec", metavar="SPEC.toml", help="the failure-study spec")
    fail.add_argument("--out", default=None, metavar="DIR",
                      help="output folder (default: results/failure/<spec name>)")
    fail.add_argument("--force", action="store_true", help="recompute every run")
    fail.set_defaults(handler=cmd_failure)

    surv = subparsers.add_parser(
        "survivability", parents=[quiet, where], formatter_class=formatter,
        epilog=EXIT_CODES,
        help="which failures leave a feasible allocation, per allocator",
        description="Map where the allocation problem (10)-(13) stays FEASIBLE with agents "
        "out of service: along the helix (the wrench of a perfect controller), over load "
        "accelerations and over load attitudes (see studies/survivability.py), for the "
        "exact program (sqp) and its convex inner approximations (socp cones, qp "
        "polyhedra). The force bound is the scenario's: --set allocation.force_limit=thrust "
        "for the thrust margin. Writes survivability.csv, survivability_summary.csv, "
        "figures/ and manifest.json, and prints the summary.")
    surv.add_argument("scenario", nargs="?", metavar="SCENARIO.toml",
                      help="a scenario file (default: the paper's Section 7 scenario)")
    surv.add_argument("--set", action="append", metavar="KEY=VALUE", default=[],
                      help="override a dotted scenario field (repeatable), e.g. "
                           "--set allocation.force_limit=thrust")
    surv.add_argument("--allocators", nargs="+", metavar="SPEC", default=None,
                      help="allocator specs (default: "
                           f"{' '.join(SURVIVABILITY_ALLOCATORS)})")
    surv.add_argument("--failures", nargs="+", metavar="AGENTS", default=None,
                      help="failure sets: agents from 0, `+` for several (0 2 0+2), `none` "
                           "for the intact set (default: none, every agent, pairs when n > 4)")
    surv.add_argument("--grid", default=None, metavar="GRID.toml",
                      help="the map's grid (keys of studies.survivability.SurvivabilityGrid; "
                           "see examples/survivability.toml); default: the built-in grid")
    surv.add_argument("--out", default="results/survivability", metavar="DIR",
                      help="output folder (default: results/survivability)")
    surv.set_defaults(handler=cmd_survivability)


# -- commands ------------------------------------------------------------------------------
def cmd_failure(args: argparse.Namespace) -> int:
    from .console import table
    from .failure import FailureSpec, run_failure_study

    spec = FailureSpec.from_toml(Path(args.spec))
    out = Path(args.out) if args.out else Path("results") / "failure" / spec.name
    jobs = DEFAULT_JOBS if args.jobs is None else args.jobs
    result = run_failure_study(spec, out, dask=args.dask, jobs=jobs, force=args.force,
                               progress=not args.quiet, figures=not args.no_figures)
    frame = result.table
    print(f"{spec.name}: {len(frame)} runs ({result.computed} computed, {result.skipped} "
          f"already complete, {result.failed} raised)")
    present = [(c, h) for c, h in TABLE if c in frame]
    rows = [[_plain(r[c]) for c, _ in present] for _, r in frame.iterrows()]
    print(table(rows, [h for _, h in present]))
    for _, row in frame[frame.status == "error"].head(5).iterrows():
        print(f"  error in {row.run_id} ({row.allocator}): {row.error}")
    print(f"wrote {out}")
    return 1 if (frame.status == "error").any() else 0


def cmd_survivability(args: argparse.Namespace) -> int:
    from .console import table
    from .manifest import build_manifest, write_manifest
    from .scenario import Scenario
    from .survivability import SurvivabilityGrid, print_progress, survivability

    scenario = Scenario.paper() if args.scenario is None else Scenario.from_toml(
        Path(args.scenario))
    values = parse_assignments(args.set)
    if values:
        scenario = scenario.with_values(values)
    grid = SurvivabilityGrid() if args.grid is None else read_grid(args.grid)
    allocators = list(args.allocators or SURVIVABILITY_ALLOCATORS)
    failures = None if args.failures is None else [parse_failure_set(s, "--failures")
                                                   for s in args.failures]
    jobs = DEFAULT_JOBS if args.jobs is None else args.jobs
    result = survivability(scenario, allocators, grid=grid, failure_sets=failures,
                           dask=args.dask, jobs=jobs, progress=print_progress(not args.quiet))
    out = Path(args.out)
    result.write(out, figures=not args.no_figures)
    bound = scenario.rope_force_bound()
    write_manifest(out, build_manifest(
        "survivability", argv=["squadlift", *getattr(args, "argv", [])],
        scenario=scenario.to_dict(), allocators=allocators, grid=grid.to_dict(),
        failure_sets=[list(s) for s in result.failure_sets], force_bound=bound))
    summary = result.summary()
    print(f"{scenario.name}: {grid.size} points x {len(result.failure_sets)} failure sets x "
          f"{len(allocators)} allocators; rope bound "
          + ("none" if bound is None else f"{bound:.4g} N"))
    rows = [[r.map_name, r.ropes, r.allocator, int(r.points), int(r.feasible),
             int(r.ill_posed), _plain(r.exact_only)] for r in summary.itertuples()]
    print(table(rows, ["map", "ropes out", "allocator", "points", "feasible", "ill-posed",
                       "exact only"]))
    print(f"wrote {out}")
    return 0


# -- helpers -------------------------------------------------------------------------------
def parse_failure_set(text: str, where: str = "--failures") -> tuple[int, ...]:
    """``"0"`` -> ``(0,)``, ``"0+2"`` -> ``(0, 2)``, ``"none"`` -> ``()``."""
    if text.strip().lower() == "none":
        return ()
    try:
        return tuple(int(part) for part in text.split("+"))
    except ValueError:
        raise ScenarioError(where, text, "must be agents from 0 joined by +, e.g. 0 or 0+2, "
                            "or none") from None


def read_grid(path: str | os.PathLike[str]):
    """A ``SurvivabilityGrid`` from a TOML file: its keys at the top level or in ``[grid]``."""
    from .survivability import SurvivabilityGrid

    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise ScenarioError("--grid", str(path), f"cannot be read: {exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError("--grid", str(path), f"is not valid TOML: {exc}") from exc
    if set(data) == {"grid"}:
        data = data["grid"]
    return SurvivabilityGrid.from_dict(data)


def _plain(value: Any) -> Any:
    value = value.item() if hasattr(value, "item") else value
    if isinstance(value, float) and math.isnan(value):
        return float("nan")
    return value


def main(argv: list[str] | None = None) -> int:
    """``python -m studies.failure_cli ARGS`` is ``squadlift ARGS`` (the commands live in its
    parser; this keeps the module runnable on its own)."""
    from .cli import main as squadlift_main

    return squadlift_main(argv)


if __name__ == "__main__":
    sys.exit(main())
