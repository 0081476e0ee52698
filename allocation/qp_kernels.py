"""The per-sample numerics of the ``qp`` allocator, compiled (numba ``njit``, cached on disk).

- ``cone_rows``: each rope's inscribed cone in closed form (``allocation.qp.cone_table``
  documents the formulas and the columns) and its polyhedral faces and caps, written into
  ``QPData.blocks`` and ``QPData.cap_bounds``;
- ``table_rows``: the same table from cones computed elsewhere (the degenerate ropes that
  ``allocation.cones.inscribed_cones`` handles);
- ``dense_fill``: ``QPData`` into the dense ``A``, ``lower``, ``upper`` of DAQP and
  qpsolvers (``allocation.qp_data.DenseQP``);
- ``osqp_fill``: ``QPData`` into OSQP's ``Ax`` (CSC order), ``l`` and ``u``
  (``allocation.qp_osqp``).

One implementation: with ``NUMBA_DISABLE_JIT=1`` the same functions run as Python.
"""

from __future__ import annotations

import math

import numpy as np

from squadlift.compiled import callee, kernel

from .cone_kernels import LEAN_FLOOR

AXIS, B1, B2 = slice(0, 3), slice(3, 6), slice(6, 9)
FACE_COEF, TENT_COEF = slice(9, 12), slice(12, 15)
GAMMA, COS_GAMMA, COS_RHO = 15, 16, 12
TABLE_WIDTH = 17
NO_CAP, PLANE, TENT = 0, 1, 2
"""``cap`` codes of ``cone_rows``."""


@callee
def _frame_row(dx, dy, dz, gamma, half_turn_cos, row):
    """Row of ``cone_table`` for the unit axis ``d`` and half-angle ``gamma``: the frame
    ``(b1, b2)`` of ``cones.cone_generators`` (``b1 = d x helper / |.|``, helper ``e3``
    unless ``d`` is vertical (``cone_kernels.LEAN_FLOOR``), then ``e1``; ``b2 = d x b1``) and the
    face and tent coefficients."""
    if math.hypot(dx, dy) <= LEAN_FLOOR:  # d x e1 = (0, d_z, -d_y)
        b1x, b1y, b1z = 0.0, dz, -dy
    else:  # d x e3 = (d_y, -d_x, 0)
        b1x, b1y, b1z = dy, -dx, 0.0
    inv = 1.0 / math.sqrt(b1x * b1x + b1y * b1y + b1z * b1z)
    b1x, b1y, b1z = b1x * inv, b1y * inv, b1z * inv
    row[0], row[1], row[2] = dx, dy, dz
    row[3], row[4], row[5] = b1x, b1y, b1z
    row[6] = dy * b1z - dz * b1y
    row[7] = dz * b1x - dx * b1z
    row[8] = dx * b1y - dy * b1x
    sin_g, cos_g = math.sin(gamma), math.cos(gamma)
    along = sin_g * half_turn_cos
    scale = 1.0 / math.sqrt(along * along + cos_g * cos_g)
    row[9] = along * scale
    row[10] = row[11] = -cos_g * scale
    tan_r = sin_g / ((1.0 + cos_g) * half_turn_cos)  # tan(gamma / 2) / cos(pi / F)
    cos_r = 1.0 / math.sqrt(1.0 + tan_r * tan_r)
    row[12] = cos_r
    row[13] = row[14] = tan_r * cos_r
    row[15] = gamma
    row[16] = cos_g


@callee
def closed_form_table(axes, norms, radius, half_turn_cos, table):
    """``cone_table`` in closed form; returns the first rope whose cone it cannot build
    (``a_i`` vertical, or no cone of positive width), or -1."""
    for i in range(axes.shape[0]):
        ax, ay, az = axes[i, 0], axes[i, 1], axes[i, 2]
        norm = norms[i]
        delta = math.acos(min(abs(az) / norm, 1.0))
        beta = math.asin(radius / norm)
        c0 = min(0.5 * math.pi, math.pi - delta - beta)
        gamma = 0.5 * (c0 + delta - beta)
        horizontal = math.hypot(ax, ay)
        if gamma <= 1e-9 or horizontal <= 1e-12 * norm:
            return i
        # the axis leans theta = c0 - gamma from vertical, away from the upward nappe:
        # outward (along a's horizontal part) when a points down, inward when it points up
        lean = math.sin(c0 - gamma) * (1.0 if az <= 0.0 else -1.0) / horizontal
        _frame_row(lean * ax, lean * ay, math.cos(c0 - gamma), gamma, half_turn_cos,
                   table[i])
    return -1


@kernel
def table_rows(cone_axes, half_angles, half_turn_cos, table):
    """``cone_table`` rows ``(n, TABLE_WIDTH)`` for given unit axes ``(n, 3)`` and
    half-angles ``(n,)``."""
    for i in range(cone_axes.shape[0]):
        _frame_row(cone_axes[i, 0], cone_axes[i, 1], cone_axes[i, 2], half_angles[i],
                   half_turn_cos, table[i])


@callee
def blocks_from_table(table, cos_mid, sin_mid, cap, bounds, carrier, carrier_bound,
                      blocks, cap_bounds):
    """``QPData.blocks`` ``(n, 3, F + c)`` and ``cap_bounds`` ``(n, c)`` from ``table``.

    Face ``k`` of rope ``i``: ``N_ik = a d - b (cos(mu_k) b1 + sin(mu_k) b2)``
    (``mu_k = 2 pi (k + 1/2) / F``, ``cos_mid``, ``sin_mid`` ``(F,)``). Caps (``cap``): the
    plane ``d . F <= M cos(gamma)`` or the tent ``t_k . F <= M cos(rho)``; then the
    ``carrier`` rows ``(F, 3)`` (none when it has no rows) with bound ``carrier_bound``.
    """
    n, faces = table.shape[0], cos_mid.shape[0]
    n_carrier = carrier.shape[0]
    for i in range(n):
        t = table[i]
        for k in range(faces):
            c, s = cos_mid[k], sin_mid[k]
            for r in range(3):
                blocks[i, r, k] = t[9] * t[r] + t[10] * t[3 + r] * c + t[11] * t[6 + r] * s
        col = faces
        if cap == PLANE:
            for r in range(3):
                blocks[i, r, col] = t[r]
            cap_bounds[i, 0] = bounds[i] * t[16]
            col += 1
        elif cap == TENT:
            for k in range(faces):
                c, s = cos_mid[k], sin_mid[k]
                for r in range(3):
                    blocks[i, r, col + k] = (t[12] * t[r] + t[13] * t[3 + r] * c
                                             + t[14] * t[6 + r] * s)
                cap_bounds[i, k] = bounds[i] * t[12]
            col += faces
        for j in range(n_carrier):
            for r in range(3):
                blocks[i, r, col + j] = carrier[j, r]
            cap_bounds[i, col - faces + j] = carrier_bound


@kernel
def cone_rows(axes, norms, radius, half_turn_cos, cos_mid, sin_mid, cap, bounds, carrier,
              carrier_bound, table, blocks, cap_bounds):
    """``closed_form_table`` then ``blocks_from_table`` in one call; returns -1, or the first rope
    whose cone the closed form cannot build (nothing is written then)."""
    bad = closed_form_table(axes, norms, radius, half_turn_cos, table)
    if bad >= 0:
        return bad
    blocks_from_table(table, cos_mid, sin_mid, cap, bounds, carrier, carrier_bound, blocks,
                      cap_bounds)
    return -1


@kernel
def dense_fill(arms, blocks, mask, wrench, cap_bounds, n_faces, infinity, a, lower, upper):
    """Write a sample into ``DenseQP``'s ``a`` ``(6 + n (F + c), 3n)``, ``lower``, ``upper``
    (rows: (10), then each rope's faces and caps); the columns of a rope out of service are
    zero. Returns whether every rope serves."""
    n, per = arms.shape[0], blocks.shape[2]
    caps = cap_bounds.shape[1]
    for r in range(a.shape[0]):
        for c in range(a.shape[1]):
            a[r, c] = 0.0
    full = True
    for i in range(n):
        base = 6 + i * per
        for j in range(caps):
            upper[base + n_faces + j] = min(cap_bounds[i, j], infinity)
        if not mask[i]:
            full = False
            continue
        c = 3 * i
        x, y, z = arms[i, 0], arms[i, 1], arms[i, 2]
        a[0, c] = a[1, c + 1] = a[2, c + 2] = 1.0
        # [arm]_x = [[0, -z, y], [z, 0, -x], [-y, x, 0]]
        a[3, c + 1], a[3, c + 2] = -z, y
        a[4, c], a[4, c + 2] = z, -x
        a[5, c], a[5, c + 1] = -y, x
        for k in range(per):
            for r in range(3):
                a[base + k, c + r] = blocks[i, r, k]
    for r in range(6):
        lower[r] = wrench[r]
        upper[r] = wrench[r]
    return full


@kernel
def osqp_fill(arms, blocks, mask, wrench, cap_bounds, n_faces, infinity, values, lower,
              upper):
    """Write a sample into OSQP's ``Ax`` ``values`` ``(n, 3, 3 + F + c)`` (per column
    ``(i, axis)``: its identity entry of (10), its two torque entries, its faces and caps),
    ``l`` and ``u``; a rope out of service has its whole column block zero."""
    n, per = arms.shape[0], blocks.shape[2]
    caps = cap_bounds.shape[1]
    for i in range(n):
        base = 6 + i * per
        for j in range(caps):
            upper[base + n_faces + j] = min(cap_bounds[i, j], infinity)
        if not mask[i]:
            for r in range(3):
                for k in range(values.shape[2]):
                    values[i, r, k] = 0.0
            continue
        x, y, z = arms[i, 0], arms[i, 1], arms[i, 2]
        # torque rows (4, 5) for F_x, (3, 5) for F_y, (3, 4) for F_z: the columns of [arm]_x
        values[i, 0, 1], values[i, 0, 2] = z, -y
        values[i, 1, 1], values[i, 1, 2] = -z, x
        values[i, 2, 1], values[i, 2, 2] = y, -x
        for r in range(3):
            values[i, r, 0] = 1.0
            for k in range(per):
                values[i, r, 3 + k] = blocks[i, r, k]
    for r in range(6):
        lower[r] = wrench[r]
        upper[r] = wrench[r]


def face_angles(faces: int) -> tuple[np.ndarray, np.ndarray]:
    """``cos(mu_k)``, ``sin(mu_k)`` ``(F,)`` of the faces' bisectors, ``mu_k = 2 pi k / F -
    pi/2`` (between the rays of ``cones.ray_angles``: face 0 is centred on ``-b2``)."""
    mid = 2 * np.pi * np.arange(faces) / faces - 0.5 * np.pi
    return np.cos(mid), np.sin(mid)


__all__ = ["AXIS", "B1", "B2", "COS_GAMMA", "COS_RHO", "FACE_COEF", "GAMMA", "NO_CAP",
           "PLANE", "TABLE_WIDTH", "TENT", "TENT_COEF", "blocks_from_table", "closed_form_table",
           "cone_rows",
           "dense_fill", "face_angles", "osqp_fill", "table_rows"]
