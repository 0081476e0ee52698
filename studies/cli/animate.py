"""``squadlift animate``: a GIF or MP4 of a saved run; and ``--animate`` of ``run``,
``compare``, ``sweep`` and ``failure`` (``animate_option``, ``animate_folders``).

    squadlift animate RUN_FOLDER [--fps 10] [--speed 1] [--start S] [--end S]
                      [--format gif|mp4] [--out FILE]
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable
from pathlib import Path

from .options import EXIT_CODES, FORMATTER

ANIMATION = "animation.gif"
"""The file ``--animate`` writes beside a run's figures."""


def register(sub) -> None:
    """Add ``animate`` to ``sub`` (the ``add_subparsers()`` of the ``squadlift`` parser)."""
    ani = sub.add_parser(
        "animate", formatter_class=FORMATTER, epilog=EXIT_CODES,
        help="animate a saved run (GIF, or MP4 through ffmpeg)",
        description="Animate a saved run folder (timeseries.parquet or .csv, scenario.toml) "
        "without "
        "simulating: the load's box and tie points, the ropes coloured by tension (dashed "
        "when slack, two red stubs when cut), the quad-rotors with trails, the load's "
        "reference, the time, the gust pulses and the failure events. GIF needs nothing "
        "but Pillow; MP4 uses the ffmpeg of the imageio-ffmpeg package (or one on PATH).")
    ani.add_argument("run_folder", metavar="RUN_FOLDER", help="a run folder written by squadlift")
    ani.add_argument("--fps", type=float, default=10.0, help="frames per second (default 10)")
    ani.add_argument("--speed", type=float, default=1.0,
                     help="simulated seconds per second of video (default 1)")
    ani.add_argument("--start", type=float, default=None, metavar="S",
                     help="first simulated time (s; default: the run's start)")
    ani.add_argument("--end", type=float, default=None, metavar="S",
                     help="last simulated time (s; default: the run's end)")
    ani.add_argument("--format", choices=("gif", "mp4"), default=None,
                     help="default: from --out's suffix, else gif")
    ani.add_argument("--out", default=None, metavar="FILE",
                     help="output file (default: RUN_FOLDER/figures/animation.<format>)")
    ani.set_defaults(handler=cmd_animate)


def cmd_animate(args: argparse.Namespace) -> int:
    from ..plots.animation import animate

    folder = Path(args.run_folder)
    fmt = args.format or (Path(args.out).suffix.lstrip(".") if args.out else "") or "gif"
    out = Path(args.out) if args.out else folder / "figures" / f"animation.{fmt}"
    path = animate(folder, out, fps=args.fps, speed=args.speed, start=args.start,
                   end=args.end, format=fmt)
    print(f"wrote {path}")
    return 0


def animate_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--animate`` (off by default) to a subcommand that writes runs."""
    parser.add_argument("--animate", action="store_true",
                        help=f"also write {ANIMATION} of each run beside its figures "
                             "(10 fps, real time; see `squadlift animate` for options)")


def animate_folders(pairs: Iterable[tuple[Path, Path]], quiet: bool = False) -> list[Path]:
    """Animate each ``(run_folder, out_file)``, skipping runs with fewer than two samples and
    animations already newer than their run's time series (a resumed study); returns the
    files written."""
    from ..errors import ScenarioError
    from ..loop.run_files import TIMESERIES, table_file
    from ..plots.animation import animate

    written = []
    for run, out in pairs:
        series = table_file(run, TIMESERIES)
        if series is None:
            continue
        series = Path(series.path)
        if out.is_file() and out.stat().st_mtime >= series.stat().st_mtime:
            continue
        try:
            written.append(animate(run, out))
        except ScenarioError as exc:  # a run too short to animate
            print(f"squadlift: not animated: {exc}", file=sys.stderr)
    if written and not quiet:
        print(f"animated {len(written)} run(s)")
    return written


def batch_runs(out: Path) -> list[tuple[Path, Path]]:
    """``(runs/<run_id>, runs/<run_id>/animation.gif)`` of a sweep or failure folder."""
    runs = out / "runs"
    if not runs.is_dir():
        return []
    return [(run, run / ANIMATION) for run in sorted(runs.iterdir()) if run.is_dir()]
