"""Why a survivor cannot stay within its tilt envelope: the tilt its ROPE alone demands.

A quad-rotor hovering against its rope must produce ``Phi = m_q g e3 + F_i`` (28) (``F_i``
the force its rope applies to the load; the rope pulls the quad-rotor by ``-F_i``), so to
hold an allocated force it must tilt at least

    tilt_needed = atan2(|F_i,h|, m_q g + F_i,z)

whatever its controller does (any acceleration adds to it on average). Where the
allocation asks a force whose ``tilt_needed`` exceeds ``quad_control.max_tilt``, no quad
loop can keep both the force and the envelope: the target is out of reach of the carrier's
physics, and only the allocation (a per-rope cone ``|F_h| <= tan(max_tilt) (m_q g + F_z)``)
could bring it back.

    python benchmarks/carrier_tilt_figure.py RUN_FOLDER [RUN_FOLDER ...] --out figure.png

Each RUN_FOLDER is a saved run (its time series, Parquet or CSV, and ``scenario.toml``, e.g.
``results/failure_targets/runs/<run_id>``); prints, per run and survivor, the largest
``tilt_needed`` after the failure and the share of samples above ``max_tilt``.
"""

from __future__ import annotations

import math
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from saved_runs import figure_arguments, finish_figure, label_of, read_run  # noqa: E402


def needed_tilt(ts: pd.DataFrame, i: int, weight: float) -> np.ndarray:
    """``atan2(|F_h|, m_q g + F_z)`` of rope ``i`` (from 1) at every sample ``(k,)``."""
    fx, fy, fz = (ts[f"F{i}_{a}"].to_numpy() for a in "xyz")
    return np.arctan2(np.hypot(fx, fy), weight + fz)


def actual_tilt(ts: pd.DataFrame, i: int) -> np.ndarray:
    phi, theta = ts[f"q{i}_phi"].to_numpy(), ts[f"q{i}_theta"].to_numpy()
    return np.arccos(np.clip(np.cos(phi) * np.cos(theta), -1.0, 1.0))


def main(argv: list[str] | None = None) -> int:
    args = figure_arguments(__doc__.splitlines()[0], "carrier_tilt.png", argv)
    fig, axes = plt.subplots(len(args.runs), 1, figsize=(9, 3.2 * len(args.runs)),
                             squeeze=False, sharex=True)
    for k, folder in enumerate(args.runs):
        ts, scenario = read_run(folder)
        q, limit = scenario.quad, scenario.quad_control.max_tilt
        failed = {e.agent for e in scenario.failures}
        t_f = min(e.time for e in scenario.failures)
        post = ts.t.to_numpy() >= t_f
        ax = axes[k, 0]
        label = label_of(args, k)
        for i in range(1, scenario.n + 1):
            if i - 1 in failed:
                continue
            need = needed_tilt(ts, i, q.mass * 9.81)
            line, = ax.plot(ts.t, need, lw=1.4, label=f"rope {i}: needed by its force")
            ax.plot(ts.t, actual_tilt(ts, i), lw=0.8, ls=":", color=line.get_color(),
                    label=f"quad {i}: flown")
            print(f"{label}: survivor {i}: needed tilt max {need[post].max():.3f} rad, "
                  f"above max_tilt {np.mean(need[post] > limit):.1%} of the samples after "
                  f"the failure; flown tilt max {actual_tilt(ts, i)[post].max():.3f} rad")
        ax.axhline(limit, color="k", lw=1.0, ls="--", label=f"max_tilt = {limit:g} rad")
        ax.axvline(t_f, color="r", lw=0.8)
        ax.set_ylim(0.0, min(math.pi, ax.get_ylim()[1]))
        ax.set_ylabel("tilt (rad)")
        ax.set_title(label, fontsize=9)
        ax.legend(fontsize=7, ncol=3, loc="upper left")
    axes[-1, 0].set_xlabel("t (s)")
    return finish_figure(fig, args, "tilt a survivor needs to hold its allocated rope force "
                         "statically, atan2(|F_h|, m_q g + F_z)")


if __name__ == "__main__":
    sys.exit(main())
