"""``squadlift view``: one self-contained, offline ``view.html`` of saved runs.

    squadlift view RUN_FOLDER [RUN_FOLDER ...] [--out FILE] [--labels NAME ...]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ..errors import ScenarioError
from .options import EXIT_CODES, FORMATTER

MAX_RUNS = 8
"""Most runs one page shows (a compare folder expands to its runs)."""


def register(sub) -> None:
    """Add ``view`` to ``sub`` (the ``add_subparsers()`` of the ``squadlift`` parser)."""
    vw = sub.add_parser(
        "view", formatter_class=FORMATTER, epilog=EXIT_CODES,
        help="an interactive 3-D view of saved runs (one offline HTML page)",
        description="Write one self-contained view.html (plotly.js inlined, works offline) "
        "of one or more saved runs, without simulating: the 3-D scene with a time slider and "
        "play/pause, the rope tensions and the load's error under it with a cursor at the "
        "current time. Several runs share the scene, every run after the first ghosted. A "
        "compare folder stands for its runs.")
    vw.add_argument("run_folders", nargs="+", metavar="RUN_FOLDER",
                    help="run folders (or a compare folder)")
    vw.add_argument("--out", default=None, metavar="FILE",
                    help="output page (default: view.html in the folder given, or with "
                         "several, in the folder that holds them all)")
    vw.add_argument("--labels", nargs="+", default=None, metavar="NAME",
                    help="one legend name per run (default: scenario / allocator)")
    vw.set_defaults(handler=cmd_view)


def run_folders(folders: list[str]) -> list[Path]:
    """The run folders given, a folder with ``runs/*/`` run folders standing for its runs.

    Raises
    ------
    ScenarioError
        A folder that is neither, or more than ``MAX_RUNS`` runs.
    """
    from ..loop.run_files import has_timeseries

    out = []
    for name in folders:
        folder = Path(name)
        if has_timeseries(folder):
            out.append(folder)
            continue
        runs = sorted({p.parent for p in folder.glob("runs/*/timeseries.*")
                       if p.suffix in (".parquet", ".csv")})
        if not runs:
            raise ScenarioError("RUN_FOLDER", str(folder), "is not a run folder (no "
                                "timeseries.parquet or .csv) nor a folder of runs "
                                "(no runs/*/)")
        out += runs
    if len(out) > MAX_RUNS:
        raise ScenarioError("RUN_FOLDER", [str(p) for p in out],
                            f"{len(out)} runs; one page shows at most {MAX_RUNS}: name them")
    return out


def cmd_view(args: argparse.Namespace) -> int:
    from ..plots.viewer import write_view

    runs = run_folders(args.run_folders)
    if args.out:
        out = Path(args.out)
    elif len(args.run_folders) == 1:
        out = Path(args.run_folders[0]) / "view.html"
    else:
        out = Path(os.path.commonpath([p.resolve() for p in runs])) / "view.html"
    path = write_view(runs, out, labels=args.labels)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB, {len(runs)} run(s))")
    return 0
