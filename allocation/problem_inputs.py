"""The checks of the allocation problem's inputs: each raises ``AllocationError`` naming the
field and the value (arrays and numbers through the shared ``squadlift.validation``)."""

from __future__ import annotations

import numpy as np

from squadlift.validation import finite_array, finite_scalar

from .errors import AllocationError


def _array(name: str, value: object, ndim: int) -> np.ndarray:
    return finite_array(name, value, ndim, AllocationError, copy=True)


def _scalar(name: str, value: object) -> float:
    return finite_scalar(name, value, AllocationError, strings=False)


def _bounds(max_force: object, n: int) -> np.ndarray:
    if max_force is None:
        return np.full(n, np.inf)
    try:
        arr = np.array(max_force, dtype=float)
    except (TypeError, ValueError) as exc:
        raise AllocationError("max_force", max_force, "is not numeric") from exc
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise AllocationError("max_force", max_force, f"has shape {arr.shape}, "
                              f"expected a scalar or ({n},)")
    if np.any(np.isnan(arr)) or np.any(arr <= 0):
        raise AllocationError("max_force", max_force, "must be > 0 (inf allowed) for every rope")
    return arr


def _mask(active: object, n: int) -> np.ndarray:
    if active is None:
        return np.ones(n, dtype=bool)
    arr = np.asarray(active)
    if arr.shape != (n,) or arr.dtype != bool:
        raise AllocationError("active", active, f"must be a boolean array of shape ({n},)")
    return arr.copy()
