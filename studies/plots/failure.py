"""Figures of the failure study and of the survivability map (matplotlib PNGs, from saved
tables, so they can be redrawn without simulating).

Failure study (``failure.csv`` rows and the runs' time series, Parquet or CSV):
``rope_forces_around_failure`` (one run: |F_i| allocated solid, the tension T_i applied
dotted, the failure and its detection marked, the delay shaded), ``load_error_transients``
(one failure condition: the load's position and attitude errors against the time since the
failure, every allocator overlaid, the recovery threshold dashed, a cross where a run
diverged), ``outcome_grid`` (every run: allocator x condition, coloured by outcome, with the
recovery time). ``write_failure_figures`` saves them all.

Survivability map (``SurvivabilityMap.compared()``): ``helix_strips`` (per allocator,
feasibility along the helix for each failure set), ``feasibility_panels`` (failure sets x
allocators over an acceleration or attitude grid), ``disagreement_panels`` (failure sets x
inner approximations against the exact program). ``write_survivability_figures`` saves them.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.colors import BoundaryNorm, ListedColormap  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from ..files import save_figure  # noqa: E402

CONDITION = ("agents", "failure_time", "detection_delay", "kind", "rope_model",
             "rope_stiffness", "force_limit", "force_bound", "response", "seed")
"""The columns of ``failure.csv`` that define a failure condition (all but the allocator)."""
OUTCOME_COLOURS = {"recovered": "#4daf4a", "load only": "#ffd92f", "not recovered": "#ff7f00",
                   "diverged": "#e41a1c", "error": "#999999"}
FEASIBILITY = (("infeasible", "#f2c4c4"), ("feasible", "#4daf4a"), ("ill-posed", "#404040"))
SYMLOG_ABOVE = 200.0
"""N: a rope-force figure whose peak exceeds this switches to a symlog axis (linear below a
quarter of it), so that the near-singular kN peaks do not flatten the normal forces."""
AGREEMENT = (("neither", "#dddddd"), ("both", "#4daf4a"), ("exact_only", "#ff7f00"),
             ("inner_only", "#e41a1c"), ("ill-posed", "#404040"))


def _count(ts: pd.DataFrame) -> int:
    return sum(1 for c in ts.columns if c.startswith("F") and c[1:].isdigit())


def _mark_failure(ax, failure_time: float, detection_time: float, label: bool) -> None:
    ax.axvline(failure_time, color="k", lw=1.2, label="failure" if label else None)
    if detection_time > failure_time:
        ax.axvspan(failure_time, detection_time, color="0.5", alpha=0.2,
                   label="detection delay" if label else None)
    ax.axvline(detection_time, color="0.35", lw=1.0, ls="--",
               label="detection" if label else None)


def rope_forces_around_failure(ts: pd.DataFrame, failure_time: float, detection_time: float,
                               failed: Sequence[int] = (), title: str = "",
                               before: float = 3.0, after: float | None = None) -> Figure:
    """|F_i| allocated (solid) and the tension T_i applied to the load (dotted) from
    ``before`` s before the failure to ``after`` s after it (default: the end of the run);
    ``failed`` (agents from 0) are drawn thin and grey-labelled."""
    end = ts.t.iloc[-1] if after is None else failure_time + after
    rows = ts[(ts.t >= failure_time - before) & (ts.t <= end)]
    fig, ax = plt.subplots(figsize=(8, 4.2))
    for i in range(1, _count(ts) + 1):
        out = (i - 1) in failed
        line, = ax.plot(rows.t, rows[f"F{i}"], lw=0.9 if out else 1.3,
                        label=f"|F{i}|" + (" (failed)" if out else ""))
        ax.plot(rows.t, rows[f"T{i}"], lw=0.9, ls=":", color=line.get_color())
    _mark_failure(ax, failure_time, detection_time, True)
    forces = rows[[c for c in rows.columns if c[:1] in "FT" and c[1:].isdigit()]].to_numpy()
    if forces.size and float(np.nanmax(forces)) > SYMLOG_ABOVE:
        ax.set_yscale("symlog", linthresh=SYMLOG_ABOVE / 4)  # near-singular peaks: kN
        ax.set_ylim(bottom=0.0)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("rope force (N)")
    ax.set_title(title or "Rope forces around the failure (allocated solid, applied dotted)")
    ax.grid(alpha=0.3)
    ax.legend(ncol=3, fontsize=8)
    return fig


def load_error_transients(runs: Mapping[str, pd.DataFrame], failure_time: float,
                          detection_time: float, threshold: float | None = None,
                          diverged: Mapping[str, bool] | None = None, title: str = "",
                          before: float = 3.0) -> Figure:
    """Load position error (m, log scale) and attitude error (rad) against ``t - t_f``, one
    line per allocator (``runs``: label -> timeseries); ``threshold`` dashed; a cross at
    the last sample of a run that ``diverged``."""
    diverged = diverged or {}
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for k, (label, ts) in enumerate(runs.items()):
        rows = ts[ts.t >= failure_time - before]
        if not len(rows):
            continue
        x = rows.t - failure_time
        colour = f"C{k % 10}"
        axes[0].plot(x, np.maximum(rows.load_pos_err, 1e-6), lw=1.0, color=colour, label=label)
        axes[1].plot(x, rows.load_att_err, lw=1.0, color=colour)
        if diverged.get(label):
            axes[0].plot(x.iloc[-1], max(rows.load_pos_err.iloc[-1], 1e-6), "x", ms=9,
                         mew=2, color=colour)
            axes[1].plot(x.iloc[-1], rows.load_att_err.iloc[-1], "x", ms=9, mew=2,
                         color=colour)
    for j, ax in enumerate(axes):
        _mark_failure(ax, 0.0, detection_time - failure_time, j == 0)
        ax.grid(alpha=0.3)
    if threshold is not None and math.isfinite(threshold):
        axes[0].axhline(threshold, color="k", ls="--", lw=0.8, label="recovery threshold")
    axes[0].set_yscale("log")
    axes[0].set_ylabel("load |e_xi| (m)")
    axes[1].set_ylabel("load |e_eta| (rad)")
    axes[1].set_xlabel("t - t_failure (s)")
    axes[0].legend(fontsize=7, ncol=2)
    axes[0].set_title(title or "Load error after the failure (x: diverged)")
    return fig


def condition_label(row: Mapping | pd.Series) -> str:
    """A short text for a failure condition (a ``failure.csv`` row)."""
    rope = str(row["rope_model"])
    if rope == "elastic" and _finite(row.get("rope_stiffness")):
        rope += f" k={float(row['rope_stiffness']):g}"
    limit = str(row["force_limit"])
    if limit != "none" and _finite(row.get("force_bound")):
        limit += f" {float(row['force_bound']):.3g} N"
    text = (f"rope {row['ropes']} {row['kind']} at {float(row['failure_time']):g} s, "
            f"delay {float(row['detection_delay']):g} s, {rope}, bound {limit}")
    if isinstance(row.get("response"), str) and row["response"] != "base":
        text += f", {row['response']}"
    if _finite(row.get("seed")):
        text += f", seed {int(float(row['seed']))}"
    return text


def _finite(value: object) -> bool:
    try:
        return math.isfinite(float(value))  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return False


def outcome_grid(table: pd.DataFrame) -> Figure:
    """Every run of ``failure.csv``: rows allocators, columns conditions, coloured by
    ``outcome``; the cell text is the recovery time (s) or what went wrong."""
    allocators = list(dict.fromkeys(table.allocator))
    conditions = list(dict.fromkeys(condition_label(r) for _, r in table.iterrows()))
    fig, ax = plt.subplots(figsize=(1.1 * len(allocators) + 5.5,
                                    0.42 * len(conditions) + 1.8))
    for _, row in table.iterrows():
        x, y = allocators.index(row.allocator), conditions.index(condition_label(row))
        outcome = str(row.outcome)
        ax.add_patch(plt.Rectangle((x - 0.5, y - 0.5), 1, 1,
                                   color=OUTCOME_COLOURS.get(outcome, "#999999")))
        if outcome in ("recovered", "load only"):
            text = f"{float(row.recovery_time):.2g} s"
        elif outcome == "diverged":
            text = f"div {float(row.diverged_at) - float(row.failure_time):.2g} s"
        else:
            text = outcome
        if _finite(row.get("alloc_ill_posed")) and row.alloc_ill_posed > 0:
            text += " ip"
        ax.text(x, y, text, ha="center", va="center", fontsize=7)
    ax.set_xlim(-0.5, len(allocators) - 0.5)
    ax.set_ylim(len(conditions) - 0.5, -0.5)
    ax.set_xticks(range(len(allocators)), allocators, rotation=30, ha="right", fontsize=8)
    ax.set_yticks(range(len(conditions)), conditions, fontsize=7)
    ax.legend(handles=[Patch(color=c, label=k) for k, c in OUTCOME_COLOURS.items()],
              fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.set_title("Failure outcomes (recovery time after the failure; div: diverged that long "
                 "after it; ip: ill-posed samples)", fontsize=9)
    return fig


def write_failure_figures(folder: str | os.PathLike[str], table: pd.DataFrame,
                          runs_dir: str | os.PathLike[str]) -> list[Path]:
    """``outcomes.png``, ``transients/<condition>.png`` (allocators overlaid) and
    ``forces/<run_id>.png`` into ``folder``, reading each run's time series (Parquet or CSV)
    from ``runs_dir`` (a folder or any fsspec location); runs without one are left out.
    Returns the paths written."""
    from ..location import Location
    from ..loop.run_files import TIMESERIES, read_frame, table_file

    out, runs = Path(folder), Location.of(runs_dir)
    paths = [_save(out / "outcomes.png", outcome_grid(table))]
    series: dict[str, pd.DataFrame] = {}
    for _, row in table.iterrows():
        path = table_file(runs / str(row.run_id), TIMESERIES)
        if path is not None:
            series[str(row.run_id)] = read_frame(path, columns=lambda c: c in (
                "t", "load_pos_err", "load_att_err") or (c[:1] in "FT" and c[1:].isdigit()))
    keys = [c for c in CONDITION if c in table.columns]  # tables written before a column
    for k, (_, group) in enumerate(table.groupby(keys, sort=False, dropna=False)):
        first = group.iloc[0]
        t_f = float(first.failure_time)
        t_d = t_f + float(first.detection_delay)
        label = condition_label(first)
        runs_here = {str(r.allocator): series[str(r.run_id)] for _, r in group.iterrows()
                     if str(r.run_id) in series}
        if runs_here:
            diverged = {str(r.allocator): str(r.outcome) == "diverged"
                        for _, r in group.iterrows()}
            fig = load_error_transients(runs_here, t_f, t_d,
                                        float(first.recovery_threshold), diverged, label)
            paths.append(_save(out / "transients" / f"{k:02d}-{_slug(label)}.png", fig))
        for _, r in group.iterrows():
            ts = series.get(str(r.run_id))
            if ts is None or not len(ts):
                continue
            failed = [int(a) for a in str(r.agents).split("+") if a.isdigit()]
            fig = rope_forces_around_failure(ts, t_f, t_d, failed,
                                             f"{r.allocator}: {label}")
            paths.append(_save(out / "forces" / f"{r.run_id}.png", fig))
    return paths


# -- survivability -------------------------------------------------------------------------
def _category_image(ax, values: np.ndarray, categories: Sequence[tuple[str, str]],
                    extent: Sequence[float] | None = None) -> None:
    cmap = ListedColormap([c for _, c in categories])
    norm = BoundaryNorm(np.arange(len(categories) + 1) - 0.5, len(categories))
    ax.imshow(values, cmap=cmap, norm=norm, origin="lower", aspect="auto",
              interpolation="nearest", extent=extent)


def _codes(column: pd.Series, categories: Sequence[tuple[str, str]]) -> np.ndarray:
    names = [k for k, _ in categories]
    return np.array([names.index(v) if v in names else 0 for v in column], dtype=float)


def _feasibility(frame: pd.DataFrame) -> pd.Series:
    return pd.Series(np.where(frame.status == "ill-posed", "ill-posed",
                              np.where(frame.feasible.astype(bool), "feasible",
                                       "infeasible")), index=frame.index)


def _legend(fig: Figure, categories: Sequence[tuple[str, str]]) -> None:
    fig.legend(handles=[Patch(color=c, label=k.replace("_", " ")) for k, c in categories],
               loc="lower center", ncol=len(categories), fontsize=8, frameon=False)


def helix_strips(frame: pd.DataFrame, bound_text: str = "") -> Figure:
    """For each allocator, feasibility along the helix (x: t) for each failure set (y)."""
    rows = frame[frame.map_name == "helix"]
    allocators = list(dict.fromkeys(rows.allocator))
    sets = list(dict.fromkeys(rows.ropes))
    times = np.sort(rows.t.unique())
    step = float(times[1] - times[0]) if len(times) > 1 else 1.0
    fig, axes = plt.subplots(len(allocators), 1, figsize=(9, 0.32 * len(sets) * len(allocators)
                                                          + 1.3 * len(allocators) + 0.8),
                             sharex=True, squeeze=False)
    for ax, alloc in zip(axes[:, 0], allocators, strict=True):
        part = rows[rows.allocator == alloc]
        image = np.zeros((len(sets), len(times)))
        codes = _codes(_feasibility(part), FEASIBILITY)
        for code, (_, r) in zip(codes, part.iterrows(), strict=True):
            image[sets.index(r.ropes), int(np.searchsorted(times, r.t))] = code
        _category_image(ax, image, FEASIBILITY,
                        (times[0] - step / 2, times[-1] + step / 2, -0.5, len(sets) - 0.5))
        ax.set_yticks(range(len(sets)), [f"rope {s} out" if s != "none" else "intact"
                                         for s in sets], fontsize=7)
        ax.set_title(alloc, fontsize=9)
    axes[-1, 0].set_xlabel("t on the helix (s): the wrench of a perfect controller")
    fig.suptitle(f"Feasible allocation along the reference{bound_text}", fontsize=10)
    _legend(fig, FEASIBILITY)
    fig.tight_layout(rect=(0, 0.05, 1, 0.97))
    return fig


def _grid_axes(map_name: str) -> tuple[str, str, str, str]:
    if map_name == "acceleration":
        return "a_h", "a_v", "horizontal a_h (m/s^2)", "vertical a_v (m/s^2)"
    return "roll_deg", "pitch_deg", "roll (deg)", "pitch (deg)"


def _panels(rows: pd.DataFrame, map_name: str, column_key: str, columns: Sequence[str],
            values: pd.Series, categories: Sequence[tuple[str, str]], title: str) -> Figure:
    xk, yk, xl, yl = _grid_axes(map_name)
    sets = list(dict.fromkeys(rows.ropes))
    xs, ys = np.sort(rows[xk].unique()), np.sort(rows[yk].unique())
    dx = float(xs[1] - xs[0]) if len(xs) > 1 else 1.0
    dy = float(ys[1] - ys[0]) if len(ys) > 1 else 1.0
    extent = (xs[0] - dx / 2, xs[-1] + dx / 2, ys[0] - dy / 2, ys[-1] + dy / 2)
    fig, axes = plt.subplots(len(sets), len(columns), figsize=(2.6 * len(columns) + 1,
                                                               2.3 * len(sets) + 1.2),
                             sharex=True, sharey=True, squeeze=False)
    codes = pd.Series(_codes(values, categories), index=values.index)
    for i, s in enumerate(sets):
        for j, col in enumerate(columns):
            ax = axes[i, j]
            part = rows[(rows.ropes == s) & (rows[column_key] == col)]
            image = np.zeros((len(ys), len(xs)))
            for idx, r in part.iterrows():
                image[int(np.searchsorted(ys, r[yk])), int(np.searchsorted(xs, r[xk]))] = \
                    codes[idx]
            _category_image(ax, image, categories, extent)
            if i == 0:
                ax.set_title(col, fontsize=8)
            if j == 0:
                ax.set_ylabel(("intact" if s == "none" else f"rope {s} out") + f"\n{yl}",
                              fontsize=8)
            if i == len(sets) - 1:
                ax.set_xlabel(xl, fontsize=8)
            ax.tick_params(labelsize=7)
    fig.suptitle(title, fontsize=10)
    _legend(fig, categories)
    fig.tight_layout(rect=(0, 0.04, 1, 0.96))
    return fig


def feasibility_panels(frame: pd.DataFrame, map_name: str, heading: float | None = None,
                       bound_text: str = "") -> Figure:
    """Failure sets (rows) x allocators (columns): feasible / infeasible / ill-posed over
    the ``acceleration`` grid (at ``heading``) or the ``attitude`` grid."""
    rows = _select(frame, map_name, heading)
    allocators = list(dict.fromkeys(rows.allocator))
    what = ("level load, force m (a + g e3)" + (f", heading {heading:g} deg" if heading
                                                is not None else "")
            if map_name == "acceleration" else "hover force m g e3, tilted load")
    return _panels(rows, map_name, "allocator", allocators, _feasibility(rows), FEASIBILITY,
                   f"Feasible allocation: {what}{bound_text}")


def disagreement_panels(frame: pd.DataFrame, map_name: str, exact: str,
                        heading: float | None = None, bound_text: str = "") -> Figure:
    """Failure sets (rows) x inner approximations (columns) against ``exact``: both
    feasible, exact only (the approximation gives up), neither, inner only, ill-posed."""
    rows = _select(frame, map_name, heading)
    rows = rows[rows.agreement.astype(str) != ""]
    inner = list(dict.fromkeys(rows.allocator))
    what = f"heading {heading:g} deg" if heading is not None else map_name
    return _panels(rows, map_name, "allocator", inner, rows.agreement.astype(str), AGREEMENT,
                   f"Inner approximations against {exact} ({what}){bound_text}")


def _select(frame: pd.DataFrame, map_name: str, heading: float | None) -> pd.DataFrame:
    rows = frame[frame.map_name == map_name]
    if heading is not None:
        rows = rows[np.isclose(rows.heading_deg.astype(float), heading)]
    return rows


def write_survivability_figures(folder: str | os.PathLike[str], frame: pd.DataFrame,
                                exact: str | None) -> list[Path]:
    """Every survivability figure for the maps present in ``frame`` (``compared()``):
    ``helix.png``, ``acceleration_h<heading>.png``, ``attitude.png`` and, with an exact
    allocator and inner approximations, ``disagreement_*.png``. Returns the paths."""
    out = Path(folder)
    bound = frame.force_bound.astype(float)
    bound_text = f" (|F_i| <= {bound.iloc[0]:.3g} N)" if len(bound) and np.isfinite(
        bound.iloc[0]) else " (unbounded ropes)"
    has_inner = "agreement" in frame and (frame.agreement.astype(str) != "").any()
    paths: list[Path] = []
    if (frame.map_name == "helix").any():
        paths.append(_save(out / "helix.png", helix_strips(frame, bound_text)))
    for map_name in ("acceleration", "attitude"):
        rows = frame[frame.map_name == map_name]
        if not len(rows):
            continue
        headings = list(dict.fromkeys(rows.heading_deg.astype(float))) \
            if map_name == "acceleration" else [None]
        for h in headings:
            suffix = f"_h{h:g}" if h is not None else ""
            paths.append(_save(out / f"{map_name}{suffix}.png",
                               feasibility_panels(frame, map_name, h, bound_text)))
            if exact is not None and has_inner:
                paths.append(_save(out / f"disagreement_{map_name}{suffix}.png",
                                   disagreement_panels(frame, map_name, exact, h, bound_text)))
    return paths


def _slug(text: str) -> str:
    safe = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in text)
    return "_".join(filter(None, safe.split("_")))[:120]


def _save(path: Path, fig: Figure) -> Path:
    saved = save_figure(path, fig)
    plt.close(fig)
    return saved
