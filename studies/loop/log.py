"""``SimulationLog``: the closed loop's preallocated per-sample records (no I/O and no
DataFrame in the time-step loop; ``SimulationLog.frame()`` builds the ``timeseries`` table of
``studies.loop.result`` once at the end). ``record`` stores a ``Sample`` with one compiled
call (``_record``) and a few scalar writes."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd
from numba import njit

from allocation.violations import batch_violations
from dynamics.rotations import rotation

AXES = ("x", "y", "z")
ANGLES = ("phi", "theta", "psi")


class SimulationLog:
    """Preallocated per-sample records of one run of ``steps`` samples with ``n`` agents and
    ``hidden`` units in each adaptive element."""

    def __init__(self, steps: int, n: int, hidden: int):
        self.steps, self.n, self.count = steps, n, 0
        z = np.zeros
        self.t = z(steps)
        self.load = z((steps, 12))
        self.load_ref = z((steps, 6))
        self.wrench = z((steps, 6))
        self.quads = z((steps, n, 12))
        self.quad_ref = z((steps, n, 3))
        self.rope_point = z((steps, n, 3))
        self.allocated = z((steps, n, 3))
        self.applied = z((steps, n, 3))
        self.active = np.ones((steps, n), dtype=bool)
        self.rotor = z((steps, n, 4))
        self.saturated = np.zeros((steps, n), dtype=np.int8)
        self.envelope = np.zeros((steps, n), dtype=bool)
        self.transition = np.zeros(steps, dtype=bool)
        self.w_norm = z((steps, n, 2))
        self.w_first = z((steps, 2, hidden + 1, 3))
        """Output-layer weights W_xi, W_eta of quad-rotor 1 (Fig. 5, 6 of the paper)."""
        self.status = np.empty(steps, dtype=object)
        self.iterations = np.zeros(steps, dtype=np.int32)
        self.objective = z(steps)
        self.equality = z(steps)
        self.sphere = z(steps)
        self.alloc_time = z(steps)
        self.control_time = z(steps)
        self.dynamics_time = z(steps)
        self.stage_time = z((steps, 6))
        """Wall seconds per sample of each stage of ``studies.timer.STAGES``."""

    def record(self, sample: Any) -> None:
        """Store one sample of the loop (a ``studies.loop.sample.Sample``) in row
        ``sample.k`` and count it."""
        k = sample.k
        w_xi, w_eta = sample.weights
        _record(k, sample.x, sample.reference, sample.wrench, sample.references, sample.points,
                sample.forces, sample.applied, sample.rotor_speeds_sq, sample.saturated,
                sample.envelope_clamped, w_xi, w_eta, self.load, self.load_ref, self.wrench,
                self.quads, self.quad_ref, self.rope_point, self.allocated, self.applied,
                self.rotor, self.saturated, self.envelope, self.w_norm, self.w_first)
        self.t[k] = sample.t
        if sample.active is not None:
            self.active[k] = sample.active
        self.transition[k] = sample.transition
        result = sample.allocation
        self.status[k] = result.status
        self.iterations[k] = result.iterations
        self.objective[k] = result.objective
        self.count = k + 1

    def set_times(self, timer: Any) -> None:
        """Take the per-sample stage times of a ``StageTimer``: ``stage_time`` ``(steps, 6)``
        and the ``alloc_time``, ``control_time`` (wrench + command + quads) and
        ``dynamics_time`` (plant) columns."""
        self.stage_time = timer.times[:self.steps].copy()
        self.alloc_time[:] = timer.total("allocate")
        self.control_time[:] = timer.total("wrench", "command", "quads")
        self.dynamics_time[:] = timer.total("plant")

    def measure_violations(self, tie_points: np.ndarray, sphere_height: float,
                           sphere_radius: float, max_force: float | np.ndarray | None) -> None:
        """``equality`` and ``sphere``: the violations of (10)-(13) of the forces the loop
        flew, for every sample at once (after the loop, so that measuring costs the
        time-step loop nothing); ``tie_points`` ``(n, 3)`` and the rest as in
        ``allocation.AllocationProblem``."""
        v = batch_violations(tie_points, rotation(self.load[:, 3:6]), self.allocated,
                             self.wrench, sphere_height, sphere_radius, self.active, max_force)
        self.equality[:] = v["equality"]
        self.sphere[:] = v["sphere"]

    def trim(self) -> None:
        """Drop the rows never reached (after a divergence)."""
        k = self.count
        for name, value in vars(self).items():
            if isinstance(value, np.ndarray) and value.shape[:1] == (self.steps,):
                setattr(self, name, value[:k])
        self.steps = k

    def frame(self) -> pd.DataFrame:
        """The tidy time-series table described in the module docstring."""
        k = self.count
        cols: dict[str, Any] = {"t": self.t[:k]}
        load = self.load[:k]
        for j, name in enumerate(AXES + ANGLES):
            cols[f"load_{name}"] = load[:, j]
        for j, name in enumerate(("vx", "vy", "vz", "dphi", "dtheta", "dpsi")):
            cols[f"load_{name}"] = load[:, 6 + j]
        for j, name in enumerate(AXES + ANGLES):
            cols[f"ref_{name}"] = self.load_ref[:k, j]
        cols["load_pos_err"] = np.linalg.norm(self.load_ref[:k, :3] - load[:, :3], axis=1)
        cols["load_att_err"] = np.linalg.norm(self.load_ref[:k, 3:] - load[:, 3:6], axis=1)
        for j, name in enumerate(("fx", "fy", "fz", "tx", "ty", "tz")):
            cols[f"wrench_{name}"] = self.wrench[:k, j]
        for i in range(self.n):
            q = self.quads[:k, i]
            tag = f"q{i + 1}"
            for j, name in enumerate(AXES + ANGLES):
                cols[f"{tag}_{name}"] = q[:, j]
            for j, name in enumerate(("vx", "vy", "vz", "dphi", "dtheta", "dpsi")):
                cols[f"{tag}_{name}"] = q[:, 6 + j]
            for j, name in enumerate(AXES):
                cols[f"{tag}_ref_{name}"] = self.quad_ref[:k, i, j]
            for j, name in enumerate(AXES):
                cols[f"{tag}_rope_{name}"] = self.rope_point[:k, i, j]
            cols[f"{tag}_err"] = np.linalg.norm(self.quad_ref[:k, i] - q[:, :3], axis=1)
            cols[f"{tag}_geom_err"] = np.linalg.norm(self.rope_point[:k, i] - q[:, :3], axis=1)
            for j in range(4):
                cols[f"{tag}_w{j + 1}"] = self.rotor[:k, i, j]
            cols[f"{tag}_sat"] = self.saturated[:k, i]
            cols[f"{tag}_env"] = self.envelope[:k, i]
            cols[f"{tag}_Wxi"] = self.w_norm[:k, i, 0]
            cols[f"{tag}_Weta"] = self.w_norm[:k, i, 1]
        for i in range(self.n):
            for j, name in enumerate(AXES):
                cols[f"F{i + 1}_{name}"] = self.allocated[:k, i, j]
            cols[f"F{i + 1}"] = np.linalg.norm(self.allocated[:k, i], axis=1)
            for j, name in enumerate(AXES):
                cols[f"T{i + 1}_{name}"] = self.applied[:k, i, j]
            cols[f"T{i + 1}"] = np.linalg.norm(self.applied[:k, i], axis=1)
            cols[f"active{i + 1}"] = self.active[:k, i]
        cols["transition"] = self.transition[:k]
        cols["alloc_status"] = self.status[:k].astype(str)
        cols["alloc_iterations"] = self.iterations[:k]
        cols["alloc_time"] = self.alloc_time[:k]
        cols["alloc_objective"] = self.objective[:k]
        cols["alloc_equality"] = self.equality[:k]
        cols["alloc_sphere"] = self.sphere[:k]
        cols["control_time"] = self.control_time[:k]
        cols["dynamics_time"] = self.dynamics_time[:k]
        return pd.DataFrame(cols)


@njit(cache=True)
def _record(k, x, reference, wrench, references, points, forces, applied, speeds_sq, saturated,
            clamped, w_xi, w_eta, log_load, log_ref, log_wrench, log_quads, log_quad_ref,
            log_points, log_allocated, log_applied, log_rotor, log_saturated, log_envelope,
            log_w_norm, log_w_first):
    """Row ``k`` of the log's arrays from one sample's buffers: the state ``x``
    ``(12 (n + 1),)``, the load ``reference`` rows ``(6, 3)``, the ``wrench`` rows ``(10, 3)``,
    the filtered ``references`` ``(3, n, 3)``, the (16) ``points``, the flown ``forces`` and
    the ``applied`` ones ``(n, 3)``, the rotor commands ``speeds_sq`` (rad^2/s^2) and
    ``saturated`` ``(n, 4)``, the envelope's ``clamped`` ``(n,)`` and the output weights
    ``w_xi``, ``w_eta`` ``(n, n2 + 1, 3)`` (their norms and agent 1's)."""
    n = points.shape[0]
    for j in range(12):
        log_load[k, j] = x[j]
    for j in range(3):
        log_ref[k, j] = reference[0, j]
        log_ref[k, 3 + j] = reference[3, j]
        log_wrench[k, j] = wrench[0, j]
        log_wrench[k, 3 + j] = wrench[1, j]
    for i in range(n):
        for j in range(12):
            log_quads[k, i, j] = x[12 * (i + 1) + j]
        for j in range(3):
            log_quad_ref[k, i, j] = references[0, i, j]
            log_points[k, i, j] = points[i, j]
            log_allocated[k, i, j] = forces[i, j]
            log_applied[k, i, j] = applied[i, j]
        count = 0
        for j in range(4):
            log_rotor[k, i, j] = math.sqrt(speeds_sq[i, j])
            count += saturated[i, j]
        log_saturated[k, i] = count
        log_envelope[k, i] = clamped[i]
        a = b = 0.0
        for h in range(w_xi.shape[1]):
            for j in range(3):
                a += w_xi[i, h, j] * w_xi[i, h, j]
                b += w_eta[i, h, j] * w_eta[i, h, j]
        log_w_norm[k, i, 0] = math.sqrt(a)
        log_w_norm[k, i, 1] = math.sqrt(b)
    for h in range(w_xi.shape[1]):
        for j in range(3):
            log_w_first[k, 0, h, j] = w_xi[0, h, j]
            log_w_first[k, 1, h, j] = w_eta[0, h, j]
