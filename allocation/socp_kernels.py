"""The per-sample data of ``socp`` and its Clarabel backend, compiled (numba ``njit``, cached on
disk): ``scaled_sample`` computes the numbers of one sample's ``socp_data.SampleData``,
``clarabel_fill`` writes them into the fixed sparsity pattern of
``allocation.socp_clarabel._Layout`` (which lists the blocks), and ``sample_fill`` does both
in one call, through the layout's own buffers.

One implementation: with ``NUMBA_DISABLE_JIT=1`` the same functions run as Python.
"""

from __future__ import annotations

import math

from squadlift.compiled import kernel

EQUALITY, UP, BOUND, CONE, CARRIER = 0, 1, 2, 3, 4
"""Positions in ``starts`` of the blocks' first entries in triplet order ..."""
B_UP, B_BOUND, B_CONE, B_CARRIER = 5, 6, 7, 8
"""... and of their first rows in ``b`` (the wrench rows are 0-5); -1 for an absent block."""


@kernel
def clarabel_fill(arms, columns, bound_gain, gains, wrench, upward_value, bound_value,
                  offsets, slope, lift, starts, values, order, nzval, b):
    """Write the sample's numbers into ``values`` (triplet order), gather them into
    ``nzval`` (CSC order, ``nzval[j] = values[order[j]]``) and fill ``b``.

    Per rope ``i`` (``columns`` 1.0 in service, 0.0 out): its dense ``6 x 3`` block of
    (10) (rows 0-2 the identity, rows 3-5 ``d(arm x F) / dF``, entry ``(k, j)`` at ``6 k +
    j``), ``-columns_i`` on (13), ``bound_gain_i`` on its bound row, ``-G_i`` ``(3, 3)`` on
    its approximation cone and, with a carrier cone (``starts[CARRIER] >= 0``), ``-slope``
    on its first row; ``b`` gets the wrench, ``upward_value``, ``bound_value``, the cone
    ``offsets`` ``(n, 3)`` and ``slope * lift``.
    """
    n = arms.shape[0]
    eq, up, bound, cone, carrier = (starts[EQUALITY], starts[UP], starts[BOUND],
                                    starts[CONE], starts[CARRIER])
    for i in range(n):
        col = columns[i]
        a0, a1, a2 = arms[i, 0] * col, arms[i, 1] * col, arms[i, 2] * col
        e = eq + 18 * i
        # F_x: identity row 0, torque rows 4 (a2) and 5 (-a1)
        values[e + 0], values[e + 1], values[e + 2] = col, 0.0, 0.0
        values[e + 3], values[e + 4], values[e + 5] = 0.0, a2, -a1
        # F_y: identity row 1, torque rows 3 (-a2) and 5 (a0)
        values[e + 6], values[e + 7], values[e + 8] = 0.0, col, 0.0
        values[e + 9], values[e + 10], values[e + 11] = -a2, 0.0, a0
        # F_z: identity row 2, torque rows 3 (a1) and 4 (-a0)
        values[e + 12], values[e + 13], values[e + 14] = 0.0, 0.0, col
        values[e + 15], values[e + 16], values[e + 17] = a1, -a0, 0.0
        values[up + i] = -col
        values[bound + i] = bound_gain[i]
        c = cone + 9 * i
        for j in range(3):
            for k in range(3):
                values[c + 3 * j + k] = -gains[i, j, k]
        if carrier >= 0:
            values[carrier + 3 * i] = -slope
    for j in range(order.shape[0]):
        nzval[j] = values[order[j]]
    for r in range(6):
        b[r] = wrench[r]
    b_up, b_bound, b_cone, b_carrier = (starts[B_UP], starts[B_BOUND], starts[B_CONE],
                                        starts[B_CARRIER])
    for i in range(n):
        b[b_up + i] = upward_value[i]
        b[b_bound + i] = bound_value[i]
        for j in range(3):
            b[b_cone + 3 * i + j] = offsets[i, j]
        if b_carrier >= 0:
            b[b_carrier + 3 * i] = slope * lift


@kernel
def scaled_sample(force, wrench, mask, bounds, gains, offsets, out_wrench, columns, upward,
                  bound_gain, bound_value, out_gains, out_offsets):
    """The numbers of ``socp_data.sample_data``; returns the scale (the largest force
    component asked, at least 1 N). Every force-valued number is divided by it; a rope out
    of service gets zero gains and the vacuous offsets ``(1, 0, 0)``, and a bound row only
    where the rope serves and is bounded (else ``0 t <= 1``)."""
    scale = max(1.0, abs(force[0]), abs(force[1]), abs(force[2]))
    for r in range(6):
        out_wrench[r] = wrench[r] / scale
    for i in range(mask.shape[0]):
        serving = mask[i]
        columns[i] = 1.0 if serving else 0.0
        upward[i] = 0.0 if serving else 1.0
        bounded = serving and bounds[i] < math.inf
        bound_gain[i] = 1.0 if bounded else 0.0
        bound_value[i] = bounds[i] / scale if bounded else 1.0
        for j in range(3):
            for k in range(3):
                out_gains[i, j, k] = gains[i, j, k] if serving else 0.0
            out_offsets[i, j] = offsets[i, j] / scale if serving else (1.0 if j == 0 else 0.0)
    return scale


@kernel
def sample_fill(force, wrench, mask, bounds, gains, offsets, arms, slope, lift, scratch,
                scratch_gains, scratch_offsets, starts, values, order, nzval, b):
    """``scaled_sample`` then ``clarabel_fill``: the problem's ``force``, ``wrench``,
    ``mask``, ``bounds`` and ``arms`` with the cone rows ``gains`` ``(n, 3, 3)`` and
    ``offsets`` ``(n, 3)`` (unscaled) written into ``nzval`` and ``b``; ``slope`` and
    ``lift`` are the carrier cone's ``tan(carrier_tilt)`` and ``carrier_lift`` (N, unscaled;
    ignored without the cone). ``scratch`` ``(5, >= max(n, 6))`` holds the scaled wrench,
    columns, upward values, bound gains and bound values, ``scratch_gains`` ``(n, 3, 3)``
    and ``scratch_offsets`` ``(n, 3)`` the scaled gains and offsets (C-ordered, as the
    arrays ``scaled_sample`` and ``clarabel_fill`` get from Python: one compilation each).
    Returns the scale."""
    n = mask.shape[0]
    out_wrench, columns, upward = scratch[0, :6], scratch[1, :n], scratch[2, :n]
    bound_gain, bound_value = scratch[3, :n], scratch[4, :n]
    out_gains, out_offsets = scratch_gains, scratch_offsets
    scale = scaled_sample(force, wrench, mask, bounds, gains, offsets, out_wrench, columns,
                          upward, bound_gain, bound_value, out_gains, out_offsets)
    clarabel_fill(arms, columns, bound_gain, out_gains, out_wrench, upward, bound_value,
                  out_offsets, slope, lift / scale, starts, values, order, nzval, b)
    return scale


__all__ = ["clarabel_fill", "sample_fill", "scaled_sample"]
