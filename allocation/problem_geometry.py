"""The geometry of the allocation problem, compiled: the checks and derived arrays of
``AllocationProblem.updated`` in one pass (``_geometry``: ``R p_i``, ``a_i``, ``|a_i|``, the
slack of (11)-(12)), the matrix of (10) (``equality_rows``), the residual of (10) and the
miss of (12) of given forces (``wrench_residual``, ``sphere_misses``) and the row-wise cross
product every allocator uses (``cross_rows``)."""

from __future__ import annotations

import math

from squadlift.compiled import kernel
from squadlift.geometry import cross_rows  # noqa: F401  (re-exported)

_OK, _NOT_FINITE, _NOT_ROTATION, _ILL_POSED = 0, 1, 2, 3


@kernel
def _geometry(tie, rot, force, torque, r_o, radius, buf):
    """The checks and derived arrays of ``AllocationProblem.updated``, into ``buf`` ``(15 +
    8 n,)``: ``R`` (9, row by row), ``f``, ``tau`` (so that ``buf[:15 + 6 n]`` is the rows
    ``(5 + 2 n, 3)`` ``R``, ``f``, ``tau``, ``arms`` and ``axes`` and ``buf[9:15]`` the wrench
    ``(f, tau)``), ``arms = R p_i`` (n rows), ``axes = a_i = R p_i - r_o e3`` (n rows), then
    ``|a_i|`` (n) and the slack ``|a_i|^2 - r^2`` (n) of (11)-(12). Returns ``_NOT_FINITE``,
    ``_NOT_ROTATION`` (R^T R = I and det R = +1 to 1e-6), ``_ILL_POSED + i`` with ``i`` the
    first tie point inside the sphere, or ``_OK`` (one number: no tuple to box). ``buf`` is
    written only past the checks (a bad rotation or wrench leaves it as it was)."""
    n = tie.shape[0]
    arms, axes, norms, slack = 15, 15 + 3 * n, 15 + 6 * n, 15 + 7 * n
    total = 0.0
    for r in range(3):
        total += force[r] + torque[r] + rot[r, 0] + rot[r, 1] + rot[r, 2]
    if not math.isfinite(total):
        return _NOT_FINITE
    worst = 0.0
    for a in range(3):
        for b in range(a, 3):
            dot = rot[0, a] * rot[0, b] + rot[1, a] * rot[1, b] + rot[2, a] * rot[2, b]
            worst = max(worst, abs(dot - (1.0 if a == b else 0.0)))
    det = (rot[0, 0] * (rot[1, 1] * rot[2, 2] - rot[1, 2] * rot[2, 1])
           - rot[0, 1] * (rot[1, 0] * rot[2, 2] - rot[1, 2] * rot[2, 0])
           + rot[0, 2] * (rot[1, 0] * rot[2, 1] - rot[1, 1] * rot[2, 0]))
    if not worst <= 1e-6 or det <= 0.0:
        return _NOT_ROTATION
    for r in range(3):
        buf[9 + r] = force[r]
        buf[12 + r] = torque[r]
        for c in range(3):
            buf[3 * r + c] = rot[r, c]
    bad = -1
    for i in range(n):
        sq = 0.0
        for r in range(3):
            arm = rot[r, 0] * tie[i, 0] + rot[r, 1] * tie[i, 1] + rot[r, 2] * tie[i, 2]
            buf[arms + 3 * i + r] = arm
            axis = arm - r_o if r == 2 else arm
            buf[axes + 3 * i + r] = axis
            sq += axis * axis
        buf[norms + i] = math.sqrt(sq)
        buf[slack + i] = sq - radius * radius
        if buf[slack + i] <= 0.0 and bad < 0:
            bad = i
    if bad >= 0:
        return _ILL_POSED + bad
    return _OK


@kernel
def equality_rows(arms, mat):
    """``A`` of (10) into ``mat`` ``(6, n, 3)`` for lever arms ``arms`` ``(n, 3)``: rows 0-2
    sum the forces, rows 3-5 sum ``arm x F`` (``[arm]_x`` per rope)."""
    for r in range(6):
        for i in range(arms.shape[0]):
            for c in range(3):
                mat[r, i, c] = 0.0
    for i in range(arms.shape[0]):
        ax, ay, az = arms[i, 0], arms[i, 1], arms[i, 2]
        mat[0, i, 0] = mat[1, i, 1] = mat[2, i, 2] = 1.0
        mat[3, i, 1], mat[3, i, 2] = -az, ay
        mat[4, i, 0], mat[4, i, 2] = az, -ax
        mat[5, i, 0], mat[5, i, 1] = -ay, ax


@kernel
def wrench_residual(arms, forces, wrench, out):
    """``(sum F_i - f, sum arm_i x F_i - tau)`` of (10) into ``out`` ``(6,)``."""
    for r in range(6):
        out[r] = 0.0
    for i in range(forces.shape[0]):
        ax, ay, az = arms[i, 0], arms[i, 1], arms[i, 2]
        fx, fy, fz = forces[i, 0], forces[i, 1], forces[i, 2]
        out[0] += fx
        out[1] += fy
        out[2] += fz
        out[3] += ay * fz - az * fy
        out[4] += az * fx - ax * fz
        out[5] += ax * fy - ay * fx
    for r in range(6):
        out[r] -= wrench[r]


@kernel
def sphere_misses(axes, norms, radius, forces, out):
    """Per-rope perpendicular miss of (12) into ``out`` ``(n,)``: ``(r/|a|)|F| - |a/|a| x
    F|`` (N; negative when satisfied with room to spare)."""
    for i in range(forces.shape[0]):
        norm = norms[i]
        ux, uy, uz = axes[i, 0] / norm, axes[i, 1] / norm, axes[i, 2] / norm
        fx, fy, fz = forces[i, 0], forces[i, 1], forces[i, 2]
        cx, cy, cz = uy * fz - uz * fy, uz * fx - ux * fz, ux * fy - uy * fx
        out[i] = (radius / norm * math.sqrt(fx * fx + fy * fy + fz * fz)
                  - math.sqrt(cx * cx + cy * cy + cz * cz))


__all__ = ["cross_rows", "equality_rows", "sphere_misses", "wrench_residual"]
