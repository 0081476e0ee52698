"""The penalty convex-concave procedure of ``socp:cone=linearized`` (Lipp and Boyd,
"Variations and extensions of the convex-concave procedure", 2016, algorithm 3.1).

Each pass linearises (12) at the last answer (its tangent cones, ``allocation.socp_data``),
relaxes every rope's cone by a slack ``sigma_i >= 0`` (N) and solves

    minimise   sum_i |F_i| (+ tie-break) + penalty_k sum_i sigma_i            (14)
    such that  (10), (13), the bounds, |(s_i1, s_i2)| <= s_i0 + sigma_i

with ``penalty_{k+1} = min(growth * penalty_k, cap)``. The relaxed program is feasible
whenever (10), (13) and the bounds are (the slacks can absorb any cone), so ANY start works:
an infeasible start (a wrench the inscribed cones cannot carry, a previous answer from
another attitude) is pulled towards (12) by the growing penalty, and a feasible one (slacks
at zero) descends monotonically as the plain convex-concave procedure does. The relaxed
program's own infeasibility is therefore an EXACT certificate (no forces meet (10), (13)
and the bounds), and slacks that stay above ``SLACK_TOLERANCE`` at the cap are the
penalty's (local) certificate that (12) cannot be met as well.

Stopping rule (``passes="auto"``): after a pass whose slacks are below ``SLACK_TOLERANCE``,
stop when the relative decrease of the objective from the previous slack-free pass is at
most ``decrease``, or when the answer already sits on the cones it was solved with, i.e.
the predicted decrease of one more pass, ``sum_i |F_i| (1 - w_i . w_i') / sum_i |F_i|``
(``w_i`` the cone axis used, ``w_i'`` the answer's own), is at most ``decrease``: a warm
start in a slowly varying sequence then stops after ONE pass. At most ``max_passes``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .base import Outcome
from .cone_kernels import turned_share
from .cones import InscribedCones
from .problem import AllocationProblem
from .result import AllocationStatus, record
from .socp_data import ConeRows, Linearization, linearization, rope_prices, tangent_rows

SLACK_TOLERANCE = 1e-7
"""Relative to ``max(1, |f|_inf)``: the largest cone slack (N) at which a pass counts as
slack-free (its answer then meets (12) to about this much)."""
STALL_PASSES = 3
"""Slacks that fall by less than ``STALL_DROP`` over this many passes have stalled: the
start gives way to the next, or, for the last start at the penalty cap, the slacks are
declared impossible to drive to zero (the penalty's infeasibility certificate)."""
STALL_DROP = 0.1


@dataclass(frozen=True)
class PenaltySettings:
    """The schedule and stopping rule (``SOCPAllocator`` documents each)."""

    passes: int | None  # None: "auto"
    max_passes: int
    penalty: float
    growth: float
    cap: float
    decrease: float
    slack_force: float


@dataclass(frozen=True)
class PassAnswer:
    """One pass: its ``Outcome``, the cone ``slacks`` ``(n,)`` N and the multipliers
    ``prices`` ``(6,)`` of (10) (each ``None`` if the solver gave none)."""

    outcome: Outcome
    slacks: np.ndarray | None
    prices: np.ndarray | None = None


@dataclass(frozen=True)
class PenaltyResult:
    """What the passes produced: the ``outcome`` to return, the ``linearization`` of the
    pass that produced it (``None`` when none did), the ``passes`` made and that pass's
    multipliers ``prices`` ``(6,)`` of (10) (``None`` if none)."""

    outcome: Outcome
    linearization: Linearization | None
    passes: int
    prices: np.ndarray | None = None


def predicted_decrease(problem: AllocationProblem, lin: Linearization,
                       forces: np.ndarray, slack_force: float,
                       prices: np.ndarray | None = None, gain: float = 0.0) -> float:
    """How much one more pass may still lower the objective, relative to it.

    ``sum_i |F_i| (1 - w_i . w_i') / sum_i |F_i|`` over the taut ropes in service: how far
    the answer's own tangent directions ``w'`` turned from the cones' axes ``w``; ``inf``
    when a slack rope's worth through (10) (``socp_data.rope_prices``, from ``prices``)
    says a pull inside its next tangent cone would pay (more than ``1 + gain`` N of
    objective per N) and that cone differs from the one it had.
    """
    slack = np.empty(problem.n, dtype=np.bool_)
    share, slack_any = turned_share(problem.axes, problem.axis_norms, problem.mask,
                                    np.ascontiguousarray(forces, dtype=float),
                                    lin.directions, slack_force,
                                    slack)  # compiled: allocation.cone_kernels
    if prices is not None and slack_any:
        nxt = linearization(problem, forces, lambda: _no_cones(), slack_force, prices)
        turned = np.einsum("ij,ij->i", nxt.directions, lin.directions) < 1.0 - 1e-9
        worth = rope_prices(problem, prices)
        size_w = np.sqrt(np.einsum("ij,ij->i", worth, worth))
        # the best pull inside the next cone (half-angle pi/2 - beta around its axis)
        angle = np.arccos(np.clip(np.einsum("ij,ij->i", worth, nxt.directions)
                                  / np.maximum(size_w, 1e-300), -1.0, 1.0))
        room = np.pi / 2 - np.arcsin(problem.sphere_radius / problem.axis_norms)
        best = size_w * np.cos(np.minimum(np.maximum(angle - room, 0.0), np.pi))
        if np.any(slack & turned & nxt.from_previous & (best > 1.0 + gain)):
            return float("inf")
    return share


def _no_cones() -> InscribedCones:
    raise LookupError("no inscribed cones needed")


def least_squares_forces(problem: AllocationProblem) -> np.ndarray:
    """The minimum-norm forces ``(n, 3)`` of (10) on the ropes in service (``pinv``'s
    answer without its bounds): a start that ignores (12)-(13)."""
    cols = np.repeat(problem.mask, 3)
    out = np.zeros(3 * problem.n)
    if cols.any():
        out[cols] = np.linalg.lstsq(problem.equality_matrix[:, cols], problem.wrench,
                                    rcond=None)[0]
    return out.reshape(problem.n, 3)


def penalty_passes(problem: AllocationProblem, previous: np.ndarray | None,
                   cones: Callable[[], InscribedCones], settings: PenaltySettings,
                   solve: Callable[[ConeRows, float | None, str], PassAnswer],
                   prices: np.ndarray | None = None) -> PenaltyResult:
    """Run the passes from ``previous`` ``(n, 3)`` (or ``None``: a cold start along the
    inscribed axes) and the multipliers ``prices`` ``(6,)`` of (10) that came with it (or
    ``None``); ``solve(rows, penalty, what)`` solves one program (relaxed by slacks
    weighted ``penalty``, or without slacks when it is ``None``).

    Starts, in turn: the previous answer (if any), the inscribed axes, the least-squares
    forces of (10) (``least_squares_forces``). A start whose slacks stall (fall by less
    than ``STALL_DROP`` over ``STALL_PASSES`` passes) before any pass is slack-free gives
    way to the next, the penalty back at its first weight; the last start's slacks must
    stall at the cap for the penalty's certificate.
    """
    auto = settings.passes is None
    limit = settings.max_passes if auto else settings.passes
    scale = max(1.0, *map(abs, problem.force.tolist()))
    tolerance = SLACK_TOLERANCE * scale
    starts: list[tuple[str, np.ndarray | None, np.ndarray | None]] = []
    if previous is not None:
        starts.append(("the previous answer", previous, prices))
    starts.append(("the inscribed axes", None, None))
    starts.append(("the least-squares forces", None, None))
    start = 0
    name, previous, prices = starts[0]
    penalty = settings.penalty
    best: PassAnswer | None = None
    best_lin: Linearization | None = None
    iterations = 0
    history: list[float] = []
    sigma = float("nan")
    last = ""
    k = 0

    def result(answer: PassAnswer, note: str) -> PenaltyResult:
        out = answer.outcome
        if start:
            note += f" (from {starts[start][0]})"
        return record(PenaltyResult, outcome=_with(out, iterations, f"{out.message}; {note}"),
                      linearization=best_lin, passes=k, prices=answer.prices)

    # a warm start (the previous sample's answer) usually admits the new wrench: its first
    # pass tries without slacks and falls back to them
    relaxed = previous is None
    pushed: np.ndarray | None = None  # ropes the last pass's slacks pushed out of their cone
    for k in range(1, limit + 1):  # noqa: B007 - k is reported after the loop
        lin = linearization(problem, previous, cones, settings.slack_force, prices, pushed)
        rows = tangent_rows(problem, lin)
        what = f"penalty pass {k}" + ("" if auto else f"/{limit}")
        answer = solve(rows, penalty if relaxed else None, what)
        out = answer.outcome
        iterations += out.iterations
        if not relaxed and not out.status.found:
            answer = solve(rows, penalty, what)
            out = answer.outcome
            iterations += out.iterations
            relaxed = True
        if not out.status.found:
            if out.status is AllocationStatus.INFEASIBLE:
                # the slacks relax every cone: (10), (13) and the bounds alone are infeasible
                best_lin = None
                return result(answer, "no forces meet (10), (13) and the bounds, whatever "
                                      "(12)")
            if best is not None:
                return result(best, f"pass {k} stopped: {out.message}")
            best_lin = None
            return PenaltyResult(_with(out, iterations, out.message), None, k)
        slacks = answer.slacks  # None: a pass without slacks (none pushed out of its cone)
        sigma = 0.0 if slacks is None else float(slacks[problem.mask].max(initial=0.0))
        last = out.message
        if sigma <= tolerance:
            # its answer meets (10)-(13) and the bounds: the next tangent cones contain it,
            # so the next program is feasible without slacks
            relaxed = False
            cost = out.cost
            drop = (None if best is None
                    else (best.outcome.cost - cost) / max(abs(cost), 1e-12))
            if best is None or cost <= best.outcome.cost:
                best, best_lin = answer, lin
            if auto and ((drop is not None and drop <= settings.decrease)
                         or predicted_decrease(problem, lin, out.forces, settings.slack_force,
                                               answer.prices, settings.decrease)
                         <= settings.decrease):
                return result(best, f"converged after {k} passes")
        elif best is None:
            history.append(sigma)
            stalled = (len(history) > STALL_PASSES
                       and history[-1] > (1.0 - STALL_DROP) * history[-1 - STALL_PASSES])
            at_cap = penalty >= settings.cap
            if stalled and start + 1 < len(starts):
                start += 1
                name, previous, prices = starts[start]
                if name == "the least-squares forces":
                    previous = least_squares_forces(problem)
                penalty, relaxed, history, pushed = settings.penalty, True, [], None
                continue
            if stalled and at_cap:
                break
        previous = out.forces
        prices = answer.prices
        pushed = None if slacks is None else slacks > tolerance
        penalty = min(penalty * settings.growth, settings.cap)
    if best is not None:
        return result(best, "pass limit reached" if auto else f"{limit} passes")
    if penalty >= settings.cap and len(history) > STALL_PASSES:
        return PenaltyResult(Outcome(None, AllocationStatus.INFEASIBLE, iterations,
                                     f"penalty certificate: the cone slacks stay at "
                                     f"{sigma:.3g} N (tolerance {tolerance:.3g} N) after {k} "
                                     f"passes, the last at the penalty cap {settings.cap:g}, "
                                     f"from each start in turn ({len(starts)}): (12) cannot be "
                                     f"met with (10), (13) and the bounds (a local "
                                     f"certificate: (12) is non-convex); last: {last}"),
                             None, k)
    return PenaltyResult(Outcome(None, AllocationStatus.FAILED, iterations,
                                 f"the cone slacks are still {sigma:.3g} N after {k} passes "
                                 f"(penalty {penalty:g}, cap {settings.cap:g}); last: {last}"),
                         None, k)


def _with(out: Outcome, iterations: int, message: str) -> Outcome:
    return record(Outcome, forces=out.forces, status=out.status, iterations=iterations,
                  message=message, cost=out.cost)
