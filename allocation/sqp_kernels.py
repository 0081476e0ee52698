"""The numerics of ``sqp``'s smooth program, compiled (numba ``njit``, cached on disk): what
SLSQP asks at every iterate (``allocation.sqp_program`` documents the program and its
scaling).

The scaling ``x = T y`` is block diagonal (one symmetric ``3 x 3`` block ``T_i`` per rope in
service, ``blocks`` ``(k, 3, 3)``), so every product with ``T`` is done rope by rope. Rows
of the Jacobian are in the order of ``RopeProgram``: the ``meq`` rows of (10), then (12) for
each rope, the bound of each bounded rope (``bounded`` ``(kb,)`` positions), (13) for each
rope; rows after those (rate limits, carrier cone) are written by ``SampleRates`` in Python.

One implementation: with ``NUMBA_DISABLE_JIT=1`` the same functions run as Python.
"""

from __future__ import annotations

import math

import numpy as np

from squadlift.compiled import callee, kernel

RADIAL_STRETCH = 30.0
"""Largest extra scale along a taut rope's own direction (see ``RopeProgram.scale_at``)."""


@callee
def _zero(mat):
    """``mat[:, :] = 0`` as a loop (a slice assignment compiles numba's shape checks)."""
    for r in range(mat.shape[0]):
        for c in range(mat.shape[1]):
            mat[r, c] = 0.0


@callee
def _copy(source, start, target):
    """``target[:, :] = source[start:]`` as a loop."""
    for r in range(target.shape[0]):
        for c in range(target.shape[1]):
            target[r, c] = source[start + r, c]


@kernel
def scaling(x0, eps, keep, matrix, caps, blocks, scale, cone_weight, cone_keep, bound_weight,
            fixed, y0):
    """``RopeProgram.scale_at`` at forces ``x0`` ``(3k,)``: the blocks ``T_i`` and the dense
    ``scale`` ``(3k, 3k)``, the row weights of (12) (``cone_weight = 1/s_i``,
    ``cone_keep = keep_i / s_i``) and of the bounds (``0.5 / caps``), the constant rows
    ``fixed`` ``(meq + mineq, 3k)`` (``matrix @ T`` and (13)), and ``y0 = T^-1 x0``."""
    k = blocks.shape[0]
    meq = matrix.shape[0]
    kb = caps.shape[0]
    eps2 = eps * eps
    _zero(scale)
    _zero(fixed)
    for i in range(k):
        fx, fy, fz = x0[3 * i], x0[3 * i + 1], x0[3 * i + 2]
        sq = fx * fx + fy * fy + fz * fz
        size = math.sqrt(sq + eps2)
        mag = math.sqrt(sq)
        if mag > 0.0:
            dx, dy, dz = fx / mag, fy / mag, fz / mag
        else:
            dx, dy, dz = 0.0, 0.0, 0.0
        stretch = min(max(size / eps, 1.0), RADIAL_STRETCH)
        root = math.sqrt(size)
        d = (dx, dy, dz)
        for r in range(3):
            for c in range(3):
                value = root * ((1.0 if r == c else 0.0) + (stretch - 1.0) * d[r] * d[c])
                blocks[i, r, c] = value
                scale[3 * i + r, 3 * i + c] = value
        cone_weight[i] = 1.0 / size
        cone_keep[i] = keep[i] * cone_weight[i]
        along = (fx * dx + fy * dy + fz * dz) * (1.0 / stretch - 1.0)
        y0[3 * i] = (fx + along * dx) / root
        y0[3 * i + 1] = (fy + along * dy) / root
        y0[3 * i + 2] = (fz + along * dz) / root
        # constant rows: (10) times T, and (13) (F_iz = row 2 of T_i y_i)
        for row in range(meq):
            for c in range(3):
                fixed[row, 3 * i + c] = (matrix[row, 3 * i] * blocks[i, 0, c]
                                         + matrix[row, 3 * i + 1] * blocks[i, 1, c]
                                         + matrix[row, 3 * i + 2] * blocks[i, 2, c])
        for c in range(3):
            fixed[meq + k + kb + i, 3 * i + c] = blocks[i, 2, c]
    for b in range(kb):
        bound_weight[b] = 0.5 / caps[b]


@callee
def unscaled(blocks, y, x):
    """``x = T y`` ``(3k,)``."""
    for i in range(blocks.shape[0]):
        for r in range(3):
            x[3 * i + r] = (blocks[i, r, 0] * y[3 * i] + blocks[i, r, 1] * y[3 * i + 1]
                            + blocks[i, r, 2] * y[3 * i + 2])


@kernel
def inequalities(x, unit, cone_keep, cone_weight, bounded, bound_weight, caps2, out):
    """The scaled rows (12), bound and (13) at forces ``x`` ``(3k,)`` into ``out``
    (``2k + kb`` entries from 0)."""
    k = unit.shape[0]
    kb = bounded.shape[0]
    for i in range(k):
        fx, fy, fz = x[3 * i], x[3 * i + 1], x[3 * i + 2]
        sq = fx * fx + fy * fy + fz * fz
        dot = fx * unit[i, 0] + fy * unit[i, 1] + fz * unit[i, 2]
        out[i] = cone_keep[i] * sq - cone_weight[i] * dot * dot  # (12) / (|a|^2 s)
        out[k + kb + i] = fz  # (13)
    for b in range(kb):
        j = bounded[b]
        fx, fy, fz = x[3 * j], x[3 * j + 1], x[3 * j + 2]
        out[k + b] = bound_weight[b] * (caps2[b] - (fx * fx + fy * fy + fz * fz))


@kernel
def inequality_jacobian(x, unit, cone_keep, cone_weight, bounded, bound_weight, blocks, jac,
                        offset):
    """The gradients in ``y`` of the scaled (12) and bound rows into ``jac`` from row
    ``offset`` (``T_i`` times the gradient in ``F_i``; ``T_i`` is symmetric)."""
    k = unit.shape[0]
    for i in range(k):
        fx, fy, fz = x[3 * i], x[3 * i + 1], x[3 * i + 2]
        dot = fx * unit[i, 0] + fy * unit[i, 1] + fz * unit[i, 2]
        w = cone_weight[i] * dot
        gx = 2.0 * (cone_keep[i] * fx - w * unit[i, 0])
        gy = 2.0 * (cone_keep[i] * fy - w * unit[i, 1])
        gz = 2.0 * (cone_keep[i] * fz - w * unit[i, 2])
        for c in range(3):
            jac[offset + i, 3 * i + c] = (blocks[i, c, 0] * gx + blocks[i, c, 1] * gy
                                          + blocks[i, c, 2] * gz)
    for b in range(bounded.shape[0]):
        j = bounded[b]
        g = -2.0 * bound_weight[b]
        gx, gy, gz = g * x[3 * j], g * x[3 * j + 1], g * x[3 * j + 2]
        for c in range(3):
            jac[offset + k + b, 3 * j + c] = (blocks[j, c, 0] * gx + blocks[j, c, 1] * gy
                                              + blocks[j, c, 2] * gz)


@kernel
def smooth_norms(x, eps2):
    """The smoothed (14) ``sum_i sqrt(|F_i|^2 + eps^2)`` of forces ``x`` ``(3k,)``."""
    total = 0.0
    for i in range(x.shape[0] // 3):
        total += math.sqrt(x[3 * i] ** 2 + x[3 * i + 1] ** 2 + x[3 * i + 2] ** 2 + eps2)
    return total


@kernel
def program_value(blocks, y, matrix, wrench, unit, cone_keep, cone_weight, bounded,
                  bound_weight, caps2, eps2, tie_break, x, constraints):
    """``RopeProgram.value`` without rate rows: writes ``x = T y``, the rows of (10) and
    the inequalities into ``constraints``; returns the smoothed (14) plus the tie-break."""
    unscaled(blocks, y, x)
    meq, nv = matrix.shape
    for r in range(meq):
        total = 0.0
        for c in range(nv):
            total += matrix[r, c] * x[c]
        constraints[r] = total - wrench[r]
    inequalities(x, unit, cone_keep, cone_weight, bounded, bound_weight, caps2,
                 constraints[meq:])
    squares = 0.0
    for i in range(blocks.shape[0]):
        squares += x[3 * i] ** 2 + x[3 * i + 1] ** 2 + x[3 * i + 2] ** 2
    return smooth_norms(x, eps2) + 0.5 * tie_break * squares


@kernel
def program_gradient(blocks, y, unit, cone_keep, cone_weight, bounded, bound_weight, eps2,
                     tie_break, fixed, meq, x, grad, jac):
    """``RopeProgram.gradient`` without rate rows: writes ``x = T y``, the cost gradient in
    ``y`` into ``grad`` and the Jacobian (``fixed`` plus the non-linear rows) into ``jac``."""
    unscaled(blocks, y, x)
    for i in range(blocks.shape[0]):
        fx, fy, fz = x[3 * i], x[3 * i + 1], x[3 * i + 2]
        w = 1.0 / math.sqrt(fx * fx + fy * fy + fz * fz + eps2) + tie_break
        gx, gy, gz = fx * w, fy * w, fz * w
        for c in range(3):
            grad[3 * i + c] = blocks[i, c, 0] * gx + blocks[i, c, 1] * gy + blocks[i, c, 2] * gz
    _copy(fixed, 0, jac)
    inequality_jacobian(x, unit, cone_keep, cone_weight, bounded, bound_weight, blocks, jac,
                        meq)


@kernel
def phase_value(blocks, y, matrix, wrench, unit, cone_keep, cone_weight, bounded,
                bound_weight, caps2, x, constraints):
    """``PhaseOne.value`` without rate rows: the inequalities into ``constraints`` from row
    0; returns ``1/2 |A x - w|^2``."""
    unscaled(blocks, y, x)
    inequalities(x, unit, cone_keep, cone_weight, bounded, bound_weight, caps2, constraints)
    meq, nv = matrix.shape
    total = 0.0
    for r in range(meq):
        res = -wrench[r]
        for c in range(nv):
            res += matrix[r, c] * x[c]
        total += res * res
    return 0.5 * total


@kernel
def phase_gradient(blocks, y, matrix, wrench, unit, cone_keep, cone_weight, bounded,
                   bound_weight, fixed, x, grad, jac):
    """``PhaseOne.gradient`` without rate rows: ``T A^T (A x - w)`` into ``grad`` and the
    inequality rows (``fixed`` after (10), plus the non-linear rows) into ``jac``."""
    unscaled(blocks, y, x)
    meq, nv = matrix.shape
    res = np.empty(meq)
    for r in range(meq):
        total = -wrench[r]
        for c in range(nv):
            total += matrix[r, c] * x[c]
        res[r] = total
    for c in range(nv):
        total = 0.0
        for r in range(meq):
            total += matrix[r, c] * res[r]
        grad[c] = total  # in x; turned into y below
    for i in range(blocks.shape[0]):
        gx, gy, gz = grad[3 * i], grad[3 * i + 1], grad[3 * i + 2]
        for c in range(3):
            grad[3 * i + c] = blocks[i, c, 0] * gx + blocks[i, c, 1] * gy + blocks[i, c, 2] * gz
    _copy(fixed, meq, jac)
    inequality_jacobian(x, unit, cone_keep, cone_weight, bounded, bound_weight, blocks, jac, 0)


@kernel
def residual(matrix, wrench, x):
    """Max abs residual of the rows of (10) ``matrix x - wrench``."""
    worst = 0.0
    for r in range(matrix.shape[0]):
        total = -wrench[r]
        for c in range(matrix.shape[1]):
            total += matrix[r, c] * x[c]
        worst = max(worst, abs(total))
    return worst


@kernel
def violation(x, unit, ratio, bounded, caps):
    """Largest violation at forces ``x`` ``(3k,)`` of (12) (perpendicular miss, N), (13) and
    the bounds; 0 when all hold."""
    worst = 0.0
    for i in range(unit.shape[0]):
        fx, fy, fz = x[3 * i], x[3 * i + 1], x[3 * i + 2]
        sq = fx * fx + fy * fy + fz * fz
        dot = fx * unit[i, 0] + fy * unit[i, 1] + fz * unit[i, 2]
        miss = ratio[i] * math.sqrt(sq) - math.sqrt(max(sq - dot * dot, 0.0))
        worst = max(worst, miss, -fz)
    for b in range(bounded.shape[0]):
        j = bounded[b]
        mag = math.sqrt(x[3 * j] ** 2 + x[3 * j + 1] ** 2 + x[3 * j + 2] ** 2)
        worst = max(worst, mag - caps[b])
    return worst


__all__ = ["RADIAL_STRETCH", "inequalities", "inequality_jacobian", "phase_gradient",
           "phase_value", "program_gradient", "program_value", "residual", "scaling",
           "smooth_norms", "unscaled", "violation"]
