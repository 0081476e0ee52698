"""The checks of the allocation problem's inputs: each raises ``AllocationError`` naming the
field and the value."""

from __future__ import annotations

import math

import numpy as np

from .errors import AllocationError


def _array(name: str, value: object, ndim: int) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise AllocationError(name, value, "is not numeric") from exc
    if arr.ndim != ndim:
        raise AllocationError(name, value, f"has {arr.ndim} dimensions, expected {ndim}")
    # one reduction in the common case; the exact test only when the sum is not finite
    if not math.isfinite(float(arr.sum())) and not np.all(np.isfinite(arr)):
        raise AllocationError(name, value, "contains NaN or infinity")
    return arr


def _scalar(name: str, value: object) -> float:
    if isinstance(value, bool):
        raise AllocationError(name, value, "must be a number, not a bool")
    if isinstance(value, str | bytes):
        raise AllocationError(name, value, "must be a number, not a string")
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise AllocationError(name, value, "is not a number") from exc
    if not np.isfinite(number):
        raise AllocationError(name, value, "must be finite")
    return number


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
