"""``"socp"``: convex INNER approximations of (12), solved exactly as SOCPs by Clarabel.

    minimise   sum_i t_i                          (14), t_i >= |F_i| (second-order cone)
    such that  sum F_i = f, sum (R p_i) x F_i = tau           (10), world frame
               F_iz >= 0                                      (13)
               t_i <= max_force_i (when bounded); inactive ropes carry F_i = 0
               F_i in C_i, a convex set inside rope i's feasible set of (12)

``cone="inscribed"``: ``C_i`` is the largest circular cone inside the feasible set
(``allocation.cones.inscribed_cones``, shrunk by ``margin`` radians). ``cone="linearized"``:
``C_i`` is the convex-concave linearisation of (12) at the last answer ``F_p``, its tangent
cone (``allocation.socp_data``: the widest circular cone inside (12), along ``F_p``'s
direction perpendicular to ``a_i``), and the passes are the PENALTY convex-concave procedure
(``allocation.socp_penalty``): each cone relaxed by a penalised slack, re-linearised at each
answer until the objective stops falling (``passes="auto"``), so any start (warm, cold, or
one the inscribed cones cannot carry) reaches a local optimum of the exact program. Both are
inner approximations: their answers satisfy the ORIGINAL (12)-(13).

Backends (``allocation.socp_clarabel``, ``allocation.socp_cvxpy``) solve the same program;
``allocation.socp_data`` holds the per-rope cone rows they share.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from .base import Allocator, Outcome
from .cones import InscribedCones, inscribed_cones
from .errors import AllocationError
from .problem import AllocationProblem
from .rates import NO_RATES, rate_options
from .result import Allocation, AllocationStatus, record
from .socp_clarabel import BackendAnswer, ClarabelBackend
from .socp_data import ConeRows, Linearization, inscribed_problem_rows, sample_data
from .socp_penalty import PassAnswer, PenaltySettings, penalty_passes
from .socp_rates import lie_blocks, solve_with_rates
from .statuses import CLARABEL_STATUS

CONES = ("inscribed", "linearized")
BACKENDS = ("clarabel", "cvxpy")
AUTO = "auto"

STATUS_MAP = CLARABEL_STATUS
"""Clarabel's status text -> ``AllocationStatus`` (``allocation.statuses``)."""

USABLE_TOLERANCE = 1e-5
"""Relative accuracy at which a FAILED solver's last iterate is still accepted as
``inaccurate`` (equality, (13), bounds and its own cone, scaled by the wrench)."""

@dataclass(frozen=True)
class SOCPOptions:
    """The validated options of ``SOCPAllocator`` (its docstring describes them)."""

    cone: str = "inscribed"
    backend: str = "clarabel"
    margin: float = 0.0
    passes: int | str = AUTO
    tolerance: float = 1e-8
    max_iterations: int = 200
    slack_force: float = 1e-3
    max_passes: int = 50
    penalty: float = 10.0
    penalty_growth: float = 2.0
    penalty_cap: float = 1e4
    decrease: float = 2e-5

    def __post_init__(self) -> None:
        checked = {
            "cone": _choice("cone", self.cone, CONES),
            "backend": _choice("backend", self.backend, BACKENDS),
            "margin": _number("margin", self.margin, 0.0, np.pi / 4, upper_open=True),
            "passes": (AUTO if self.passes == AUTO and isinstance(self.passes, str)
                       else _integer("passes", self.passes, f"or {AUTO!r}")),
            "tolerance": _number("tolerance", self.tolerance, 0.0, 1e-3, lower_open=True),
            "max_iterations": _integer("max_iterations", self.max_iterations),
            "slack_force": _number("slack_force", self.slack_force, 0.0, np.inf,
                                   lower_open=True, upper_open=True),
            "max_passes": _integer("max_passes", self.max_passes),
            "penalty": _number("penalty", self.penalty, 0.0, np.inf, lower_open=True,
                               upper_open=True),
            "penalty_growth": _number("penalty_growth", self.penalty_growth, 1.0, np.inf,
                                      upper_open=True),
            "penalty_cap": _number("penalty_cap", self.penalty_cap, 0.0, np.inf,
                                   lower_open=True, upper_open=True),
            "decrease": _number("decrease", self.decrease, 0.0, 1.0, lower_open=True,
                                upper_open=True),
        }
        if checked["penalty_cap"] < checked["penalty"]:
            raise AllocationError("penalty_cap", self.penalty_cap,
                                  f"must be >= penalty ({checked['penalty']:g})")
        for key, value in checked.items():
            object.__setattr__(self, key, value)

    def penalty_settings(self) -> PenaltySettings:
        """The penalty passes' schedule and stopping rule."""
        return PenaltySettings(
            passes=None if self.passes == AUTO else int(self.passes),
            max_passes=self.max_passes, penalty=self.penalty, growth=self.penalty_growth,
            cap=self.penalty_cap, decrease=self.decrease, slack_force=self.slack_force)

    def defining(self) -> dict[str, Any]:
        """``cone`` and ``backend``, then each option that differs from its default and
        matters for this cone (the passes, penalty and ``slack_force`` only for
        ``linearized``; ``max_passes`` and ``decrease`` only with ``passes="auto"``)."""
        opts: dict[str, Any] = {"cone": self.cone, "backend": self.backend}
        relevant = ["margin", "tolerance", "max_iterations"]
        if self.cone == "linearized":
            relevant += ["passes", "slack_force", "penalty", "penalty_growth", "penalty_cap"]
            if self.passes == AUTO:
                relevant += ["max_passes", "decrease"]
        defaults = {f.name: f.default for f in fields(self)}
        for key in relevant:
            if getattr(self, key) != defaults[key]:
                opts[key] = getattr(self, key)
        return opts


class SOCPAllocator(Allocator):
    """Exact ``sum |F_i|`` over a convex inner approximation of (12), by Clarabel.

    Parameters
    ----------
    cone : "inscribed" | "linearized"
        The inner approximation (also the ``constraint_set``).
    backend : "clarabel" | "cvxpy"
        Clarabel's own API (set up once per size, data updated in place) or a DPP cvxpy
        Problem (built once per size) solved by Clarabel.
    margin : float
        Radians by which the inscribed cones are shrunk, in ``[0, pi/4)`` (``inscribed``;
        ``linearized`` uses the unshrunk axes only to start ropes that have no force yet).
    passes : "auto" or int
        Penalty convex-concave passes per call (``linearized``); each re-linearises at the
        last answer. ``"auto"`` (default): until the stopping rule
        (``allocation.socp_penalty``) holds, at most ``max_passes``; an integer ``>= 1``:
        exactly that many.
    tolerance : float
        Clarabel's feasibility and (absolute and relative) gap tolerances, in ``(0, 1e-3]``.
    max_iterations : int
        Clarabel's iteration limit, ``>= 1``.
    slack_force : float
        N, ``> 0``; a previous force weaker than this counts as slack (``linearized``): the
        rope's tangent cone is then taken along its inscribed cone's axis.
    max_passes : int
        ``>= 1``, the most passes ``passes="auto"`` makes.
    penalty, penalty_growth, penalty_cap : float
        The slack weight of the first pass (N of objective per N of slack, ``> 0``), its
        factor per pass (``>= 1``) and its cap (``>= penalty``).
    decrease : float
        ``passes="auto"`` stops at a slack-free pass whose relative objective decrease (or
        predicted decrease of one more pass) is at most this, in ``(0, 1)``.
    rate_weight, max_change, max_turn : float or None
        Rate-aware allocation against the previous answer (``allocation.rates``; off by
        default); solved as second-order cones by ``allocation.socp_rates`` (its passes
        carry no slacks).

    Raises
    ------
    AllocationError
        For an option outside the ranges above, naming it.
    """

    name = "socp"

    def __new__(cls, *args: Any, **kwargs: Any) -> SOCPAllocator:
        backend = kwargs.get("backend", args[1] if len(args) > 1 else "clarabel")
        if cls is SOCPAllocator and backend == "cvxpy":
            # the cvxpy backend is a CvxpyAllocator subclass (allocation.socp_cvxpy)
            from .socp_cvxpy import CvxpySOCPAllocator  # cvxpy is slow to import

            return CvxpySOCPAllocator.__new__(CvxpySOCPAllocator, *args, **kwargs)
        return super().__new__(cls)

    def __init__(self, cone: str = "inscribed", backend: str = "clarabel", margin: float = 0.0,
                 passes: int | str = AUTO, tolerance: float = 1e-8, max_iterations: int = 200,
                 slack_force: float = 1e-3, max_passes: int = 50, penalty: float = 10.0,
                 penalty_growth: float = 2.0, penalty_cap: float = 1e4,
                 decrease: float = 2e-5, rate_weight: float = 0.0,
                 max_change: float | None = None, max_turn: float | None = None):
        super().__init__()
        self.config = SOCPOptions(cone, backend, margin, passes, tolerance, max_iterations,
                                  slack_force, max_passes, penalty, penalty_growth,
                                  penalty_cap, decrease)
        self.rates = rate_options(rate_weight, max_change, max_turn)
        self._penalty = self.config.penalty_settings()
        self.constraint_set = self.config.cone
        self._backend = self._make_backend()
        self._linearization: Linearization | None = None
        self._prices: np.ndarray | None = None
        self._passes = 0
        self._label = super().label  # settings are frozen: compute the label once

    # -- options ---------------------------------------------------------------------------
    def options(self) -> dict[str, Any]:
        """The defining options (``SOCPOptions.defining``), then the rate options that are on."""
        return {**self.config.defining(), **self.rates.options()}

    @property
    def label(self) -> str:
        """``name`` plus ``options()``, e.g. ``socp:cone=linearized,backend=clarabel``."""
        return self._label

    @property
    def backend(self) -> Any:
        """The backend object: ``ClarabelBackend`` (``setups`` counts its solver builds), or
        for ``backend="cvxpy"`` the allocator itself, a ``CvxpyAllocator`` (``builds``
        counts its Problem compilations)."""
        return self._backend

    @property
    def last_linearization(self) -> Linearization | None:
        """Where (12) was linearised in the pass that produced the answer; ``None`` when
        there is none (``cone="inscribed"``, or no answer)."""
        return self._linearization

    @property
    def last_passes(self) -> int:
        """Convex programs solved in the last call (penalty passes for ``linearized``, a
        pass retried with slacks counting twice; 1 for ``inscribed``; 0 when the exact
        infeasibility test answered)."""
        return self._passes

    def warm_start(self, forces: np.ndarray) -> None:
        """Use ``forces`` ``(n, 3)`` as the previous solution: the next ``linearized`` call
        linearises (12) at them (feasible or not)."""
        arr = np.array(forces, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != 3 or not np.all(np.isfinite(arr)):
            raise AllocationError("forces", forces, "must be a finite (n, 3) array")
        arr.setflags(write=False)
        self._previous = arr
        self._prices = None

    def _make_backend(self) -> Any:
        return ClarabelBackend(self.config.tolerance, self.config.max_iterations)

    def _backend_solve(self, problem: AllocationProblem, rows: ConeRows,
                       penalty: float | None) -> BackendAnswer:
        """One program of ``problem`` with cone rows ``rows`` (relaxed by slacks weighted
        ``penalty`` unless ``None``) by the backend."""
        return self._backend.solve_problem(problem, rows, penalty)

    def _reset(self) -> None:
        """Forget the previous answer and its multipliers. The backend's solver workspaces
        are kept: they hold only the sparsity pattern of a size (rebuilt when it changes),
        and Clarabel starts every solve afresh, so the next answer is bit for bit the one a
        new allocator gives (``backend.reset()`` drops them too)."""
        self._linearization = None
        self._prices = None

    # -- solving ---------------------------------------------------------------------------
    def solve(self, problem: AllocationProblem) -> Allocation:
        """``Allocator.solve`` (which documents it); ``last_passes`` counts its programs."""
        self._passes = 0
        return super().solve(problem)

    def _solve(self, problem: AllocationProblem) -> Outcome:
        opts = self.config
        self._linearization = None
        self._passes = 1
        if opts.cone == "inscribed":
            rows = inscribed_problem_rows(problem, opts.margin)
            return self._outcome(problem, rows, "inscribed cone").outcome
        cones_cache: list[InscribedCones] = []

        def cones() -> InscribedCones:  # built only when some rope needs them
            if not cones_cache:
                cones_cache.append(inscribed_cones(problem, opts.margin))
            return cones_cache[0]

        self._passes = 0

        def solve(rows: ConeRows, penalty: float | None, what: str) -> PassAnswer:
            self._passes += 1
            return self._outcome(problem, rows, what, penalty)

        result = penalty_passes(problem, self._previous, cones, self._penalty, solve,
                                self._prices if self._previous is not None else None)
        self._linearization = result.linearization
        self._prices = result.prices if result.outcome.status.found else None
        return result.outcome

    def _least_residual(self, problem: AllocationProblem, force: np.ndarray | None,
                        start: np.ndarray | None) -> Outcome:
        """An epigraph cone on the residual (``allocation.socp_priority``)."""
        from .socp_priority import socp_least_residual

        return socp_least_residual(self, problem, force)

    def _outcome(self, problem: AllocationProblem, rows: ConeRows, what: str,
                 penalty: float | None = None) -> PassAnswer:
        """Solve once with cone rows ``rows`` (relaxed by slacks weighted ``penalty`` unless
        ``None``) and read the solver's status. With rate limits or a lie cone
        (``allocation.socp_rates``) the program has no slacks, and its infeasibility proves
        nothing about (12)."""
        answer: BackendAnswer
        rated = self.rates.applies(self._previous, problem.n)
        coned = problem.has_lie_cone
        if rated or coned:  # (the ropes' lie, when the problem has one, is in both programs)
            rates, previous = ((self.rates, self._previous) if rated
                               else (NO_RATES, np.zeros((problem.n, 3))))
            answer = solve_with_rates(sample_data(problem, rows), rates, previous,
                                      problem.mask, self.config.tolerance,
                                      self.config.max_iterations, lie_blocks(problem))
        else:
            answer = self._backend_solve(problem, rows, penalty)
        status = STATUS_MAP.get(answer.status.split(" ")[0], AllocationStatus.FAILED)
        text = (f"{what}, {self.config.backend}/Clarabel {answer.status} after "
                f"{answer.iterations} iterations")
        if (rated or coned) and penalty is not None and status is AllocationStatus.INFEASIBLE:
            status = AllocationStatus.FAILED  # the rate bounds or lie cone, not (10)-(13)
            text += " (rate-limited or in the lie cone, without slacks)"
        if answer.retried_after is not None:
            text += f" (retried with iterative refinement after {answer.retried_after})"
        forces = answer.forces
        if forces is not None and not problem.all_active:
            forces = np.where(problem.mask[:, None], forces, 0.0)
        if status is AllocationStatus.FAILED and forces is not None and np.all(
                np.isfinite(forces)) and _usable(problem, rows, forces, answer.slacks):
            status = AllocationStatus.INACCURATE
            text += f"; its last iterate meets the constraints to {USABLE_TOLERANCE:g}"
        if not status.found:
            forces = None
        outcome = record(Outcome, forces=forces, status=status, iterations=answer.iterations,
                         message=text, cost=answer.cost)
        return record(PassAnswer, outcome=outcome, slacks=answer.slacks, prices=answer.prices)


def _usable(problem: AllocationProblem, rows: ConeRows, forces: np.ndarray,
            slacks: np.ndarray | None) -> bool:
    """Whether ``forces`` meet (10), (13), the bounds and their own (relaxed) cone to
    ``USABLE_TOLERANCE`` relative to the wrench."""
    scale = USABLE_TOLERANCE * max(1.0, float(np.abs(problem.wrench).max()))
    viol = problem.violations(forces)
    own = rows.slack(forces)
    if slacks is not None:
        own = own + np.maximum(slacks, 0.0)
    own = own[problem.mask]
    return (viol.equality <= scale and viol.upward <= scale and viol.bound <= scale
            and (own.size == 0 or float(own.min()) >= -scale))


# -- option checks -------------------------------------------------------------------------
def _choice(field: str, value: object, allowed: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise AllocationError(field, value, f"must be one of {', '.join(allowed)}")
    return value


def _number(field: str, value: object, low: float, high: float, *, lower_open: bool = False,
            upper_open: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise AllocationError(field, value, "must be a number")
    number = float(value)
    below = number <= low if lower_open else number < low
    above = number >= high if upper_open else number > high
    if not np.isfinite(number) or below or above:
        left, right = "(" if lower_open else "[", ")" if upper_open else "]"
        raise AllocationError(field, value, f"must be a finite number in {left}{low:g}, "
                                            f"{high:g}{right}")
    return number


def _integer(field: str, value: object, alternative: str = "") -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise AllocationError(field, value, " ".join(filter(None, ["must be an integer >= 1",
                                                                    alternative])))
    return int(value)
