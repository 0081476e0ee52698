"""The failure metrics of one run, from its time series, and how recovery is judged.

Metrics (``failure_metrics``, on the time series; ``t_f`` the failure time, ``t_d = t_f +
delay`` the detection): the load position error's peak and RMS for ``t >= t_f``, the
attitude error's peak, the RECOVERY TIME (below), the survivors' peak applied tension
``T_i`` and allocated force ``F_i``, the closest approach of two survivors and of any two
quad-rotors, the infeasible / failed / ill-posed allocation samples after the failure, when
the allocation first did not find forces and when a tie point first entered the sphere
(``ill-posed``), and what shows WHY a run is lost: the survivors' worst tracking error of
their references, tilt (rad from upright; above pi/2 a quad-rotor has flipped) and rotor
saturation samples. Two checks of the redistribution: the largest force allocated to a
failed agent after detection (exactly 0) and the largest violation of (10) among samples
whose allocation was found after detection.

Outcome: ``recovered`` when the load recovers (below), the run completes, every survivor's
tilt stays within ``quad_control.max_tilt`` and no two quad-rotors come closer than
``MIN_SEPARATION`` (1 m); ``load only`` when the load recovers but the carriers do not fly
it (a survivor tilted past its envelope or two came too close: with IDEAL ropes the load
receives the allocated forces whatever the quad-rotors do, so the load can look fine while
its carriers tumble); ``not recovered``; ``diverged`` (the loop left the
model's domain: ``DivergenceError``); ``error`` (the run raised).

Recovery: the threshold is ``max(factor * e_pre, floor)`` with ``e_pre`` the largest load
position error before ``t_f``, and by default (``floor`` unset) ``floor = max(0.1 m,
gust_error_bound(scenario))``: the most the scenario's gusts can move the INTACT load. With
ideal ropes, an exact model and an exact allocation, the load's error obeys ``e'' + k_d e' +
k_p e = -f_gust / m`` per axis, so ``|e_j| <= max|f_j| / m * ||g||_1`` with ``g`` that
loop's impulse response (``||g||_1 = 1 / k_p`` when it is not underdamped: ``g >= 0``); in
the paper's maneuver (2 N pulses, m = 3 kg, k_p = 1) that is 0.67 m per axis, 1.15 m as a
norm. An error above the threshold is therefore more than the intact loop can show: the
failure's doing. ``e_pre`` covers other disturbances (0.50 m before 30 s in the paper: twice
it is 1.0 m). The recovery time is the time from ``t_f`` to the first sample after the LAST
one above the threshold (0 when the error never crossed it); NaN (not recovered) when the
run diverged, or the error stayed below the threshold for less than ``hold`` seconds at the
end of the run (nothing shows it stays there).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import pandas as pd

from ..errors import ScenarioError
from ..scenario.model import FailureEvent, Scenario

FOUND = ("optimal", "inaccurate")

IDENTITY_COLUMNS = ("run_id", "allocator", "allocator_label", "agents", "ropes",
                    "failure_time", "detection_delay", "kind", "rope_model", "rope_stiffness",
                    "force_limit", "force_bound", "response", "seed")
METRIC_COLUMNS = (
    "outcome", "recovered", "survivors_upright", "survivors_in_envelope", "completed",
    "recovery_time", "recovery_threshold",
    "pre_failure_pos_max", "pos_err_peak", "pos_err_rms", "att_err_peak", "survivor_tension_peak",
    "survivor_allocated_peak", "separation_min", "separation_min_all", "alloc_infeasible",
    "alloc_failed", "alloc_ill_posed", "first_unallocated", "first_ill_posed",
    "survivor_track_max", "survivor_tilt_max", "survivor_saturated",
    "failed_force_after_detection", "equality_after_detection", "diverged", "diverged_at",
    "simulated_time")
FAILURE_COLUMNS = (*IDENTITY_COLUMNS, "status", "error", *METRIC_COLUMNS)
"""``failure.csv``'s columns, in order. Identity: ``agents`` (from 0, as
``Scenario.failures``) and ``ropes`` (from 1, as the ``F{i}`` columns) of the failed set,
``failure_time`` and ``detection_delay`` (s), ``kind``, ``rope_model`` and
``rope_stiffness`` (N/m, NaN for ideal ropes), ``force_limit`` (``none`` / ``thrust`` /
``max_force``) and ``force_bound`` (N, NaN when unbounded). Then the sweep status (``ok``,
``diverged``, ``error``) and message, and the metrics of the module docstring: ``outcome``
(``recovered``, ``load only``, ``not recovered``, ``diverged``, ``error``), ``recovered``
(the load's criterion alone), ``survivors_upright`` (no survivor tilted past pi/2 after the
failure), ``survivors_in_envelope`` (none past ``max_tilt``), ``completed`` (the run reached
its duration); ``response`` labels the failure response (``responses`` of the spec) and
``seed`` is the run's ``simulation.seed`` (``seeds``);
times after the failure in s
(``recovery_time``, ``first_unallocated``, ``first_ill_posed``; ``diverged_at`` and
``simulated_time`` are absolute); lengths in m; forces in N; angles in rad; counts of
samples."""


@dataclasses.dataclass(frozen=True)
class RecoverySettings:
    """How recovery is measured (module docstring): threshold ``max(factor * e_pre,
    floor)``, held for at least ``hold`` s at the end of the run. ``floor`` (m) ``None``:
    ``max(MIN_FLOOR, gust_error_bound(scenario))`` (``floor_for``)."""

    factor: float = 2.0
    floor: float | None = None
    hold: float = 1.0

    def __post_init__(self) -> None:
        for name in ("factor", "floor", "hold"):
            value = getattr(self, name)
            if name == "floor" and value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not math.isfinite(value) or value < 0.0:
                raise ScenarioError(f"recovery.{name}", value, "must be a number >= 0")
            object.__setattr__(self, name, float(value))
        if self.factor == 0.0 and self.floor == 0.0:
            raise ScenarioError("recovery.floor", self.floor,
                                "and recovery.factor cannot both be 0 (no threshold)")

    def floor_for(self, scenario: Scenario | None) -> float:
        """The floor in m: ``floor``, or the scenario's gust bound (at least ``MIN_FLOOR``;
        ``MIN_FLOOR`` without a scenario)."""
        if self.floor is not None:
            return self.floor
        return max(MIN_FLOOR, gust_error_bound(scenario) if scenario is not None else 0.0)


MIN_SEPARATION = 1.0
"""m: two quad-rotors closer than this have collided, whatever the load does."""
DEFAULT_MAX_TILT = 0.6
"""rad: the tilt bound a run's outcome is judged by without its scenario."""

MIN_FLOOR = 0.1
"""m: the smallest default recovery floor (a scenario without gusts)."""


def gust_error_bound(scenario: Scenario) -> float:
    """The most the scenario's gusts can move the intact load (m, Euclidean norm): per axis
    ``max|f_j| / m * ||g||_1``, ``g`` the impulse response of ``1 / (s^2 + k_d s + k_p)``
    (module docstring); 0 without gusts on the load. Valid for ideal ropes, an exact model
    and exact allocations; for elastic ropes an indication."""
    wind = scenario.wind
    if not (wind.enabled and wind.on_load):
        return 0.0
    kp, kd = scenario.load_control.kp_position, scenario.load_control.kd_position
    if kd * kd >= 4.0 * kp:
        gain = 1.0 / kp  # a non-negative impulse response: its integral, the static gain
    else:
        sigma, omega = kd / 2.0, math.sqrt(kp - kd * kd / 4.0)
        t = np.linspace(0.0, 40.0 / sigma, 400_001)
        g = np.abs(np.exp(-sigma * t) * np.sin(omega * t)) / omega
        gain = float(np.sum((g[1:] + g[:-1]) * 0.5 * np.diff(t)))
    per_axis = np.abs(np.asarray(wind.amplitude, dtype=float)) / scenario.load.mass * gain
    return float(np.linalg.norm(per_axis))



def failure_metrics(ts: pd.DataFrame, failures: Sequence[FailureEvent], n: int,
                    settings: RecoverySettings | None = None, *, diverged: bool = False,
                    scenario: Scenario | None = None) -> dict[str, Any]:
    """The failure metrics of one run (module docstring) from its time series ``ts``
    (``studies.loop.result`` columns; only those named there are read), the ``failures`` it
    suffered, ``n`` agents, and whether it ``diverged``. Values are floats, ints or bools;
    NaN where a metric has no sample (e.g. the run ended before the failure). ``settings``
    defaults to ``RecoverySettings()``; its default floor needs the run's ``scenario``
    (without one: ``MIN_FLOOR``)."""
    settings = RecoverySettings() if settings is None else settings
    nan = math.nan
    out: dict[str, Any] = dict.fromkeys(METRIC_COLUMNS, nan)
    out.update(diverged=bool(diverged), recovered=False, survivors_upright=False,
               survivors_in_envelope=False, completed=False,
               outcome="diverged" if diverged else "not recovered")
    if not failures:
        raise ScenarioError("failures", list(failures), "a failure run needs a failure event")
    t = ts["t"].to_numpy(dtype=float) if len(ts) else np.zeros(0)
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    out["simulated_time"] = float(t[-1] + dt) if len(t) else 0.0
    duration = scenario.simulation.duration if scenario is not None else out["simulated_time"]
    out["completed"] = bool(not diverged and out["simulated_time"] >= duration - 0.5 * dt)
    max_tilt = scenario.quad_control.max_tilt if scenario is not None else DEFAULT_MAX_TILT
    if diverged and len(t):
        out["diverged_at"] = float(t[-1])
    t_f = min(e.time for e in failures)
    t_d = max(e.time + e.detection_delay for e in failures)
    failed = sorted({e.agent for e in failures})
    survivors = [i for i in range(n) if i not in failed]
    pre, post = t < t_f, t >= t_f
    err = ts["load_pos_err"].to_numpy(dtype=float) if len(ts) else np.zeros(0)
    e_pre = float(err[pre].max()) if pre.any() else nan
    floor = settings.floor_for(scenario)
    threshold = max(settings.factor * e_pre, floor) if math.isfinite(e_pre) else floor
    out.update(pre_failure_pos_max=e_pre, recovery_threshold=threshold)
    if not post.any():
        return out
    tp, ep = t[post], err[post]
    out["pos_err_peak"] = float(ep.max())
    out["pos_err_rms"] = float(np.sqrt(np.mean(ep**2)))
    out["att_err_peak"] = float(ts["load_att_err"].to_numpy(dtype=float)[post].max())
    # recovery
    above = np.flatnonzero(ep > threshold)
    start = tp[0] if not len(above) else (tp[above[-1] + 1] if above[-1] + 1 < len(tp)
                                          else nan)
    end = tp[-1] + dt
    if not diverged and math.isfinite(start) and end - start >= settings.hold - 1e-9:
        out["recovery_time"] = float(start - t_f) if len(above) else 0.0
        out["recovered"] = True
        out["outcome"] = "recovered"
    # forces, separation, tracking of the survivors
    def cols(fmt: str, agents: Iterable[int]) -> np.ndarray:
        names = [fmt.format(i + 1) for i in agents]
        return ts[names].to_numpy(dtype=float)[post] if names else np.zeros((post.sum(), 0))

    if survivors:
        out["survivor_tension_peak"] = float(cols("T{}", survivors).max())
        out["survivor_allocated_peak"] = float(cols("F{}", survivors).max())
        out["survivor_track_max"] = float(cols("q{}_err", survivors).max())
        phi, theta = cols("q{}_phi", survivors), cols("q{}_theta", survivors)
        tilt = np.arccos(np.clip(np.cos(phi) * np.cos(theta), -1.0, 1.0))
        out["survivor_tilt_max"] = float(tilt.max())
        out["survivors_upright"] = bool(tilt.max() < math.pi / 2)
        out["survivors_in_envelope"] = bool(tilt.max() <= max_tilt)
        out["survivor_saturated"] = int((cols("q{}_sat", survivors) > 0).any(axis=1).sum())
    out["separation_min"] = _separation(ts, post, survivors)
    out["separation_min_all"] = _separation(ts, post, range(n))
    if out["recovered"]:
        flown = (out["completed"] and (not survivors or out["survivors_in_envelope"])
                 and not out["separation_min_all"] < MIN_SEPARATION)
        out["outcome"] = "recovered" if flown else "load only"
    status = ts["alloc_status"].astype(str).to_numpy()[post]
    out["alloc_infeasible"] = int((status == "infeasible").sum())
    out["alloc_failed"] = int((status == "failed").sum())
    out["alloc_ill_posed"] = int((status == "ill-posed").sum())
    missing = np.flatnonzero(~np.isin(status, FOUND))
    out["first_unallocated"] = float(tp[missing[0]] - t_f) if len(missing) else nan
    ill = np.flatnonzero(status == "ill-posed")
    out["first_ill_posed"] = float(tp[ill[0]] - t_f) if len(ill) else nan
    detected = t >= t_d
    if detected.any():
        forces = ts[[f"F{i + 1}" for i in failed]].to_numpy(dtype=float)[detected]
        out["failed_force_after_detection"] = float(np.abs(forces).max())
        found = detected & np.isin(ts["alloc_status"].astype(str).to_numpy(), FOUND)
        if found.any():
            out["equality_after_detection"] = float(
                ts["alloc_equality"].to_numpy(dtype=float)[found].max())
    return out


def _separation(ts: pd.DataFrame, rows: np.ndarray, agents: Iterable[int]) -> float:
    agents = list(agents)
    if len(agents) < 2 or not rows.any():
        return math.nan
    pos = np.stack([ts[[f"q{i + 1}_{a}" for a in "xyz"]].to_numpy(dtype=float)[rows]
                    for i in agents], axis=1)  # (k, m, 3)
    iu = np.triu_indices(len(agents), 1)
    return float(np.linalg.norm(pos[:, iu[0]] - pos[:, iu[1]], axis=2).min())


def metric_columns_needed(n: int) -> list[str]:
    """The time-series columns ``failure_metrics`` reads for ``n`` agents."""
    cols = ["t", "load_pos_err", "load_att_err", "alloc_status", "alloc_equality"]
    for i in range(1, n + 1):
        cols += [f"F{i}", f"T{i}", f"q{i}_err", f"q{i}_phi", f"q{i}_theta", f"q{i}_sat",
                 f"q{i}_x", f"q{i}_y", f"q{i}_z"]
    return cols


__all__ = ["DEFAULT_MAX_TILT", "FAILURE_COLUMNS", "FOUND", "IDENTITY_COLUMNS", "METRIC_COLUMNS",
           "MIN_FLOOR", "MIN_SEPARATION", "RecoverySettings", "failure_metrics",
           "gust_error_bound", "metric_columns_needed"]
