"""The input checks every package shares: each returns the checked value or raises the
caller's ``error`` class (a ``FieldError`` subclass) naming the field and the value.

    positive("mass", mass, ModelError)                   # a finite float > 0
    finite_array("force", force, (3,), AllocationError)  # a finite (3,) float array
    finite_array("tie_points", points, 2, AllocationError, copy=True)   # any 2-D shape

One bad number produces the same message wherever it enters: ``is not numeric``, ``has
shape (2,), expected (3,)``, ``contains NaN or infinity``, ``must be a number, not a bool``,
``must be > 0``, ...
"""

from __future__ import annotations

import math

import numpy as np

from .errors import FieldError


def finite_array(field: str, value: object, shape: tuple[int | None, ...] | int,
                 error: type[FieldError] = FieldError, *, copy: bool = False) -> np.ndarray:
    """``value`` as a float array, all finite.

    Parameters
    ----------
    field : str
        The name the error gives.
    value : array_like
    shape : tuple of int or None, or int
        The shape wanted (``None``: any length on that axis), or only the number of
        dimensions.
    error : type of FieldError
        What to raise.
    copy : bool
        Return a copy even when ``value`` already is a float array.

    Returns
    -------
    numpy.ndarray
        Of ``shape``.

    Raises
    ------
    FieldError
        (``error``) when ``value`` is not numeric, has another shape or holds NaN or infinity.
    """
    try:
        arr = np.array(value, dtype=float) if copy else np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise error(field, value, "is not numeric") from exc
    if isinstance(shape, int):
        if arr.ndim != shape:
            raise error(field, value, f"has {arr.ndim} dimensions, expected {shape}")
    elif arr.shape != shape and (arr.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(arr.shape, shape, strict=True)
    )):
        wanted = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        raise error(field, value, f"has shape {arr.shape}, expected {wanted}")
    # one reduction in the common case; the exact test only when the sum is not finite
    if not math.isfinite(float(arr.sum())) and not np.all(np.isfinite(arr)):
        raise error(field, value, "contains NaN or infinity")
    return arr


def finite_scalar(field: str, value: object, error: type[FieldError] = FieldError, *,
                  strings: bool = True) -> float:
    """``value`` as a finite float. Bools are refused (never a physical number), and so are
    strings when ``strings`` is false (``"3.5"`` is then not a number).

    Raises
    ------
    FieldError
        (``error``) for a bool, a refused string, a non-number or NaN / infinity.
    """
    if isinstance(value, bool):
        raise error(field, value, "must be a number, not a bool")
    if not strings and isinstance(value, str | bytes):
        raise error(field, value, "must be a number, not a string")
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise error(field, value, "is not a number") from exc
    if not np.isfinite(number):
        raise error(field, value, "must be finite")
    return number


def positive(field: str, value: object, error: type[FieldError] = FieldError) -> float:
    """``value`` as a finite float > 0 (``finite_scalar``, then the sign)."""
    number = finite_scalar(field, value, error)
    if number <= 0.0:
        raise error(field, value, "must be > 0")
    return number


def non_negative(field: str, value: object, error: type[FieldError] = FieldError) -> float:
    """``value`` as a finite float >= 0 (``finite_scalar``, then the sign)."""
    number = finite_scalar(field, value, error)
    if number < 0.0:
        raise error(field, value, "must be >= 0")
    return number


def inertia_matrix(field: str, value: object, error: type[FieldError] = FieldError
                   ) -> np.ndarray:
    """A symmetric positive-definite ``(3, 3)`` inertia; a ``(3,)`` vector means its diagonal.

    Raises
    ------
    FieldError
        (``error``) for another shape, a non-finite entry, an asymmetric or an indefinite
        matrix.
    """
    arr = np.asarray(value, dtype=float) if not isinstance(value, str) else value
    if isinstance(arr, np.ndarray) and arr.shape == (3,):
        arr = np.diag(arr)
    mat = finite_array(field, arr, (3, 3), error)
    if not np.allclose(mat, mat.T, rtol=1e-9, atol=1e-12):
        raise error(field, value, "is not symmetric")
    if np.linalg.eigvalsh(mat).min() <= 0.0:
        raise error(field, value, "is not positive definite")
    return mat


def boolean_mask(field: str, value: object, n: int, error: type[FieldError] = FieldError
                 ) -> np.ndarray:
    """A ``(n,)`` boolean mask (``error`` for another dtype or shape)."""
    arr = np.asarray(value)
    if arr.dtype != np.bool_:
        raise error(field, value, f"must be booleans, got dtype {arr.dtype}")
    if arr.shape != (n,):
        raise error(field, value, f"has shape {arr.shape}, expected ({n},)")
    return arr


__all__ = ["boolean_mask", "finite_array", "finite_scalar", "inertia_matrix", "non_negative",
           "positive"]
