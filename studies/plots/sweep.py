"""Figures of a sweep, drawn from its ``summary.csv`` alone (``squadlift figures`` redraws them).

``metric_vs_parameter``: one metric against one swept parameter, one line per allocator
(the mean over every other parameter and seed, with each run as a faint dot); runs whose
status is not ``ok`` are left out and counted in the title. Numeric parameters get a numeric
axis; others (names, vectors) one tick per value. With nothing swept, ``metric_by_allocator``
is a bar per allocator. ``write_sweep_figures`` saves ``<metric>_vs_<parameter>.png`` (dots
in a parameter's name become ``-``) or ``<metric>_by_allocator.png``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..files import save_figure  # noqa: E402


def _ok(summary: pd.DataFrame) -> tuple[pd.DataFrame, int]:
    ok = summary[summary.status == "ok"] if "status" in summary else summary
    return ok, len(summary) - len(ok)


def _colours(summary: pd.DataFrame) -> dict[str, str]:
    """One colour per allocator of the whole sweep (the same in every figure)."""
    labels = dict.fromkeys(summary.allocator) if "allocator" in summary else {}
    return {label: f"C{i % 10}" for i, label in enumerate(labels)}


def _title(metric: str, dropped: int, extra: str = "") -> str:
    note = f" ({dropped} runs not ok, not shown)" if dropped else ""
    return f"{metric}{extra}{note}"


def metric_vs_parameter(summary: pd.DataFrame, metric: str, parameter: str) -> Figure:
    """``metric`` against ``parameter``, one line per allocator (see the module docstring)."""
    ok, dropped = _ok(summary)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    x_all = pd.to_numeric(summary[parameter], errors="coerce")
    numeric = bool(len(summary)) and not x_all.isna().any()
    categories = list(dict.fromkeys(summary[parameter].astype(str)))
    colours = _colours(summary)
    for label, group in ok.groupby("allocator", sort=False):
        y = pd.to_numeric(group[metric], errors="coerce")
        if numeric:
            x = pd.to_numeric(group[parameter])
        else:
            x = group[parameter].astype(str).map({c: i for i, c in enumerate(categories)})
        means = y.groupby(x).mean().sort_index()
        ax.plot(means.index, means.to_numpy(), marker="o", lw=1.2, label=str(label),
                color=colours[label])
        ax.scatter(x, y, s=10, alpha=0.35, color=colours[label])
    if not numeric:
        ax.set_xticks(range(len(categories)), categories, rotation=20, fontsize=8)
    ax.set_xlabel(parameter)
    ax.set_ylabel(metric)
    ax.set_title(_title(metric, dropped, f" vs {parameter}"))
    ax.grid(alpha=0.3)
    if len(ok):
        ax.legend(fontsize=8)
    return fig


def metric_by_allocator(summary: pd.DataFrame, metric: str) -> Figure:
    """The mean of ``metric`` per allocator (runs as dots)."""
    ok, dropped = _ok(summary)
    fig, ax = plt.subplots(figsize=(7, 0.45 * max(1, ok.allocator.nunique()) + 2))
    labels = list(dict.fromkeys(ok.allocator))
    for i, label in enumerate(labels):
        y = pd.to_numeric(ok[ok.allocator == label][metric], errors="coerce")
        ax.barh(i, y.mean(), color="C0", alpha=0.6)
        ax.scatter(y, np.full(len(y), i), s=10, color="k")
    ax.set_yticks(range(len(labels)), labels, fontsize=8)
    ax.set_xlabel(metric)
    ax.set_title(_title(metric, dropped, " by allocator"))
    ax.grid(alpha=0.3, axis="x")
    return fig


def write_sweep_figures(folder: str | os.PathLike[str], summary: pd.DataFrame,
                        parameters: Sequence[str], metrics: Sequence[str]) -> list[Path]:
    """Save every metric against every swept parameter (or per allocator) into ``folder``;
    metrics or parameters missing from ``summary`` are skipped. Returns the paths."""
    out = Path(folder)
    paths = []
    metrics = [m for m in metrics if m in summary]
    parameters = [p for p in parameters if p in summary]
    for metric in metrics:
        if parameters:
            made = [(f"{metric}_vs_{p.replace('.', '-')}.png",
                     metric_vs_parameter(summary, metric, p)) for p in parameters]
        else:
            made = [(f"{metric}_by_allocator.png", metric_by_allocator(summary, metric))]
        for name, fig in made:
            paths.append(save_figure(out / name, fig))
            plt.close(fig)
    return paths
