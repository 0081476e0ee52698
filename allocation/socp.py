"""``"socp"``: convex INNER approximations of (12), solved exactly as SOCPs by Clarabel.

    minimise   sum_i t_i                          (14), t_i >= |F_i| (second-order cone)
    such that  sum F_i = f, sum (R p_i) x F_i = tau           (10), world frame
               F_iz >= 0                                      (13)
               t_i <= max_force_i (when bounded); inactive ropes carry F_i = 0
               F_i in C_i, a convex set inside rope i's feasible set of (12)

``cone="inscribed"``: ``C_i`` is the largest circular cone inside the feasible set
(``allocation.cones.inscribed_cones``, shrunk by ``margin`` radians). ``cone="linearized"``:
``C_i`` is the convex-concave linearisation of (12) around the previous solution ``F_p``
(NOTES section 3), ``(a.F)^2 <= c (2 F_p.F - |F_p|^2)``, which lies inside (12) and contains
``F_p``; ``passes`` re-linearisations per call walk towards a local optimum of the exact
program. Both are inner approximations: their answers satisfy the ORIGINAL (12)-(13).

Backends (``allocation.socp_clarabel``, ``allocation.socp_cvxpy``) solve the same program;
``allocation.socp_data`` holds the per-rope cone rows they share.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from types import MappingProxyType
from typing import Any

import numpy as np

from .base import Allocator, Outcome
from .cones import InscribedCones, inscribed_cones
from .errors import AllocationError
from .problem import AllocationProblem
from .rates import rate_options
from .result import AllocationStatus
from .socp_clarabel import BackendAnswer, ClarabelBackend
from .socp_data import (
    ConeRows,
    Linearization,
    inscribed_rows,
    linearization,
    linearized_rows,
    sample_data,
)
from .socp_rates import solve_with_rates

CONES = ("inscribed", "linearized")
BACKENDS = ("clarabel", "cvxpy")
SAFEGUARDS = ("cone", "point")

STATUS_MAP: Mapping[str, AllocationStatus] = MappingProxyType({
    "Solved": AllocationStatus.OPTIMAL,
    "AlmostSolved": AllocationStatus.INACCURATE,
    "PrimalInfeasible": AllocationStatus.INFEASIBLE,
    "AlmostPrimalInfeasible": AllocationStatus.INFEASIBLE,
    # the objective is bounded below by 0: a dual-infeasibility claim is a breakdown
    "DualInfeasible": AllocationStatus.FAILED,
    "AlmostDualInfeasible": AllocationStatus.FAILED,
    "MaxIterations": AllocationStatus.FAILED,
    "MaxTime": AllocationStatus.FAILED,
    "NumericalError": AllocationStatus.FAILED,
    "InsufficientProgress": AllocationStatus.FAILED,
    "CallbackTerminated": AllocationStatus.FAILED,
    "Unsolved": AllocationStatus.FAILED,
})
"""Clarabel's status text -> ``AllocationStatus``; anything unlisted is ``FAILED``."""

USABLE_TOLERANCE = 1e-5
"""Relative accuracy at which a FAILED solver's last iterate is still accepted as
``inaccurate`` (equality, (13), bounds and its own cone, scaled by the wrench)."""

@dataclass(frozen=True)
class SOCPOptions:
    """The validated options of ``SOCPAllocator`` (its docstring describes them)."""

    cone: str = "inscribed"
    backend: str = "clarabel"
    margin: float = 0.0
    passes: int = 1
    tolerance: float = 1e-8
    max_iterations: int = 200
    slack_force: float = 1e-3
    safeguard: str = "cone"

    def __post_init__(self) -> None:
        checked = {
            "cone": _choice("cone", self.cone, CONES),
            "backend": _choice("backend", self.backend, BACKENDS),
            "margin": _number("margin", self.margin, 0.0, np.pi / 4, upper_open=True),
            "passes": _integer("passes", self.passes),
            "tolerance": _number("tolerance", self.tolerance, 0.0, 1e-3, lower_open=True),
            "max_iterations": _integer("max_iterations", self.max_iterations),
            "slack_force": _number("slack_force", self.slack_force, 0.0, np.inf,
                                   lower_open=True, upper_open=True),
            "safeguard": _choice("safeguard", self.safeguard, SAFEGUARDS),
        }
        for key, value in checked.items():
            object.__setattr__(self, key, value)

    def defining(self) -> dict[str, Any]:
        """``cone`` and ``backend``, then each option that differs from its default and
        matters for this cone (``passes``, ``slack_force``, ``safeguard`` only for
        ``linearized``)."""
        opts: dict[str, Any] = {"cone": self.cone, "backend": self.backend}
        relevant = ["margin", "tolerance", "max_iterations"]
        if self.cone == "linearized":
            relevant += ["passes", "slack_force", "safeguard"]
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
        Radians by which the inscribed cones are shrunk, in ``[0, pi/4)``.
    passes : int
        Convex-concave passes per call (``linearized``), ``>= 1``; each re-linearises at the
        last answer.
    tolerance : float
        Clarabel's feasibility and (absolute and relative) gap tolerances, in ``(0, 1e-3]``.
    max_iterations : int
        Clarabel's iteration limit, ``>= 1``.
    slack_force : float
        N, ``> 0``; a previous force weaker than this counts as slack (``linearized``), and
        ``safeguard="point"`` linearises at this force along the inscribed axis.
    safeguard : "cone" | "point"
        What a rope whose previous force was slack, missing or infeasible gets
        (``linearized``): its inscribed cone (default; contains ``F = 0``, so a cold start
        solves the inscribed program) or the linearisation at ``slack_force`` along the
        inscribed axis (``cones.linearization_point``; that set excludes ``F = 0`` and
        confines the rope to a thin slab, so a cold start can cost far more than the
        inscribed answer).
    rate_weight, max_change, max_turn : float or None
        Rate-aware allocation against the previous answer (``allocation.rates``; off by
        default); solved as second-order cones by ``allocation.socp_rates``.
    """

    name = "socp"

    def __init__(self, cone: str = "inscribed", backend: str = "clarabel", margin: float = 0.0,
                 passes: int = 1, tolerance: float = 1e-8, max_iterations: int = 200,
                 slack_force: float = 1e-3, safeguard: str = "cone", rate_weight: float = 0.0,
                 max_change: float | None = None, max_turn: float | None = None):
        super().__init__()
        self.config = SOCPOptions(cone, backend, margin, passes, tolerance, max_iterations,
                                    slack_force, safeguard)
        self.rates = rate_options(rate_weight, max_change, max_turn)
        self.constraint_set = self.config.cone
        self._backend = self._make_backend()
        self._linearization: Linearization | None = None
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
        """The backend object: ``ClarabelBackend`` (``setups`` counts its solver builds) or
        ``CvxpyBackend`` (``builds`` counts its Problem compilations)."""
        return self._backend

    @property
    def last_linearization(self) -> Linearization | None:
        """Where (12) was linearised in the last pass that produced the answer; ``None`` when
        the answer came from the inscribed cone (``cone="inscribed"`` or the fallback)."""
        return self._linearization

    def warm_start(self, forces: np.ndarray) -> None:
        """Use ``forces`` ``(n, 3)`` as the previous solution: the next ``linearized`` call
        linearises (12) around them (after ``socp_data.repair_points``)."""
        arr = np.array(forces, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != 3 or not np.all(np.isfinite(arr)):
            raise AllocationError("forces", forces, "must be a finite (n, 3) array")
        arr.setflags(write=False)
        self._previous = arr

    def _make_backend(self) -> Any:
        opts = self.config
        if opts.backend == "clarabel":
            return ClarabelBackend(opts.tolerance, opts.max_iterations)
        from .socp_cvxpy import CvxpyBackend  # cvxpy is slow to import

        return CvxpyBackend(opts.tolerance, opts.max_iterations)

    def _reset(self) -> None:
        self._backend.reset()
        self._linearization = None

    # -- solving ---------------------------------------------------------------------------
    def _solve(self, problem: AllocationProblem) -> Outcome:
        opts = self.config
        self._linearization = None
        cache: list[ConeRows] = []
        cones_cache: list[InscribedCones] = []

        def cones() -> InscribedCones:
            if not cones_cache:
                cones_cache.append(inscribed_cones(problem, opts.margin))
            return cones_cache[0]

        def inscribed() -> ConeRows:  # built only when some rope needs it
            if not cache:
                cache.append(inscribed_rows(cones()))
            return cache[0]

        if opts.cone == "inscribed":
            return self._outcome(problem, inscribed(), "inscribed cone")

        previous = self._previous
        best: Outcome | None = None
        iterations = 0
        for k in range(opts.passes):
            lin = linearization(problem, previous, cones, opts.slack_force, opts.safeguard)
            needs_cone = bool(np.any(problem.mask & ~lin.linearized))
            rows = linearized_rows(problem, lin, inscribed() if needs_cone else None)
            out = self._outcome(problem, rows, f"linearized pass {k + 1}/{opts.passes}")
            iterations += out.iterations
            if not out.status.found:
                if best is not None:  # keep the last good pass
                    return _with(best, iterations,
                                 f"{best.message}; pass {k + 1} stopped: {out.message}")
                fallback = self._outcome(problem, inscribed(), "inscribed cone")
                return _with(fallback, iterations + fallback.iterations,
                             f"linearized program not solved ({out.message}); fell back to "
                             f"the inscribed cone: {fallback.message}")
            best = out
            self._linearization = lin
            previous = out.forces
        assert best is not None
        return _with(best, iterations, best.message)

    def _least_residual(self, problem: AllocationProblem, force: np.ndarray | None,
                        start: np.ndarray | None) -> Outcome:
        """An epigraph cone on the residual (``allocation.socp_priority``)."""
        from .socp_priority import socp_least_residual

        return socp_least_residual(self, problem, force)

    def _outcome(self, problem: AllocationProblem, rows: ConeRows, what: str) -> Outcome:
        """Solve once with cone rows ``rows`` and read the solver's status."""
        data = sample_data(problem, rows)
        answer: BackendAnswer
        if self.rates.applies(self._previous, problem.n):
            answer = solve_with_rates(data, self.rates, self._previous, problem.mask,
                                      self.config.tolerance, self.config.max_iterations)
        else:
            answer = self._backend.solve(data)
        status = STATUS_MAP.get(answer.status.split(" ")[0], AllocationStatus.FAILED)
        text = (f"{what}, {self.config.backend}/Clarabel {answer.status} after "
                f"{answer.iterations} iterations")
        if answer.retried_after is not None:
            text += f" (retried with iterative refinement after {answer.retried_after})"
        forces = answer.forces
        if forces is not None and not problem.mask.all():
            forces = np.where(problem.mask[:, None], forces, 0.0)
        if status is AllocationStatus.FAILED and forces is not None and np.all(
                np.isfinite(forces)) and _usable(problem, rows, forces):
            status = AllocationStatus.INACCURATE
            text += f"; its last iterate meets the constraints to {USABLE_TOLERANCE:g}"
        if not status.found:
            forces = None
        return Outcome(forces, status, answer.iterations, text, cost=answer.cost)


def _with(out: Outcome, iterations: int, message: str) -> Outcome:
    return Outcome(out.forces, out.status, iterations, message, out.cost)


def _usable(problem: AllocationProblem, rows: ConeRows, forces: np.ndarray) -> bool:
    """Whether ``forces`` meet (10), (13), the bounds and their own cone to
    ``USABLE_TOLERANCE`` relative to the wrench."""
    scale = USABLE_TOLERANCE * max(1.0, float(np.abs(problem.wrench).max()))
    viol = problem.violations(forces)
    own = rows.slack(forces)[problem.mask]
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


def _integer(field: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise AllocationError(field, value, "must be an integer >= 1")
    return int(value)
