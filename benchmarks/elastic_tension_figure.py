"""Why elastic ropes lose the load: the tension each rope pulls with against the tension the
allocation asked, and the load's tilt.

With ideal ropes the load receives the allocated forces exactly. An elastic rope pulls with
``k (|d| - l) + c d|d|/dt`` (tension only), so its force follows the quad-rotor's distance
from the tie point: at ``k = 100 N/m`` one centimetre of position error along the rope is
one newton of tension. Two things then decide the run:

- a rope the allocation leaves near zero (a few tenths of a newton) goes slack at the
  first gust or transition, and a slack rope gives no force until its quad-rotor has flown
  the slack back;
- where the load's balance hangs on one small tension (the paper layout with rope 1 cut:
  only rope 3 turns the load about the p2-p4 diagonal, against gravity's 0.2 m lever), the
  tension error becomes the load's tilt.

    python benchmarks/elastic_tension_figure.py RUN_FOLDER [RUN_FOLDER ...] --out figure.png

Each RUN_FOLDER is a saved run (its time series, Parquet or CSV, and ``scenario.toml``).
Prints, per run and rope in service, the smallest allocated tension, the tension error
(pulled - allocated) RMS and peak, and the share of samples in which the rope was slack
(pulling less than 0.05 N) while the allocation asked at least 0.05 N; after the first
failure when the run has one, else over the whole run.
"""

from __future__ import annotations

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from saved_runs import figure_arguments, finish_figure, label_of, read_run  # noqa: E402

from studies.scenario import Scenario  # noqa: E402

SLACK = 0.05
"""N: a rope pulling less than this is counted slack."""


def tensions(ts: pd.DataFrame, i: int) -> tuple[np.ndarray, np.ndarray]:
    """Allocated ``|F_i|`` and pulled ``|T_i|`` tension (N) of rope ``i`` (from 1) ``(k,)``."""
    return ts[f"F{i}"].to_numpy(), ts[f"T{i}"].to_numpy()


def load_tilt(ts: pd.DataFrame) -> np.ndarray:
    """The load's tilt from level (rad) ``(k,)``: the angle of its body z axis."""
    phi, theta = ts["load_phi"].to_numpy(), ts["load_theta"].to_numpy()
    return np.arccos(np.clip(np.cos(phi) * np.cos(theta), -1.0, 1.0))


def rope_rows(ts: pd.DataFrame, scenario: Scenario, label: str) -> list[dict]:
    """One row per rope in service: the figures the module docstring lists."""
    failed = {e.agent for e in scenario.failures}
    start = min((e.time for e in scenario.failures), default=0.0)
    window = ts.t.to_numpy() >= start
    rows = []
    for i in range(1, scenario.n + 1):
        if i - 1 in failed:
            continue
        asked, pulled = (a[window] for a in tensions(ts, i))
        error = pulled - asked
        slack = (pulled < SLACK) & (asked >= SLACK)
        rows.append({"run": label, "rope": i, "asked_min_N": asked.min(),
                     "error_rms_N": float(np.sqrt(np.mean(error**2))),
                     "error_peak_N": float(np.abs(error).max()),
                     "slack_share": float(slack.mean())})
    return rows


def main(argv: list[str] | None = None) -> int:
    args = figure_arguments(__doc__.splitlines()[0], "elastic_tension.png", argv)
    fig, axes = plt.subplots(len(args.runs), 1, figsize=(9, 3.4 * len(args.runs)),
                             squeeze=False, sharex=False)
    rows: list[dict] = []
    for k, folder in enumerate(args.runs):
        ts, scenario = read_run(folder)
        label = label_of(args, k)
        rows += rope_rows(ts, scenario, label)
        failed = {e.agent for e in scenario.failures}
        ax = axes[k, 0]
        top = 0.0
        for i in range(1, scenario.n + 1):
            if i - 1 in failed:
                continue
            asked, pulled = tensions(ts, i)
            line, = ax.plot(ts.t, pulled, lw=1.0, label=f"rope {i}: pulled")
            ax.plot(ts.t, asked, lw=0.8, ls=":", color=line.get_color(),
                    label=f"rope {i}: allocated")
            top = max(top, float(np.nanpercentile(asked, 99)))
        for event in scenario.failures:
            ax.axvline(event.time, color="r", lw=0.8)
        ax.set_ylabel("tension (N)")
        ax.set_ylim(0.0, 3.0 * top if top > 0.0 else None)  # a diverging run off the scale
        twin = ax.twinx()
        twin.plot(ts.t, load_tilt(ts), color="k", lw=1.2, label="load tilt")
        twin.set_ylabel("load tilt (rad)")
        twin.set_ylim(bottom=0.0)
        ax.set_title(label, fontsize=9)
        ax.legend(fontsize=7, ncol=4, loc="upper left")
        twin.legend(fontsize=7, loc="upper right")
        ax.set_xlabel("t (s)")
    return finish_figure(fig, args, "elastic ropes: the tension each rope pulls with (solid) "
                         "against the allocation (dotted); the load's tilt (black)", rows)


if __name__ == "__main__":
    sys.exit(main())
