"""Small vector helpers every package uses (numpy only)."""

from __future__ import annotations

import numpy as np


def read_only(arr: np.ndarray) -> np.ndarray:
    """``arr`` as a C-contiguous float array that cannot be written (a read-only view of it
    when it can).

    Parameters
    ----------
    arr : ndarray
        Any array.

    Returns
    -------
    ndarray
        The same numbers, read-only: a compiled kernel handed both these and an allocation
        problem's own (read-only) arrays is compiled for one type, not two.
    """
    out = np.ascontiguousarray(arr, dtype=float)
    if out.flags.writeable:
        out = out.view()
        out.setflags(write=False)
    return out


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` row by row, with broadcasting (``(3,)`` against ``(n, 3)`` works).

    Parameters
    ----------
    a, b : ndarray, shape (..., 3)
        Vectors; their leading shapes broadcast.

    Returns
    -------
    ndarray, shape (..., 3)
        The cross products (faster than ``np.cross`` on the loop's small arrays).
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    out[..., 0] = ay * bz - az * by
    out[..., 1] = az * bx - ax * bz
    out[..., 2] = ax * by - ay * bx
    return out


__all__ = ["cross_rows"]
