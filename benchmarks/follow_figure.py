"""What the lie cone does after a cut on elastic ropes: the load's position error, and how far
each survivor's allocated force points from the rope it has.

On an elastic rope a force is realised by the quad-rotor placing its rope: the load gets
``k (|d| - l)`` along the rope's own direction ``d``, whatever the allocation asked. An
allocated force far across the rope is a force the load does not get until the quad-rotor
has flown there (metres at 20 m). ``failure_response.follow`` keeps every survivor's
allocated force within ``follow_angle`` of its rope (``AllocationProblem.lie_angle``).

    python benchmarks/follow_figure.py RUN_FOLDER [RUN_FOLDER ...] --out figure.png

Each RUN_FOLDER is a saved run (its time series, Parquet or CSV, and ``scenario.toml``), for
example ``squadlift run`` of the paper maneuver on elastic ropes with rope 1 cut at 30 s,
with and without ``--set failure_response.follow=false``. Prints, per run, the load error's
peak and RMS after the first failure (the whole run without one), and the survivors' largest
and median angle between allocated force and rope over the ropes that pull at least 0.1 N.
"""

from __future__ import annotations

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from saved_runs import figure_arguments, finish_figure, label_of, read_run  # noqa: E402

from dynamics.rotations import rotation  # noqa: E402
from studies.scenario import Scenario  # noqa: E402

TAUT = 0.1
"""N: an allocated force smaller than this has no direction worth drawing."""


def lie_angles(ts: pd.DataFrame, scenario: Scenario) -> np.ndarray:
    """``(samples, n)``: each rope's angle (rad) between its allocated force and the direction
    from its tie point to its quad-rotor; NaN where the allocation is below ``TAUT``."""
    ties = scenario.load.tie_point_array()
    n = ties.shape[0]
    out = np.full((len(ts), n), np.nan)
    eta = ts[["load_phi", "load_theta", "load_psi"]].to_numpy()
    centre = ts[["load_x", "load_y", "load_z"]].to_numpy()
    for k in range(len(ts)):
        points = centre[k] + ties @ rotation(eta[k]).T
        for i in range(n):
            force = ts[[f"F{i + 1}_{a}" for a in "xyz"]].iloc[k].to_numpy()
            size = float(np.linalg.norm(force))
            if size < TAUT:
                continue
            lie = ts[[f"q{i + 1}_{a}" for a in "xyz"]].iloc[k].to_numpy() - points[i]
            cos = force @ lie / (size * float(np.linalg.norm(lie)))
            out[k, i] = float(np.arccos(np.clip(cos, -1.0, 1.0)))
    return out


def main(argv: list[str] | None = None) -> int:
    args = figure_arguments(__doc__.splitlines()[0], "follow.png", argv)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    rows = []
    for k, folder in enumerate(args.runs):
        ts, scenario = read_run(folder)
        label = label_of(args, k)
        start = min((e.time for e in scenario.failures), default=0.0)
        failed = {e.agent for e in scenario.failures}
        survivors = [i for i in range(scenario.n) if i not in failed]
        angles = lie_angles(ts, scenario)[:, survivors]
        worst = np.where(np.isnan(angles).all(axis=1), np.nan,
                         np.nanmax(np.nan_to_num(angles, nan=-1.0), axis=1))
        line, = top.plot(ts.t, ts.load_pos_err, lw=1.0, label=label)
        bottom.plot(ts.t, np.degrees(worst), lw=0.8, color=line.get_color(), label=label)
        after = ts.t.to_numpy() >= start
        err = ts.load_pos_err.to_numpy()[after]
        seen = angles[after][~np.isnan(angles[after])]
        rows.append({"run": label, "peak (m)": float(err.max()),
                     "rms (m)": float(np.sqrt(np.mean(err**2))),
                     "angle max (deg)": float(np.degrees(seen.max())) if seen.size else np.nan,
                     "angle median (deg)": float(np.degrees(np.median(seen)))
                     if seen.size else np.nan})
        for event in scenario.failures:
            for ax in (top, bottom):
                ax.axvline(event.time, color="r", lw=0.6)
    top.set_ylabel("load position error (m)")
    top.legend(fontsize=8)
    bottom.set_ylabel("largest survivor angle,\nallocated force to rope (deg)")
    bottom.set_xlabel("t (s)")
    return finish_figure(fig, args, "elastic ropes after a cut: the load's error, and how far "
                         "the allocation points from the ropes", rows)


if __name__ == "__main__":
    sys.exit(main())
