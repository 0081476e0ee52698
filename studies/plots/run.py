"""Figures as matplotlib PNGs, from saved tables (so they can be redrawn without simulating).

One run (``timeseries`` columns of ``studies.loop.result``):
``rope_forces`` (the paper's Fig. 3, gust centres marked), ``maneuver_3d`` (Fig. 4: load,
quad-rotors and ropes at several instants), ``adaptive_weights`` (Fig. 5 and 6: W_xi, W_eta of
quad-rotor 1), ``tracking_error`` (load position and attitude error).
Several runs (``{label: timeseries}``): ``compare_rope_forces``, ``compare_solve_times``,
``compare_tracking``. ``write_run_figures`` / ``write_comparison_figures`` save them all.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..errors import ScenarioError  # noqa: E402
from ..files import save_figure  # noqa: E402


def _count(ts: pd.DataFrame) -> int:
    return sum(1 for c in ts.columns if c.startswith("F") and c[1:].isdigit())


def _gusts(ax, gust_times: Sequence[float]) -> None:
    for k, tc in enumerate(gust_times):
        ax.axvline(tc, color="0.6", ls="--", lw=0.8,
                   label="gust centres (x, y, z)" if k == 0 else None)


def rope_forces(ts: pd.DataFrame, gust_times: Sequence[float] = (25.0, 35.0, 40.0),
                title: str = "") -> Figure:
    """|F_i| over time (Fig. 3): allocated (solid) and applied to the load (dotted)."""
    fig, ax = plt.subplots(figsize=(8, 4.2))
    for i in range(1, _count(ts) + 1):
        line, = ax.plot(ts.t, ts[f"F{i}"], lw=1.2, label=f"|F{i}|")
        if not np.allclose(ts[f"F{i}"], ts[f"T{i}"], atol=1e-9):
            ax.plot(ts.t, ts[f"T{i}"], lw=0.8, ls=":", color=line.get_color())
    _gusts(ax, gust_times)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("rope force (N)")
    ax.set_title(title or "Rope forces (allocated solid, applied dotted)")
    ax.grid(alpha=0.3)
    ax.legend(ncol=3, fontsize=8)
    return fig


def maneuver_3d(ts: pd.DataFrame, instants: int = 6, title: str = "",
                tie_points: np.ndarray | None = None) -> Figure:
    """Load path, quad-rotor paths and the ropes at ``instants`` times (Fig. 4).

    With ``tie_points`` ``(n, 3)`` (body frame) the ropes start at the tie points, else at
    the load's centre.

    Raises
    ------
    ScenarioError
        ``tie_points`` does not hold one point ``(3,)`` per quad-rotor of ``ts``.
    """
    from dynamics.rotations import rotation

    n = _count(ts)
    if tie_points is not None:
        tie_points = np.asarray(tie_points, dtype=float)
        if tie_points.shape != (n, 3):
            raise ScenarioError("tie_points", tie_points.tolist(), f"must be {n} points "
                                f"(n, 3), one per quad-rotor of the run")
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(ts.load_x, ts.load_y, ts.load_z, color="k", lw=1.5, label="load")
    ax.plot(ts.ref_x, ts.ref_y, ts.ref_z, color="k", lw=0.6, ls="--", label="load reference")
    for i in range(1, n + 1):
        ax.plot(ts[f"q{i}_x"], ts[f"q{i}_y"], ts[f"q{i}_z"], lw=0.7, label=f"quad {i}")
    rows = np.linspace(0, len(ts) - 1, instants).astype(int)
    for k in rows:
        row = ts.iloc[k]
        load = np.array([row.load_x, row.load_y, row.load_z])
        ends = np.tile(load, (n, 1))
        if tie_points is not None:
            rot = rotation(np.array([row.load_phi, row.load_theta, row.load_psi]))
            ends = load + tie_points @ rot.T
            ax.plot(*np.vstack([ends, ends[:1]]).T, color="k", lw=0.8)
        for i in range(1, n + 1):
            quad = np.array([row[f"q{i}_x"], row[f"q{i}_y"], row[f"q{i}_z"]])
            ax.plot(*np.column_stack([ends[i - 1], quad]), color="0.5", lw=0.5)
            ax.scatter(*quad, s=8, color="C3")
        ax.scatter(*load, s=14, color="k")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(title or "Transport maneuver")
    ax.legend(fontsize=7, loc="upper left")
    return fig


def adaptive_weights(weights: np.ndarray, t: np.ndarray, title: str = "") -> Figure:
    """W_xi and W_eta of quad-rotor 1 over time (Fig. 5, 6); ``weights`` ``(k, 2, n2+1, 3)``."""
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for channel, (ax, name) in enumerate(zip(axes, ("W_xi", "W_eta"), strict=True)):
        flat = weights[:, channel].reshape(len(t), -1)
        ax.plot(t, flat, lw=0.7)
        ax.set_ylabel(f"{name} entries")
        ax.grid(alpha=0.3)
    axes[0].set_title(title or "Adaptive output weights of quad-rotor 1 (Fig. 5, 6)")
    axes[-1].set_xlabel("t (s)")
    return fig


def tracking_error(ts: pd.DataFrame, gust_times: Sequence[float] = (25.0, 35.0, 40.0),
                   title: str = "") -> Figure:
    """Load position error (m) and attitude error (rad), and the quad-rotors' tracking error."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    axes[0].plot(ts.t, ts.load_pos_err, color="k")
    axes[0].set_ylabel("load |e_xi| (m)")
    axes[1].plot(ts.t, ts.load_att_err, color="k")
    axes[1].set_ylabel("load |e_eta| (rad)")
    for i in range(1, _count(ts) + 1):
        axes[2].plot(ts.t, ts[f"q{i}_err"], lw=0.8, label=f"quad {i}")
    axes[2].set_ylabel("quad |e_xi| (m)")
    axes[2].legend(ncol=4, fontsize=8)
    for ax in axes:
        _gusts(ax, gust_times)
        ax.grid(alpha=0.3)
    axes[0].set_title(title or "Tracking errors")
    axes[-1].set_xlabel("t (s)")
    return fig


def compare_rope_forces(runs: Mapping[str, pd.DataFrame],
                        gust_times: Sequence[float] = (25.0, 35.0, 40.0)) -> Figure:
    """One panel per rope, |F_i| of every allocator overlaid."""
    n = max(_count(ts) for ts in runs.values())
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.9 * n + 1), sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0], start=1):
        for label, ts in runs.items():
            if f"F{i}" in ts:
                ax.plot(ts.t, ts[f"F{i}"], lw=0.9, label=label)
        _gusts(ax, gust_times)
        ax.set_ylabel(f"|F{i}| (N)")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, ncol=2)
    axes[0, 0].set_title("Rope forces by allocator")
    axes[-1, 0].set_xlabel("t (s)")
    return fig


def compare_solve_times(runs: Mapping[str, pd.DataFrame]) -> Figure:
    """Distribution of each allocator's solve time per sample (log scale)."""
    fig, ax = plt.subplots(figsize=(8, 0.5 * len(runs) + 2))
    labels = list(runs)
    data = [np.maximum(runs[k].alloc_time.to_numpy() * 1e3, 1e-4) for k in labels]
    ax.boxplot(data, orientation="horizontal", tick_labels=labels, showfliers=True, whis=(5, 95))
    ax.set_xscale("log")
    ax.set_xlabel("solve time per sample (ms); whiskers 5-95 %")
    ax.set_title("Allocation time in the closed loop")
    ax.grid(alpha=0.3, axis="x")
    return fig


def compare_tracking(runs: Mapping[str, pd.DataFrame],
                     gust_times: Sequence[float] = (25.0, 35.0, 40.0)) -> Figure:
    """Load position error and mean quad-rotor tracking error, every allocator overlaid."""
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for label, ts in runs.items():
        axes[0].plot(ts.t, ts.load_pos_err, lw=0.9, label=label)
        quad = ts[[c for c in ts.columns if c.endswith("_err") and c[0] == "q"
                   and c[1:-4].isdigit()]].mean(axis=1)
        axes[1].plot(ts.t, quad, lw=0.9, label=label)
    axes[0].set_ylabel("load |e_xi| (m)")
    axes[1].set_ylabel("mean quad |e_xi| (m)")
    for ax in axes:
        _gusts(ax, gust_times)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    axes[0].set_title("Tracking by allocator")
    axes[-1].set_xlabel("t (s)")
    return fig


def write_run_figures(folder: str | os.PathLike[str], ts: pd.DataFrame,
                      weights: np.ndarray | None = None,
                      gust_times: Sequence[float] = (25.0, 35.0, 40.0),
                      title: str = "", tie_points: np.ndarray | None = None) -> list[Path]:
    """Save the one-run figures into ``folder``; returns the paths written."""
    out = Path(folder)
    made = [("rope_forces.png", rope_forces(ts, gust_times, title)),
            ("maneuver_3d.png", maneuver_3d(ts, title=title, tie_points=tie_points)),
            ("tracking_error.png", tracking_error(ts, gust_times, title))]
    if weights is not None and len(weights) == len(ts):
        made.append(("adaptive_weights.png", adaptive_weights(weights, ts.t.to_numpy(), title)))
    return _save(out, made)


def write_comparison_figures(folder: str | os.PathLike[str], runs: Mapping[str, pd.DataFrame],
                             gust_times: Sequence[float] = (25.0, 35.0, 40.0)) -> list[Path]:
    """Save the overlay figures into ``folder``; returns the paths written."""
    out = Path(folder)
    return _save(out, [("compare_rope_forces.png", compare_rope_forces(runs, gust_times)),
                       ("compare_solve_times.png", compare_solve_times(runs)),
                       ("compare_tracking.png", compare_tracking(runs, gust_times))])


def _save(out: Path, made: list[tuple[str, Figure]]) -> list[Path]:
    paths = []
    for name, fig in made:
        paths.append(save_figure(out / name, fig))
        plt.close(fig)
    return paths
