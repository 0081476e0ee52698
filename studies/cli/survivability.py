"""``squadlift survivability``: which failures leave a feasible allocation, per allocator.

    squadlift survivability [SCENARIO.toml] [--set KEY=VALUE ...] [--allocators SPEC ...]
                      [--failures AGENTS ...] [--grid GRID.toml] [--out DIR]
                      [--dask local|ADDRESS] [--jobs N] [--no-figures] [-q]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ..errors import ScenarioError
from .options import (
    EXIT_CODES,
    FORMATTER,
    command_line,
    jobs,
    load_scenario,
    parallel_options,
    quiet_options,
    writable_folder,
)

SURVIVABILITY_ALLOCATORS = ("sqp", "socp:cone=inscribed", "socp:cone=linearized",
                            "qp:backend=daqp")
"""The exact program and the three inner approximations."""


def register(sub) -> None:
    """Add ``survivability`` to ``sub`` (the ``add_subparsers()`` of the ``squadlift``
    parser)."""
    surv = sub.add_parser(
        "survivability", parents=[quiet_options(), parallel_options()],
        formatter_class=FORMATTER, epilog=EXIT_CODES,
        help="which failures leave a feasible allocation, per allocator",
        description="Map where the allocation problem (10)-(13) stays FEASIBLE with agents "
        "out of service: along the helix (the wrench of a perfect controller), over load "
        "accelerations and over load attitudes (see studies/failure/survivability_map.py), "
        "for the exact program (sqp) and its convex inner approximations (socp cones, qp "
        "polyhedra). The force bound is the scenario's: --set allocation.force_limit=thrust "
        "for the thrust margin. Writes survivability.csv, survivability_summary.csv, "
        "figures/ and manifest.json, and prints the summary.")
    surv.add_argument("--no-figures", action="store_true", help="write the tables only")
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
                      help="the map's grid (keys of studies.failure.SurvivabilityGrid; "
                           "see examples/survivability.toml); default: the built-in grid")
    surv.add_argument("--out", default="results/survivability", metavar="DIR",
                      help="output folder (default: results/survivability)")
    surv.set_defaults(handler=cmd_survivability)


def cmd_survivability(args: argparse.Namespace) -> int:
    from ..batch.manifest import build_manifest, write_manifest
    from ..failure.survivability_map import SurvivabilityGrid, print_progress, survivability
    from .console import plain, table

    scenario = load_scenario(args.scenario, args.set)
    grid = SurvivabilityGrid() if args.grid is None else read_grid(args.grid)
    allocators = list(args.allocators or SURVIVABILITY_ALLOCATORS)
    out = writable_folder(args.out)
    failures = None if args.failures is None else [parse_failure_set(s, "--failures")
                                                   for s in args.failures]
    result = survivability(scenario, allocators, grid=grid, failure_sets=failures,
                           dask=args.dask, jobs=jobs(args),
                           progress=print_progress(not args.quiet))
    result.write(out, figures=not args.no_figures)
    bound = scenario.rope_force_bound()
    write_manifest(out, build_manifest(
        "survivability", argv=command_line(args),
        scenario=scenario.to_dict(), allocators=allocators, grid=grid.to_dict(),
        failure_sets=[list(s) for s in result.failure_sets], force_bound=bound))
    summary = result.summary()
    print(f"{scenario.name}: {grid.size} points x {len(result.failure_sets)} failure sets x "
          f"{len(allocators)} allocators; rope bound "
          + ("none" if bound is None else f"{bound:.4g} N"))
    rows = [[r.map_name, r.ropes, r.allocator, int(r.points), int(r.feasible),
             int(r.ill_posed), plain(r.exact_only)] for r in summary.itertuples()]
    print(table(rows, ["map", "ropes out", "allocator", "points", "feasible", "ill-posed",
                       "exact only"]))
    print(f"wrote {out}")
    return 0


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
    from ..failure.survivability_grid import SurvivabilityGrid

    return SurvivabilityGrid.from_toml(Path(path), "--grid")
