"""What the figure scripts of saved runs share: their command line (run folders, ``--out``,
``--labels``) and reading one run folder back (its time series and its scenario)."""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path

import pandas as pd

from studies.loop.run_files import read_table
from studies.scenario import Scenario


def figure_arguments(description: str, default_out: str,
                     argv: list[str] | None = None) -> argparse.Namespace:
    """``runs`` (folders, one or more), ``out`` (the PNG) and ``labels`` (one per run, or
    ``None`` for the folder names)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, default=Path(default_out))
    parser.add_argument("--labels", nargs="*", default=None)
    return parser.parse_args(argv)


def read_run(folder: Path) -> tuple[pd.DataFrame, Scenario]:
    """A saved run's time series (Parquet or CSV) and scenario."""
    ts = read_table(folder, "timeseries")
    return ts, Scenario.from_dict(tomllib.loads((folder / "scenario.toml").read_text()), "")


def finish_figure(fig, args: argparse.Namespace, title: str,
                  rows: list[dict] | None = None) -> int:
    """Title ``fig``, write it to ``args.out`` (a PNG), print ``rows`` (a table, when given)
    and where the figure went; returns the exit code 0."""
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    if rows is not None:
        with pd.option_context("display.width", 160):
            print(pd.DataFrame(rows).round(3).to_string(index=False))
    print(f"wrote {args.out}")
    return 0


def label_of(args: argparse.Namespace, k: int) -> str:
    """The label of run ``k``: the one given, else its folder's name."""
    return args.labels[k] if args.labels and k < len(args.labels) else args.runs[k].name
