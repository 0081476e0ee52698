"""Input checks shared by the models: each raises ``ModelError`` naming the field and value.

The controllers (control/) and the scenario (studies/) reuse these, so that one bad number
always produces the same kind of message wherever it enters.
"""

from __future__ import annotations

import math
from typing import TypeVar

import numpy as np

from .errors import ModelError

E = TypeVar("E", bound=ModelError)


def finite_array(
    field: str, value: object, shape: tuple[int | None, ...], error: type[E] = ModelError
) -> np.ndarray:
    """``value`` as a float array of ``shape`` (``None`` = any length there), all finite."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise error(field, value, "is not numeric") from exc
    if arr.shape != shape and (arr.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(arr.shape, shape, strict=True)
    )):
        wanted = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        raise error(field, value, f"has shape {arr.shape}, expected {wanted}")
    # one reduction in the common case; the exact test only when the sum is not finite
    if not math.isfinite(float(arr.sum())) and not np.all(np.isfinite(arr)):
        raise error(field, value, "contains NaN or infinity")
    return arr


def positive(field: str, value: object, error: type[E] = ModelError) -> float:
    """``value`` as a finite float > 0."""
    number = finite_scalar(field, value, error)
    if number <= 0.0:
        raise error(field, value, "must be > 0")
    return number


def non_negative(field: str, value: object, error: type[E] = ModelError) -> float:
    """``value`` as a finite float >= 0."""
    number = finite_scalar(field, value, error)
    if number < 0.0:
        raise error(field, value, "must be >= 0")
    return number


def finite_scalar(field: str, value: object, error: type[E] = ModelError) -> float:
    """``value`` as a finite float (bools are refused: they are never a physical number)."""
    if isinstance(value, bool):
        raise error(field, value, "must be a number, not a bool")
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise error(field, value, "is not a number") from exc
    if not np.isfinite(number):
        raise error(field, value, "must be finite")
    return number


def inertia_matrix(field: str, value: object, error: type[E] = ModelError) -> np.ndarray:
    """A symmetric positive-definite ``(3, 3)`` inertia; a ``(3,)`` vector means its diagonal."""
    arr = np.asarray(value, dtype=float) if not isinstance(value, str) else value
    if isinstance(arr, np.ndarray) and arr.shape == (3,):
        arr = np.diag(arr)
    mat = finite_array(field, arr, (3, 3), error)
    if not np.allclose(mat, mat.T, rtol=1e-9, atol=1e-12):
        raise error(field, value, "is not symmetric")
    if np.linalg.eigvalsh(mat).min() <= 0.0:
        raise error(field, value, "is not positive definite")
    return mat


def boolean_mask(field: str, value: object, n: int, error: type[E] = ModelError) -> np.ndarray:
    """A ``(n,)`` boolean mask (``error`` for another dtype or shape)."""
    arr = np.asarray(value)
    if arr.dtype != np.bool_:
        raise error(field, value, f"must be booleans, got dtype {arr.dtype}")
    if arr.shape != (n,):
        raise error(field, value, f"has shape {arr.shape}, expected ({n},)")
    return arr
