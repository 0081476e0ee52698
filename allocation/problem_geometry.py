"""The geometry of the allocation problem, compiled: the checks and derived arrays of
``AllocationProblem.updated`` in one pass (``_geometry``: ``R p_i``, ``a_i``, ``|a_i|``, the
slack of (11)-(12)) and the row-wise cross product every allocator uses (``cross_rows``)."""

from __future__ import annotations

import math

from numba import njit

from squadlift.geometry import cross_rows  # noqa: F401  (re-exported)

_OK, _NOT_FINITE, _NOT_ROTATION, _ILL_POSED = 0, 1, 2, 3


@njit(cache=True)
def _geometry(tie, rot, force, torque, r_o, radius, arms, axes, norms, slack, wrench):
    """The checks and derived arrays of ``AllocationProblem.updated``: ``wrench = (f, tau)``,
    ``arms = R p_i``, ``axes = a_i = R p_i - r_o e3``, ``norms = |a_i|``, ``slack = |a_i|^2 -
    r^2`` (11)-(12). Returns ``(code, index)``: ``_NOT_FINITE``, ``_NOT_ROTATION`` (R^T R = I
    and det R = +1 to 1e-6), ``_ILL_POSED`` with the first tie point inside the sphere, or
    ``_OK``."""
    total = 0.0
    for r in range(3):
        wrench[r] = force[r]
        wrench[3 + r] = torque[r]
        total += force[r] + torque[r] + rot[r, 0] + rot[r, 1] + rot[r, 2]
    if not math.isfinite(total):
        return _NOT_FINITE, -1
    worst = 0.0
    for a in range(3):
        for b in range(a, 3):
            dot = rot[0, a] * rot[0, b] + rot[1, a] * rot[1, b] + rot[2, a] * rot[2, b]
            worst = max(worst, abs(dot - (1.0 if a == b else 0.0)))
    det = (rot[0, 0] * (rot[1, 1] * rot[2, 2] - rot[1, 2] * rot[2, 1])
           - rot[0, 1] * (rot[1, 0] * rot[2, 2] - rot[1, 2] * rot[2, 0])
           + rot[0, 2] * (rot[1, 0] * rot[2, 1] - rot[1, 1] * rot[2, 0]))
    if not worst <= 1e-6 or det <= 0.0:
        return _NOT_ROTATION, -1
    bad = -1
    for i in range(tie.shape[0]):
        sq = 0.0
        for r in range(3):
            arm = rot[r, 0] * tie[i, 0] + rot[r, 1] * tie[i, 1] + rot[r, 2] * tie[i, 2]
            arms[i, r] = arm
            axis = arm - r_o if r == 2 else arm
            axes[i, r] = axis
            sq += axis * axis
        norms[i] = math.sqrt(sq)
        slack[i] = sq - radius * radius
        if slack[i] <= 0.0 and bad < 0:
            bad = i
    if bad >= 0:
        return _ILL_POSED, bad
    return _OK, -1




__all__ = ["cross_rows"]
