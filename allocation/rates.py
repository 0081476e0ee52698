"""Rate-aware allocation: how far each rope's force may move from one sample to the next.

Options of the ``sqp``, ``socp`` and ``qp`` allocators (all off by default, which is the
paper's program and today's answers, bit for bit):

- ``rate_weight`` ``w`` (1/N, ``>= 0``): adds ``w/2 sum_i |F_i - P_i|^2`` to the cost, ``P_i``
  the previous sample's answer (``Allocator.previous``);
- ``max_change`` ``d`` (N, ``> 0``): the hard bound ``|F_i - P_i| <= d`` per sample;
- ``max_turn`` ``theta`` (rad, in ``(0, pi/2)``): the hard bound ``angle(F_i, P_i) <= theta``
  per sample for each rope that was taut (``|P_i| >= RateLimits.slack``). The set is the
  convex cone ``|F - (e.F) e| <= tan(theta) (e.F)``, ``e = P / |P|``: it contains ``F = 0``,
  so a rope may always go slack.

They apply to the ropes in service in this sample, from the second sample on (a first sample,
a ``reset`` or a change of rope count has no previous answer). The bounds are HARD: with them
the exact program can become infeasible (a redistribution larger than ``d`` in one sample),
and a prioritised wrench (``AllocationProblem.priority``) keeps them, as every hard constraint.
Each allocator writes them its own way: smooth rows of SLSQP in ``sqp``
(``allocation.sqp_program``), second-order cones in ``socp`` (``allocation.socp_rates``) and
polyhedral rows in ``qp`` (``allocation.qp_rates``: a box of half-width ``d / sqrt(3)``
inside the ball, ``faces`` planes inside the turn cone): inner approximations, as everywhere
in ``qp``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import AllocationError


@dataclass(frozen=True)
class RateLimits:
    """Validated rate options (module docstring); ``AllocationError`` names the option."""

    rate_weight: float = 0.0
    max_change: float | None = None
    max_turn: float | None = None
    slack: float = 1e-3
    """N: a previous force weaker than this has no direction, so no turn bound."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "rate_weight", _number("rate_weight", self.rate_weight,
                                                        0.0, math.inf, low_open=False))
        if self.max_change is not None:
            object.__setattr__(self, "max_change",
                               _number("max_change", self.max_change, 0.0, math.inf))
        if self.max_turn is not None:
            object.__setattr__(self, "max_turn",
                               _number("max_turn", self.max_turn, 0.0, math.pi / 2))

    @property
    def enabled(self) -> bool:
        """Whether any rate option is on."""
        return self.rate_weight > 0 or self.max_change is not None or self.max_turn is not None

    def options(self) -> dict[str, float]:
        """The options that are on (for allocator labels)."""
        out: dict[str, float] = {}
        if self.rate_weight > 0:
            out["rate_weight"] = self.rate_weight
        if self.max_change is not None:
            out["max_change"] = self.max_change
        if self.max_turn is not None:
            out["max_turn"] = self.max_turn
        return out

    def applies(self, previous: np.ndarray | None, n: int) -> bool:
        """Whether this sample has a previous answer ``(n, 3)`` to be rate-limited against."""
        return self.enabled and previous is not None and previous.shape == (n, 3)

    def turning(self, previous: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """``(n,)`` bool: ropes in service whose previous force is taut (turn-bounded)."""
        if self.max_turn is None:
            return np.zeros(mask.shape, dtype=bool)
        return mask & (np.linalg.norm(previous, axis=1) >= self.slack)


def turn_frames(previous: np.ndarray) -> np.ndarray:
    """``(n, 3, 3)``: rows ``e, b1, b2``, an orthonormal frame with ``e = P/|P|`` (``e3`` for a
    zero ``P``)."""
    mags = np.linalg.norm(previous, axis=1)
    e = np.where(mags[:, None] > 0, previous / np.where(mags > 0, mags, 1.0)[:, None],
                 np.array([0.0, 0.0, 1.0]))
    helper = np.where((np.abs(e[:, 2]) < 0.9)[:, None], np.array([0.0, 0.0, 1.0]),
                      np.array([1.0, 0.0, 0.0]))
    b1 = np.cross(e, helper)
    b1 /= np.linalg.norm(b1, axis=1)[:, None]
    b2 = np.cross(e, b1)
    return np.stack([e, b1, b2], axis=1)


def rate_options(rate_weight: object, max_change: object, max_turn: object) -> RateLimits:
    """``RateLimits`` from allocator keyword values (``None``/``0`` mean off)."""
    return RateLimits(rate_weight=0.0 if rate_weight is None else rate_weight,  # type: ignore[arg-type]
                      max_change=max_change, max_turn=max_turn)  # type: ignore[arg-type]


def _number(name: str, value: object, low: float, high: float, low_open: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise AllocationError(name, value, "must be a number")
    number = float(value)
    below = number <= low if low_open else number < low
    if not math.isfinite(number) or below or number >= high:
        bracket = "(" if low_open else "["
        raise AllocationError(name, value, f"must be a finite number in {bracket}{low:g}, "
                                           f"{high:g})")
    return number


NO_RATES = RateLimits()
"""No rate option on (the carrier cone's rows ride on the same machinery without them)."""
