"""``squadlift figures``: redraw the figures of a saved run, compare, sweep or failure folder;
and the figures that ``run`` and ``compare`` write (``run_figures``, ``compare_figures``)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..errors import ScenarioError
from .options import EXIT_CODES, FORMATTER


def register(sub) -> None:
    """Add ``figures`` to ``sub`` (the ``add_subparsers()`` of the ``squadlift`` parser)."""
    fig = sub.add_parser(
        "figures", formatter_class=FORMATTER, epilog=EXIT_CODES,
        help="redraw the figures of a saved run, compare or sweep folder",
        description="Redraw figures/ from the saved tables of a run folder, a compare folder "
        "or a sweep folder, without simulating again.")
    fig.add_argument("result_dir", metavar="RESULT_DIR", help="a folder written by squadlift")
    fig.set_defaults(handler=cmd_figures)


def cmd_figures(args: argparse.Namespace) -> int:
    folder = Path(args.result_dir)
    if not folder.is_dir():
        raise ScenarioError("RESULT_DIR", str(folder), "is not a folder")
    if (folder / "comparison.csv").is_file():
        paths = _compare_folder_figures(folder)
        kind = "compare"
    elif (folder / "failure.csv").is_file():
        from ..failure.study import load_failure_table
        from ..plots.failure import write_failure_figures

        paths = write_failure_figures(folder / "figures", load_failure_table(folder),
                                      folder / "runs")
        kind = "failure"
    elif (folder / "summary.csv").is_file() and (folder / "runs").is_dir():
        from ..batch.sweep import sweep_folder_figures

        paths = sweep_folder_figures(folder)
        kind = "sweep"
    elif _has_timeseries(folder):
        from ..loop.result import SimulationResult

        result = SimulationResult.load(folder)
        paths = run_figures(folder / "figures", result.timeseries, result.weights,
                            result.scenario, f"{result.scenario.get('name', '')} / "
                                             f"{result.allocator}")
        kind = "run"
    else:
        raise ScenarioError("RESULT_DIR", str(folder), "is not a run, compare or sweep folder "
                            "(no timeseries.parquet or .csv, comparison.csv or summary.csv)")
    print(f"{kind} folder {folder}: wrote {len(paths)} figures in {folder / 'figures'}")
    return 0


def _has_timeseries(folder: Path) -> bool:
    from ..loop.run_files import has_timeseries

    return has_timeseries(folder)


def run_figures(folder: Path, timeseries, weights, scenario: dict[str, Any], title: str):
    """The figures of one run (``studies.plots.run.write_run_figures``) in ``folder``."""
    from ..plots.run import write_run_figures
    from ..scenario.model import Scenario

    if len(timeseries) < 2:
        return []
    s = Scenario.from_dict(scenario, "")
    gusts = tuple(s.wind.centre) if s.wind.enabled else ()
    return write_run_figures(folder, timeseries, weights, gusts, title,
                             s.load.tie_point_array())


def compare_figures(out: Path, runs: dict[str, tuple]) -> list[Path]:
    """``figures/compare_*.png`` and ``figures/<k>-<allocator>/`` per run."""
    from ..loop.comparison import run_folder_name
    from ..plots.run import write_comparison_figures
    from ..scenario.model import Scenario

    if not runs:
        return []
    first = Scenario.from_dict(next(iter(runs.values()))[2], "")
    gusts = tuple(first.wind.centre) if first.wind.enabled else ()
    paths = write_comparison_figures(out / "figures", {k: v[0] for k, v in runs.items()
                                                       if len(v[0])}, gusts)
    for k, (label, (ts, weights, scenario)) in enumerate(runs.items()):
        paths += run_figures(out / "figures" / run_folder_name(k, label), ts, weights,
                             scenario, f"{first.name} / {label}")
    return paths


def _compare_folder_figures(folder: Path) -> list[Path]:
    import pandas as pd

    from ..loop.comparison import run_folder_name
    from ..loop.result import SimulationResult

    table = pd.read_csv(folder / "comparison.csv")
    runs = {}
    for k, label in enumerate(table.allocator.astype(str)):
        run = folder / "runs" / run_folder_name(k, label)
        if _has_timeseries(run):
            result = SimulationResult.load(run)
            runs[label] = (result.timeseries, result.weights, result.scenario)
    if not runs:
        raise ScenarioError("RESULT_DIR", str(folder), "holds comparison.csv but no runs/")
    return compare_figures(folder, runs)
