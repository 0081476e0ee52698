"""What one sample of the closed loop produced: the record ``SimulationLog.record`` takes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from allocation import Allocation


@dataclass(slots=True)
class Sample:
    """What one sample of the loop produced (``SimulationLog.record`` takes it).

    The arrays are the loop's own buffers, rewritten at the next sample: copy what you keep.

    Attributes
    ----------
    k, t : int, float
        The sample and its time (s).
    x : (12 (n + 1),)
        The state at ``t``.
    reference : (6, 3)
        The load's reference: rows position, velocity, acceleration, attitude, rate,
        rate_dot (``control.LoadReference``'s fields).
    wrench : (10, 3)
        The load controller's command (6)-(9): rows f, tau_w, tau_eta, v_xi, v_eta, e_xi,
        e_eta (``control.load.LoadCommand``'s fields), then the load's rotation R (3 rows).
    allocation : Allocation
        The allocator's answer. Its ``problem`` is the loop's too: the next sample rewrites
        it in place (``AllocationProblem.updated``'s ``into``), so read what you need of it
        (``residual``, ``violations``) within the sample.
    forces : (n, 3)
        The rope forces the loop flew (the allocation, its fallback, after the force lag).
    references : (3, n, 3)
        The filtered quad-rotor references: value, rate, acceleration.
    points : (n, 3)
        The raw (16) points.
    applied : (n, 3)
        The forces the ropes applied to the load.
    rotor_speeds_sq, saturated : (n, 4)
        The quad-rotor controller's squared rotor speeds and which of them it clipped.
    envelope_clamped : (n,)
        Where the thrust envelope acted.
    active : (n,) or None
        The agents the allocator counted on.
    weights : ((n, n2 + 1, 3), (n, n2 + 1, 3))
        The adaptive elements' output weights W_xi, W_eta after this sample's learning step.
    transition : bool
        Whether the command generator flew a failure transition this sample.
    load_rows : (16, 3) or None
        ``reference`` and ``wrench`` as the rows of one buffer (the loop's, of which those
        two are views), for a record in one compiled call; ``None``: not shared.
    agent_rows : (5, n, 3) or None
        ``references`` (3 rows), ``points`` and ``forces`` as the rows of one buffer (the
        loop's), or ``None``.
    """

    k: int
    t: float
    x: np.ndarray
    reference: np.ndarray
    wrench: np.ndarray
    allocation: Allocation | None
    forces: np.ndarray
    references: np.ndarray
    points: np.ndarray
    applied: np.ndarray
    rotor_speeds_sq: np.ndarray
    saturated: np.ndarray
    envelope_clamped: np.ndarray
    active: np.ndarray | None
    weights: tuple[np.ndarray, np.ndarray]
    transition: bool = False
    load_rows: np.ndarray | None = None
    agent_rows: np.ndarray | None = None


__all__ = ["Sample"]
