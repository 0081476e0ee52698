"""``SimulationLog``: the closed loop's preallocated per-sample records (no I/O and no
DataFrame in the time-step loop; ``SimulationLog.frame()`` builds the ``timeseries`` table of
``studies.loop.result`` once at the end). ``record`` stores a ``Sample`` with one compiled
call (``_record``) and a few scalar writes."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from allocation.violations import batch_violations
from dynamics.rotations import rotation
from squadlift.compiled import kernel

AXES = ("x", "y", "z")
ANGLES = ("phi", "theta", "psi")


class SimulationLog:
    """Preallocated per-sample records of one run of ``steps`` samples with ``n`` agents and
    ``hidden`` units in each adaptive element."""

    def __init__(self, steps: int, n: int, hidden: int):
        self.steps, self.n, self.count = steps, n, 0
        z = np.zeros
        self.rows = z((steps, row_width(n, hidden)))
        """The float records, one row per sample (``_record`` writes a row in one call); the
        named arrays below are views of its columns (``row_fields``)."""
        for name, (start, stop, shape) in row_fields(n, hidden).items():
            view = self.rows[:, start:stop].reshape((steps, *shape))
            setattr(self, name, view[:, 0] if shape == (1,) else view)
        self.active = np.ones((steps, n), dtype=bool)
        self.saturated = np.zeros((steps, n), dtype=np.int8)
        self.envelope = np.zeros((steps, n), dtype=bool)
        self.transition = np.zeros(steps, dtype=bool)
        self.status = np.empty(steps, dtype=object)
        self.iterations = np.zeros(steps, dtype=np.int32)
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
        result = sample.allocation
        load_rows, agent_rows = sample.load_rows, sample.agent_rows
        if load_rows is None or agent_rows is None:  # a sample whose buffers are not shared
            load_rows = np.concatenate([sample.reference, sample.wrench])
            agent_rows = np.concatenate([sample.references, sample.points[None],
                                         sample.forces[None]])
        _record(k, sample.t, result.objective, sample.x, load_rows, agent_rows,
                sample.applied, sample.rotor_speeds_sq, sample.saturated,
                sample.envelope_clamped, w_xi, w_eta, self.rows, self.saturated, self.envelope)
        if sample.active is not None:
            self.active[k] = sample.active
        self.transition[k] = sample.transition
        self.status[k] = result.status
        self.iterations[k] = result.iterations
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


def row_fields(n: int, hidden: int) -> dict[str, tuple[int, int, tuple[int, ...]]]:
    """The columns of ``SimulationLog.rows`` for ``n`` agents and ``hidden`` units: each named
    array's ``(start, stop, shape of one sample)``, in the order ``_record`` writes them."""
    shapes = {"t": (1,), "objective": (1,), "load": (12,), "load_ref": (6,), "wrench": (6,),
              "quads": (n, 12), "quad_ref": (n, 3), "rope_point": (n, 3),
              "allocated": (n, 3), "applied": (n, 3), "rotor": (n, 4), "w_norm": (n, 2),
              "w_first": (2, hidden + 1, 3)}
    fields, start = {}, 0
    for name, shape in shapes.items():
        stop = start + math.prod(shape)
        fields[name] = (start, stop, shape)
        start = stop
    return fields


def row_width(n: int, hidden: int) -> int:
    """Numbers per row of ``SimulationLog.rows``."""
    return 26 + 30 * n + 6 * (hidden + 1)


@kernel
def _record(k, t, objective, x, load_rows, agent_rows, applied, speeds_sq, saturated, clamped,
            w_xi, w_eta, rows, log_saturated, log_envelope):
    """Row ``k`` of the log from one sample's buffers, in the columns of ``row_fields``: the
    time ``t``, the allocation's ``objective``, the state ``x`` ``(12 (n + 1),)``, the load
    reference and wrench rows ``load_rows`` ``(16, 3)`` (``Sample.load_rows``), the filtered
    references, (16) points and flown forces ``agent_rows`` ``(5, n, 3)``
    (``Sample.agent_rows``), the ``applied`` forces ``(n, 3)``, the rotor commands
    ``speeds_sq`` (rad^2/s^2) and ``saturated`` ``(n, 4)``, the envelope's ``clamped``
    ``(n,)`` and the output weights ``w_xi``, ``w_eta`` ``(n, n2 + 1, 3)`` (their norms and
    agent 1's); the saturation counts and the envelope flags into their own arrays."""
    n, width = applied.shape[0], w_xi.shape[1]
    row = rows[k]
    row[0], row[1] = t, objective
    for j in range(12):
        row[2 + j] = x[j]
    for j in range(3):
        row[14 + j] = load_rows[0, j]  # position reference
        row[17 + j] = load_rows[3, j]  # attitude reference
        row[20 + j] = load_rows[6, j]  # f
        row[23 + j] = load_rows[7, j]  # tau_w
    quads, refs, points = 26, 26 + 12 * n, 26 + 15 * n
    forces, pulls, rotor, norms = 26 + 18 * n, 26 + 21 * n, 26 + 24 * n, 26 + 28 * n
    for i in range(n):
        for j in range(12):
            row[quads + 12 * i + j] = x[12 * (i + 1) + j]
        for j in range(3):
            row[refs + 3 * i + j] = agent_rows[0, i, j]
            row[points + 3 * i + j] = agent_rows[3, i, j]
            row[forces + 3 * i + j] = agent_rows[4, i, j]
            row[pulls + 3 * i + j] = applied[i, j]
        count = 0
        for j in range(4):
            row[rotor + 4 * i + j] = math.sqrt(speeds_sq[i, j])
            count += saturated[i, j]
        log_saturated[k, i] = count
        log_envelope[k, i] = clamped[i]
        a = b = 0.0
        for h in range(width):
            for j in range(3):
                a += w_xi[i, h, j] * w_xi[i, h, j]
                b += w_eta[i, h, j] * w_eta[i, h, j]
        row[norms + 2 * i] = math.sqrt(a)
        row[norms + 2 * i + 1] = math.sqrt(b)
    first = 26 + 30 * n
    for h in range(width):
        for j in range(3):
            row[first + 3 * h + j] = w_xi[0, h, j]
            row[first + 3 * (width + h) + j] = w_eta[0, h, j]
