"""The random draws of a sweep's ``[random]`` table: ``Uniform`` (``{low, high, log}``) and
``Choice`` (a list), parsed (``distribution``) and checked against the base scenario
(``check_distribution``)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..errors import ScenarioError
from ..scenario.model import Scenario
from .spec_base import check_field, is_integer_field


@dataclasses.dataclass(frozen=True)
class Uniform:
    """``low <= x <= high`` uniformly (``log``: log-uniformly); ``low``/``high`` are numbers
    or equal-length lists (one draw per entry)."""

    low: float | tuple[float, ...]
    high: float | tuple[float, ...]
    log: bool = False

    def draw(self, rng: np.random.Generator, integer: bool) -> Any:
        low, high = np.asarray(self.low, dtype=float), np.asarray(self.high, dtype=float)
        if integer:
            value = rng.integers(low.astype(np.int64), high.astype(np.int64), endpoint=True)
        elif self.log:
            value = np.exp(rng.uniform(np.log(low), np.log(high)))
        else:
            value = rng.uniform(low, high)
        return np.asarray(value).tolist()


@dataclasses.dataclass(frozen=True)
class Choice:
    """One of ``values``, uniformly."""

    values: tuple[Any, ...]

    def draw(self, rng: np.random.Generator, integer: bool) -> Any:
        return self.values[int(rng.integers(len(self.values)))]


def is_distribution_table(value: Any) -> bool:
    return isinstance(value, Mapping) and bool(value) and set(value) <= {"low", "high", "log"}


def distribution(field: str, value: Any) -> Uniform | Choice:
    where = f"random.{field}"
    if isinstance(value, Uniform | Choice):
        return value
    if isinstance(value, list | tuple):
        if not value:
            raise ScenarioError(where, value, "a list of choices must not be empty")
        return Choice(tuple(value))
    if not isinstance(value, Mapping):
        raise ScenarioError(where, value, "must be {low = ..., high = ...} or a list of choices")
    missing = [k for k in ("low", "high") if k not in value]
    if missing:
        raise ScenarioError(f"{where}.{missing[0]}", value, "is missing")
    log = value.get("log", False)
    if not isinstance(log, bool):
        raise ScenarioError(f"{where}.log", log, "must be true or false")
    low, high = value["low"], value["high"]
    for key, bound in (("low", low), ("high", high)):
        flat = bound if isinstance(bound, list | tuple) else [bound]
        if not flat or not all(isinstance(b, int | float) and not isinstance(b, bool)
                               and math.isfinite(b) for b in flat):
            raise ScenarioError(f"{where}.{key}", bound, "must be a finite number or a list")
    if isinstance(low, list | tuple) != isinstance(high, list | tuple) or (
            isinstance(low, list | tuple) and len(low) != len(high)):
        raise ScenarioError(where, value, "low and high must both be numbers or same-length "
                            "lists")
    lows, highs = np.atleast_1d(low), np.atleast_1d(high)
    if np.any(lows > highs):
        raise ScenarioError(f"{where}.high", high, f"must be >= low ({low})")
    if log and np.any(lows <= 0):
        raise ScenarioError(f"{where}.low", low, "must be > 0 for a log-uniform draw")
    return Uniform(_as_tuple(low), _as_tuple(high), log)


def _as_tuple(value: Any) -> Any:
    return tuple(value) if isinstance(value, list | tuple) else value


def check_distribution(field: str, dist: Uniform | Choice, base: Scenario) -> None:
    if isinstance(dist, Choice):
        for value in dist.values:
            check_field("random", field, value, base)
        return
    integer = is_integer_field(base.to_dict(), field)
    for key in ("low", "high"):
        bound = getattr(dist, key)
        if integer:
            bound = [int(b) for b in bound] if isinstance(bound, tuple) else int(bound)
        else:
            bound = list(bound) if isinstance(bound, tuple) else bound
        check_field("random", field, bound, base, suffix=f".{key}")


__all__ = ["Choice", "Uniform", "check_distribution", "distribution", "is_distribution_table"]
