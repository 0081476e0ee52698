"""What a simulation returns: ``SimulationResult`` (time series, summary metrics, files).

The loop records into ``SimulationLog``'s preallocated arrays (no I/O and no DataFrame in
the time-step loop); ``SimulationLog.frame()`` turns them into the tidy ``timeseries`` table
once at the end. Column names (quad-rotors and ropes numbered from 1, as the paper's p_1..p_n):

- ``t``; load state ``load_x, load_y, load_z, load_phi, load_theta, load_psi`` and velocities
  ``load_vx, ..., load_dphi, ...``; its reference ``ref_x, ..., ref_psi``; errors
  ``load_pos_err`` (m) and ``load_att_err`` (rad), norms;
- the wrench asked of the ropes ``wrench_fx .. wrench_fz, wrench_tx .. wrench_tz`` (world);
- per quad-rotor i: ``q{i}_x .. q{i}_psi`` and velocities, ``q{i}_ref_x ..`` (the filtered
  reference it tracks), ``q{i}_rope_x ..`` (the raw (16) point), ``q{i}_err`` (m, to its
  reference), ``q{i}_geom_err`` (m, to the (16) point), rotor speeds ``q{i}_w1 .. q{i}_w4``
  (rad/s), ``q{i}_sat`` (rotors saturated), ``q{i}_env`` (the thrust envelope acted),
  adaptive weight norms ``q{i}_Wxi``, ``q{i}_Weta``;
- per rope i: allocated force ``F{i}_x .. F{i}_z`` and ``F{i}`` (N), applied force
  ``T{i}_x .. T{i}_z`` and ``T{i}`` (N), ``active{i}`` (counted on by the allocator);
- ``transition`` (a failure transition was flown); the allocator: ``alloc_status``,
  ``alloc_iterations``, ``alloc_time`` (s), ``alloc_objective``
  (N), ``alloc_equality`` and ``alloc_sphere`` violations; ``control_time``, ``dynamics_time``.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..errors import ScenarioError
from ..files import json_text
from ..location import Location
from .log import ANGLES, AXES, SimulationLog
from .run_files import (
    TIMESERIES,
    WEIGHTS,
    check_format,
    frame_bytes,
    read_frame,
    read_table,
    remove_other_formats,
    table_file,
)
from .timer import STAGES

__all__ = ["ANGLES", "AXES", "SimulationLog", "SimulationResult", "summarize", "weights_array",
           "weights_frame"]


@dataclasses.dataclass(frozen=True, eq=False)
class SimulationResult:
    """One closed-loop run: ``timeseries`` (DataFrame), ``summary`` (metric -> value),
    the scenario (as a dict) and allocator label, ``weights`` (quad-rotor 1's output-layer
    weights over time, ``(k, 2, n2 + 1, 3)``), and ``error`` (None, or why it stopped)."""

    scenario: dict[str, Any]
    allocator: str
    timeseries: pd.DataFrame
    summary: dict[str, Any]
    weights: np.ndarray
    wall_time: float
    error: str | None = None

    @property
    def completed(self) -> bool:
        return self.error is None

    def save(self, folder: str | os.PathLike[str] | Location,
             timeseries: str = "parquet") -> Location:
        """Write the run into ``folder`` (a path or any fsspec URL), each file in one piece:
        ``timeseries`` and ``adaptive_weights`` as Parquet (``timeseries="parquet"``, the
        default) or CSV (``"csv"``; same columns), ``summary.json`` and ``scenario.toml``
        (``files``). On a local disk the four are written atomically and together
        (``Location.write_many``: fsynced at once, then renamed into place); on an object
        store one PUT each. Returns the folder's location. ``SimulationResult.load(folder)``
        reads either format back (figures need no re-simulation).

        Raises
        ------
        ScenarioError
            naming ``timeseries`` when it is not one of ``run_files.FORMATS``.
        """
        files = self.files(timeseries)
        out = Location.of(folder)
        if out.is_local:
            out.mkdir()
        for stem in (TIMESERIES, WEIGHTS):
            remove_other_formats(out, stem, timeseries)
        out.write_many(files)
        return out

    def files(self, timeseries: str = "parquet") -> dict[str, bytes]:
        """``{file name: contents}`` of the run's folder as ``save`` writes it (for a caller
        that writes them with files of its own, such as a batch's completion marker).

        Raises
        ------
        ScenarioError
            naming ``timeseries`` when it is not one of ``run_files.FORMATS``.
        """
        import tomli_w

        check_format(timeseries)
        summary = {"allocator": self.allocator, "error": self.error,
                   "wall_time": self.wall_time, **self.summary}
        return {
            f"{TIMESERIES}.{timeseries}": frame_bytes(self.timeseries, timeseries),
            f"{WEIGHTS}.{timeseries}": frame_bytes(
                weights_frame(self.timeseries.t, self.weights), timeseries),
            "summary.json": json_text(summary).encode("utf-8"),
            "scenario.toml": tomli_w.dumps(self.scenario).encode("utf-8")}

    def to_csv(self, folder: str | os.PathLike[str] | Location) -> Path | Location:
        """``save(folder, timeseries="csv")``: ``timeseries.csv``, ``adaptive_weights.csv``,
        ``summary.json`` and ``scenario.toml`` (a local folder's ``Path`` is returned)."""
        out = self.save(folder, timeseries="csv")
        return out.local_path or out

    @classmethod
    def load(cls, folder: str | os.PathLike[str] | Location) -> SimulationResult:
        """Read a run folder written by ``save`` or ``to_csv`` (a path or any fsspec URL):
        the Parquet tables, or the CSV ones of folders written before Parquet.

        Raises
        ------
        ScenarioError
            naming the file, when one of the folder's files is missing, empty or unreadable.
        """
        import json
        import tomllib

        src = Location.of(folder)

        def read(name: str, parse):
            try:
                return parse((src / name).read_text())
            except FileNotFoundError as exc:
                raise ScenarioError(name, str(src / name), "is missing") from exc
            except (OSError, UnicodeDecodeError, ValueError, tomllib.TOMLDecodeError) as exc:
                raise ScenarioError(name, str(src / name), f"cannot be read: {exc}") from exc

        ts = read_table(src, TIMESERIES)
        if ts.empty and not len(ts.columns):
            raise ScenarioError(f"{TIMESERIES}", str(src), "is empty")
        summary = read("summary.json", json.loads)
        scenario = read("scenario.toml", tomllib.loads)
        weights = np.zeros((len(ts), 2, 1, 3))
        wfile = table_file(src, WEIGHTS)
        if wfile is not None:
            weights = weights_array(read_frame(wfile))
        allocator = summary.pop("allocator", "")
        error = summary.pop("error", None)
        wall = float(summary.get("wall_time", float("nan")))
        return cls(scenario, allocator, ts, summary, weights, wall, error)


def weights_frame(t: pd.Series | np.ndarray, weights: np.ndarray) -> pd.DataFrame:
    """``(k, 2, n2 + 1, 3)`` weights as a tidy table: ``t``, ``Wxi_{row}_{col}``,
    ``Weta_{row}_{col}`` (row 0 is the bias)."""
    k, _, rows, cols = weights.shape
    names = ["t"] + [f"{name}_{r}_{j}" for name in ("Wxi", "Weta") for r in range(rows)
                     for j in range(cols)]
    data = np.empty((k, len(names)))  # one float block: the columns in C order of weights
    data[:, 0] = np.asarray(t, dtype=float)[:k]
    data[:, 1:] = np.asarray(weights, dtype=float).reshape(k, 2 * rows * cols)
    return pd.DataFrame(data, columns=names)


def weights_array(frame: pd.DataFrame) -> np.ndarray:
    """Inverse of ``weights_frame``."""
    rows = 1 + max(int(c.split("_")[1]) for c in frame.columns if c.startswith("Wxi_"))
    out = np.zeros((len(frame), 2, rows, 3))
    for c, name in enumerate(("Wxi", "Weta")):
        for r in range(rows):
            for j in range(3):
                out[:, c, r, j] = frame[f"{name}_{r}_{j}"].to_numpy()
    return out


def summarize(log: SimulationLog, duration: float, wall_time: float, ideal: bool,
              tie_count: int) -> dict[str, Any]:
    """The run's metrics (see ``SimulationResult``). Errors are norms in m and rad."""
    k = log.count
    if k == 0:
        return {"samples": 0}
    pos_err = np.linalg.norm(log.load_ref[:k, :3] - log.load[:k, :3], axis=1)
    att_err = np.linalg.norm(log.load_ref[:k, 3:] - log.load[:k, 3:6], axis=1)
    quad_err = np.linalg.norm(log.quad_ref[:k] - log.quads[:k, :, :3], axis=2)
    geom_err = np.linalg.norm(log.rope_point[:k] - log.quads[:k, :, :3], axis=2)
    applied = np.linalg.norm(log.applied[:k], axis=2)
    pos = log.quads[:k, :, :3]
    n = log.n
    if n > 1:
        iu = np.triu_indices(n, 1)
        diff = pos[:, iu[0]] - pos[:, iu[1]]
        min_sep = float(np.linalg.norm(diff, axis=2).min())
    else:
        min_sep = float("nan")
    status = log.status[:k].astype(str)
    # a degraded answer (the closest wrench, force first) is flown, not a failure
    failures = int(np.sum((status != "optimal") & (status != "inaccurate")
                          & (status != "degraded")))
    ill_posed = int(np.sum(status == "ill-posed"))
    return {
        "samples": int(k),
        "simulated_time": float(log.t[k - 1] + (log.t[1] - log.t[0] if k > 1 else 0.0)),
        "load_pos_rms": _rms(pos_err),
        "load_pos_max": float(pos_err.max()),
        "load_att_rms": _rms(att_err),
        "load_att_max": float(att_err.max()),
        "quad_track_rms": _rms(quad_err.ravel()),
        "quad_track_max": float(quad_err.max()),
        "rope_force_min": float(applied.min()),
        "rope_force_max": float(applied.max()),
        "quad_separation_min": min_sep,
        "rope_geometry_rms": _rms(geom_err.ravel()) if ideal else float("nan"),
        "rope_geometry_max": float(geom_err.max()) if ideal else float("nan"),
        "alloc_failures": failures,
        "alloc_inaccurate": int(np.sum(status == "inaccurate")),
        "alloc_degraded": int(np.sum(status == "degraded")),
        "alloc_ill_posed": ill_posed,
        "alloc_max_equality": float(log.equality[:k].max()),
        "alloc_max_sphere": float(log.sphere[:k].max()),
        "solve_time_median": float(np.median(log.alloc_time[:k])),
        "solve_time_p95": float(np.quantile(log.alloc_time[:k], 0.95)),
        "saturated_samples": int(np.sum(log.saturated[:k] > 0)),
        "envelope_active_fraction": float(log.envelope[:k].mean()),
        "envelope_active_samples": int(log.envelope[:k].any(axis=1).sum()),
        "transition_samples": int(log.transition[:k].sum()),
        "adaptive_w_max": float(log.w_norm[:k].max()),
        "time_allocation": float(log.alloc_time[:k].sum()),
        "time_control": float(log.control_time[:k].sum()),
        "time_dynamics": float(log.dynamics_time[:k].sum()),
        **{f"time_{name}": float(log.stage_time[:k, j].sum())
           for j, name in enumerate(STAGES)},
        "wall_time": float(wall_time),
        "realtime_factor": float(duration / wall_time) if wall_time > 0 else float("inf"),
        "n_agents": int(tie_count),
    }


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values)))) if values.size else float("nan")
