"""Wind: a world-frame force that depends on time only (paper (49), corrected by NOTES 6).

A wind model is anything with ``force(t) -> (3,)``: the force, in newtons, that the wind
applies to EACH body it acts on (the load and every quad-rotor in the Section 7 scenario),
at the body's centre of mass. ``CoupledSystem`` (dynamics.system) decides which bodies feel it.

    f_k(t) = rho_k exp(-((t - t_k) / sigma_k)^2),  k = x, y, z            (49), NOTES 6

The printed (49) lacks the minus sign in the exponent (it would grow without bound).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from .errors import ModelError
from .validation import finite_array, finite_scalar

__all__ = ["GaussianGust", "NoWind", "SteadyWind", "SumOfWinds", "Wind"]


@runtime_checkable
class Wind(Protocol):
    """A wind model: ``force(t)`` ``(3,)``, world frame, N, applied to EACH body it acts on."""

    def force(self, t: float) -> np.ndarray:
        """World-frame force ``(3,)`` at time ``t`` (s) on one body."""
        ...


def _time(t: object) -> float:
    return finite_scalar("t", t)


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr = np.array(arr, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class NoWind:
    """No wind: ``force(t) == 0``."""

    def force(self, t: float) -> np.ndarray:
        """``(3,)`` zeros."""
        _time(t)
        return np.zeros(3)


@dataclass(frozen=True, eq=False)
class SteadyWind:
    """A constant force ``(3,)`` (N) on each body."""

    value: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", _frozen(finite_array("wind.value", self.value, (3,))))

    def force(self, t: float) -> np.ndarray:
        """``value`` ``(3,)`` (a fresh copy)."""
        _time(t)
        return self.value.copy()


@dataclass(frozen=True, eq=False)
class GaussianGust:
    """One Gaussian pulse per axis, (49) with the sign of NOTES 6.

    ``amplitude`` ``(3,)`` is ``rho`` (N, any sign: it sets the direction), ``centre`` ``(3,)``
    is ``t_k`` (s), ``width`` ``(3,)`` is ``sigma_k`` (s, > 0). The pulse on axis ``k`` peaks at
    ``rho_k`` at ``t = t_k`` and falls to ``rho_k / e`` at ``t_k +- sigma_k``.
    """

    amplitude: np.ndarray
    centre: np.ndarray
    width: np.ndarray
    _inv_width: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        amplitude = finite_array("gust.amplitude", self.amplitude, (3,))
        centre = finite_array("gust.centre", self.centre, (3,))
        width = finite_array("gust.width", self.width, (3,))
        if np.any(width <= 0.0):
            raise ModelError("gust.width", self.width, "every width must be > 0")
        object.__setattr__(self, "amplitude", _frozen(amplitude))
        object.__setattr__(self, "centre", _frozen(centre))
        object.__setattr__(self, "width", _frozen(width))
        object.__setattr__(self, "_inv_width", _frozen(1.0 / width))

    @classmethod
    def paper(cls) -> GaussianGust:
        """Section 7 (NOTES 6): ``rho = 2 N`` on each axis, centred at ``t = 25, 35, 40 s`` on
        x, y, z, ``sigma = 2 s``."""
        return cls(amplitude=(2.0, 2.0, 2.0), centre=(25.0, 35.0, 40.0), width=(2.0, 2.0, 2.0))

    def force(self, t: float) -> np.ndarray:
        """(49), NOTES 6: ``rho * exp(-((t - t_c) / sigma)^2)`` ``(3,)``."""
        z = (_time(t) - self.centre) * self._inv_width
        return self.amplitude * np.exp(-(z * z))


@dataclass(frozen=True, eq=False, init=False)
class SumOfWinds:
    """The sum of several wind models: ``SumOfWinds(gust, SteadyWind(...), ...)``."""

    winds: tuple[Wind, ...]

    def __init__(self, *winds: Wind) -> None:
        for index, wind in enumerate(winds):
            if not isinstance(wind, Wind):
                raise ModelError(f"winds[{index}]", wind, "has no force(t) method")
        object.__setattr__(self, "winds", tuple(winds))

    def force(self, t: float) -> np.ndarray:
        """Sum of every model's force ``(3,)`` (zeros when empty)."""
        t = _time(t)
        total = np.zeros(3)
        for wind in self.winds:
            total = total + wind.force(t)
        return total
