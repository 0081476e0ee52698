"""Failure transitions of the command generator: a survivor's reference moves from where it
is to its new anchor point on a minimum-jerk path instead of jumping.

When the allocation drops a failed agent, the survivors' rope directions of (16) swing: on
a 20 m rope a 10 degree swing moves the anchor point 3.5 m. Fed through the command filter
as a step, that asks ``w^2 D`` (224 m/s^2 at 8 rad/s) of the quad-rotor at once. Instead,
from the detection sample on, each survivor's reference is the blend

    r(t) = r0 + s(tau) (a(t) - r0),    tau = (t - t_d) / T,
    s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5                     (minimum jerk, rest to rest)

of where its reference was at detection, ``r0``, and its live new anchor ``a(t)`` (the
filtered (16) point, which keeps moving with the allocation). For a fixed anchor the path's
acceleration peaks at ``s''_max D / T^2`` with ``s''_max = 10 / sqrt(3)``, so the duration

    T = max(T_min, sqrt(s''_max D / a_budget))

keeps a survivor moving ``D`` metres within its acceleration budget ``a_budget``. The
derivatives follow by the product rule (``r' = s' / T (a - r0) + s a'`` and so on), so the
path is C2 and ends on the anchor with the anchor's own rate and acceleration: nothing jumps
at either end.

Plain numeric functions (float arrays in, arrays out), so that a compiled loop can call them.
"""

from __future__ import annotations

import math

import numpy as np

PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)
"""``max |s''|`` of the minimum-jerk profile on ``[0, 1]`` (at ``tau = (3 -+ sqrt 3) / 6``)."""


def min_jerk(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rest-to-rest minimum-jerk profile and its first two derivatives in ``tau``.

    Parameters
    ----------
    tau : ndarray, shape (n,)
        Normalised time; clipped into ``[0, 1]`` (before: 0, after: 1, both at rest).

    Returns
    -------
    s, ds, dds : ndarray, shape (n,)
        ``s = 10 tau^3 - 15 tau^4 + 6 tau^5`` and its derivatives with respect to ``tau``.
    """
    x = np.minimum(np.maximum(tau, 0.0), 1.0)
    x2 = x * x
    s = x2 * x * (10.0 + x * (-15.0 + 6.0 * x))
    ds = 30.0 * x2 * (1.0 - x) * (1.0 - x)
    dds = 60.0 * x * (1.0 + x * (-3.0 + 2.0 * x))
    inside = (tau > 0.0) & (tau < 1.0)
    return s, ds * inside, dds * inside


def transition_durations(distance: np.ndarray, budget: np.ndarray | float,
                         min_duration: float) -> np.ndarray:
    """Durations ``T = max(T_min, sqrt(s''_max D / a_budget))`` (s) ``(n,)``.

    Parameters
    ----------
    distance : ndarray, shape (n,)
        How far each reference has to move (m), >= 0.
    budget : ndarray, shape (n,), or float
        Each survivor's acceleration budget (m/s^2), > 0.
    min_duration : float
        The shortest transition (s), >= 0.
    """
    return np.maximum(np.sqrt(PEAK_ACCELERATION * distance / budget), min_duration)


def swung(raw: np.ndarray, previous: np.ndarray | None, limit: float) -> bool:
    """Whether some raw anchor ``(n, 3)`` moved more than ``limit`` (m) since the previous
    sample's ``previous`` ``(n, 3)`` (``None``: no previous sample): a rope that comes back
    taut in a new direction, which would otherwise step the reference across the sky."""
    if previous is None:
        return False
    gap = raw - previous
    return bool(np.einsum("ij,ij->i", gap, gap).max() > limit * limit)


def turn_toward(previous: np.ndarray, target: np.ndarray, limit: np.ndarray | float
                ) -> np.ndarray:
    """Unit directions ``(n, 3)`` turned from ``previous`` toward ``target`` (both unit,
    ``(n, 3)``) by at most ``limit`` rad each (``(n,)`` or a float), along the great circle;
    ``target`` itself where it is within the limit."""
    cos = np.clip(np.einsum("ij,ij->i", previous, target), -1.0, 1.0)
    angle = np.arccos(cos)
    step = np.minimum(angle, limit)
    far = angle > step + 1e-15
    if not far.any():
        return target
    # the part of target perpendicular to previous, as a unit vector (any for antipodes)
    perp = target - cos[:, None] * previous
    size = np.sqrt(np.einsum("ij,ij->i", perp, perp))
    safe = np.where(size > 1e-12, size, 1.0)
    perp = perp / safe[:, None]
    turned = np.cos(step)[:, None] * previous + np.sin(step)[:, None] * perp
    return np.where(far[:, None] & (size > 1e-12)[:, None], turned, target)


def blend(start: np.ndarray, value: np.ndarray, rate: np.ndarray, acceleration: np.ndarray,
          elapsed: float, durations: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The blended reference ``r0 + s (a - r0)`` and its two time derivatives.

    Parameters
    ----------
    start : ndarray, shape (n, 3)
        ``r0``, each reference at detection.
    value, rate, acceleration : ndarray, shape (n, 3)
        The live anchor ``a`` and its derivatives.
    elapsed : float
        Time since detection (s), >= 0.
    durations : ndarray, shape (n,)
        Each row's transition duration ``T`` (s), > 0.

    Returns
    -------
    value, rate, acceleration : ndarray, shape (n, 3)
        The reference to fly; equal to the anchor's once ``elapsed >= T``.
    """
    inv = 1.0 / np.maximum(durations, 1e-12)  # a zero duration: already on the anchor
    s, ds, dds = min_jerk(elapsed * inv)
    ds = ds * inv
    dds = dds * inv * inv
    gap = value - start
    out_value = start + s[:, None] * gap
    out_rate = ds[:, None] * gap + s[:, None] * rate
    out_accel = dds[:, None] * gap + 2.0 * ds[:, None] * rate + s[:, None] * acceleration
    return out_value, out_rate, out_accel


def hanging_attitude(attitude: np.ndarray, rate: np.ndarray, reference_attitude: np.ndarray,
                     reference_rate: np.ndarray, reference_rate_dot: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The load's attitude reference once it is allowed to hang: roll and pitch follow the
    load (no stiffness, their rates damped to zero), the yaw keeps the nominal reference.

    After a failure the nominal attitude may be out of reach (with the paper's layout and
    one rope cut, the centre of mass sits under the diagonal of two tie points and only one
    rope can turn the load about that diagonal, in one direction only); a stiff attitude
    loop then asks a torque no upward rope can give, and the allocation trades the load's
    force for it. Hanging, the load swings as the pendulum its ropes make (the tie points
    are above the centre of mass) and the damping term of (9) is all the torque asked.

    Parameters
    ----------
    attitude, rate : ndarray, shape (3,)
        The load's Euler angles and rates.
    reference_attitude, reference_rate, reference_rate_dot : ndarray, shape (3,)
        The nominal reference.

    Returns
    -------
    attitude, rate, rate_dot : ndarray, shape (3,)
        The reference to track.
    """
    att = reference_attitude.copy()
    att[:2] = attitude[:2]
    rat = reference_rate.copy()
    rat[:2] = 0.0
    acc = reference_rate_dot.copy()
    acc[:2] = 0.0
    del rate
    return att, rat, acc


__all__ = ["PEAK_ACCELERATION", "blend", "hanging_attitude", "min_jerk", "swung", "turn_toward",
           "transition_durations"]
