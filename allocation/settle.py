"""The end of every ``Allocator.solve``, compiled (numba ``njit``, cached on disk): the
solver's forces copied with the ropes out of service zeroed, checked finite, and their
objective (14) in the same pass."""

from __future__ import annotations

import math

from squadlift.compiled import kernel


@kernel
def settle(forces, mask, out):
    """Copy ``forces`` ``(n, 3)`` into ``out`` ``(n, 3)`` with the rows of ropes out of
    service (``mask`` ``(n,)`` false) zeroed; return ``sum_i |F_i|`` (14) of ``out``, or NaN
    when some force is not finite (``out`` is then not to be used)."""
    total = 0.0
    finite = True
    for i in range(forces.shape[0]):
        x, y, z = forces[i, 0], forces[i, 1], forces[i, 2]
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
            finite = False
        if not mask[i]:
            x = y = z = 0.0
        out[i, 0], out[i, 1], out[i, 2] = x, y, z
        total += math.sqrt(x * x + y * y + z * z)
    return total if finite else math.nan


__all__ = ["settle"]
