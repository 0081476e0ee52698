"""Checks of a whole scenario that no single field can make, run when it is validated,
before anything is built: the size of one run, and tie points outside the constraint sphere.

Size: a run preallocates its log (``studies.loop.result.SimulationLog``: one row of about
``40 + 30 n + 6 (hidden + 1)`` numbers per sample) and each quad-rotor's network holds
``(n_inputs + 1) hidden + 3 (hidden + 1)`` weights per channel. A scenario whose run would
need more than ``MAX_RUN_BYTES`` is refused with a ``ScenarioError`` naming the field that
makes it large and the memory it would need, instead of a MemoryError after minutes.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import ScenarioError

MAX_RUN_BYTES = 2 * 1024**3
"""The memory one run may preallocate (2 GiB; the paper's run needs about 3 MB)."""
NETWORK_INPUTS = 32
"""An upper estimate of the adaptive element's inputs per channel (``n_inputs``)."""


def log_numbers_per_sample(n: int, hidden: int) -> int:
    """Numbers the run log keeps per sample for ``n`` agents and ``hidden`` units."""
    return 40 + 30 * n + 6 * (hidden + 1)


def run_bytes(samples: int, n: int, hidden: int) -> tuple[int, int]:
    """``(log, network)`` bytes of a run of ``samples`` samples."""
    log = 8 * samples * log_numbers_per_sample(n, hidden)
    network = 8 * 4 * n * 2 * ((NETWORK_INPUTS + 1) * hidden + 3 * (hidden + 1))
    return log, network


def check_run_size(scenario: Any) -> None:
    """Refuse a scenario whose run would need more than ``MAX_RUN_BYTES``.

    Raises
    ------
    ScenarioError
        naming ``simulation.duration``, ``simulation.dt`` or ``adaptive.hidden`` and the
        memory the run would need.
    """
    sim, hidden, n = scenario.simulation, scenario.adaptive.hidden, scenario.n
    samples = math.ceil(sim.duration / sim.dt)
    log, network = run_bytes(samples, n, hidden)
    if log + network <= MAX_RUN_BYTES:
        return
    need = f"{(log + network) / 1024**3:.3g} GiB (limit {MAX_RUN_BYTES / 1024**3:g} GiB)"
    if network > MAX_RUN_BYTES / 2 or hidden * 6 > 40 + 30 * n:
        raise ScenarioError("adaptive.hidden", hidden,
                            f"is too large: the run would need {need}")
    default = type(sim)()
    field, value = (("simulation.duration", sim.duration)
                    if sim.duration / default.duration >= default.dt / sim.dt
                    else ("simulation.dt", sim.dt))
    raise ScenarioError(field, value, f"makes {samples:.3g} samples (duration / dt); the run "
                        f"log would need {need}")


def check_tie_points(scenario: Any) -> None:
    """Refuse tie points inside the constraint sphere (12) at the level attitude the
    maneuver starts from: ``|p_i - r_o e3| <= r`` makes (12) ill-posed (NOTES section 3).

    Raises
    ------
    ScenarioError
        naming ``load.tie_points[i]`` (for a ``rectangle`` or ``ellipse`` layout, the i-th
        point of the layout) and the distance.
    """
    points = scenario.load.tie_point_array()
    a = scenario.allocation
    distance = np.linalg.norm(points - np.array([0.0, 0.0, a.sphere_height]), axis=1)
    inside = np.flatnonzero(distance <= a.sphere_radius)
    if inside.size:
        i = int(inside[0])
        raise ScenarioError(f"load.tie_points[{i}]", points[i].tolist(),
                            f"lies inside the constraint sphere: |p - r_o e3| = "
                            f"{distance[i]:.4g} m <= allocation.sphere_radius = "
                            f"{a.sphere_radius:.4g} m, so (12) is ill-posed")
