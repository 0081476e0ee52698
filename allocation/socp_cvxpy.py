"""``socp:backend=cvxpy``: the ``socp`` allocator as one ``CvxpyAllocator`` subclass.

The same program as ``allocation.socp_clarabel`` (its docstring lists the rows), written
against the base's Parameters (the matrix of (10) with inactive ropes' columns zeroed, the
wrench, the active mask for (13), the bound rows, the tie-break, all in units of the
sample's scale, ``socp_data.SampleData.scale``) and this subclass's own: each rope's cone
rows ``G_i F_i + h_i in SOC(3)`` (inscribed cone or linearisation data) and, for the
penalty passes, the slack weight. The base compiles one DPP Problem per ``n`` and
``variant`` (with or without slacks; ``builds`` counts them), sets the Parameters per
sample and solves with Clarabel (``warm_start=True``, presolve off: cvxpy updates
Clarabel's data in place). ``SOCPAllocator`` (the passes, the rate limits, the prioritised
wrench) drives it through ``_backend_solve``.
"""

from __future__ import annotations

from typing import Any

import cvxpy as cp
import numpy as np

from .cvxpy_allocator import CvxpyAllocator, Formulation, Parameters, ProgramAnswer
from .problem import AllocationProblem
from .socp import SOCPAllocator
from .socp_clarabel import RETRY_ON, RETRY_SETTINGS, BackendAnswer, answer, solver_settings
from .socp_data import ConeRows, SampleData, sample_data


class CvxpySOCPAllocator(SOCPAllocator, CvxpyAllocator):
    """``SOCPAllocator(backend="cvxpy")`` (``SOCPAllocator`` documents the options): the
    passes of ``SOCPAllocator`` over Problems written as a ``CvxpyAllocator``."""

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        options = solver_settings(self.config.tolerance, self.config.max_iterations)
        del options["verbose"]  # cvxpy sets it from its own argument
        self.solver_options = options

    def options(self) -> dict[str, Any]:
        return SOCPAllocator.options(self)

    def _make_backend(self) -> Any:
        return self

    def _reset(self) -> None:
        SOCPAllocator._reset(self)
        CvxpyAllocator._reset(self)

    def reset_backend(self) -> None:
        """Drop the compiled Problems too (the next sample compiles again)."""
        self._programs = {}
        self._last = None

    def scale(self, problem: AllocationProblem) -> float:
        """The largest force component asked, at least 1 N (``socp_data.sample_data``)."""
        return max(1.0, float(np.abs(problem.force).max()))

    def formulate(self, p: Parameters) -> Formulation:
        n = p.n
        slacks, carrier = p.variant if isinstance(p.variant, tuple) else (bool(p.variant), False)
        x = cp.Variable(3 * n, name="forces")
        t = cp.Variable(n, name="magnitudes")
        sigma = cp.Variable(n, name="slacks") if slacks else None
        penalty = cp.Parameter(nonneg=True, name="penalty") if slacks else None
        gains = [cp.Parameter((n, 3), name=f"cone_gain_{j}") for j in range(3)]
        offsets = cp.Parameter((3, n), name="cone_offset")
        forces = cp.reshape(x, (n, 3), order="C")
        s = [cp.sum(cp.multiply(g, forces), axis=1) + offsets[j] for j, g in enumerate(gains)]
        constraints = [
            p.equality @ x == p.wrench,  # (10)
            cp.multiply(p.active, forces[:, 2]) >= -p.inactive,  # (13)
            cp.multiply(p.bound_gain, t) <= p.bound_value,
        ]
        objective = cp.sum(t)  # (14)
        if slacks:
            s[0] = s[0] + sigma  # each rope's approximation relaxed by its slack
            constraints.append(sigma >= 0)
            objective = objective + penalty * cp.sum(sigma)
        constraints += [
            cp.SOC(t, forces, axis=1),  # |F_i| <= t_i, epigraph of (14)
            cp.SOC(s[0], cp.vstack([s[1], s[2]]), axis=0),  # inner approximation of (12)
        ]
        slope = lift = None
        if carrier:  # (slope (lift + F_iz), F_ix, F_iy) in SOC(3): the carrier cone
            slope = cp.Parameter(nonneg=True, name="carrier_slope")
            lift = cp.Parameter(nonneg=True, name="carrier_offset")  # slope * lift / scale
            constraints.append(cp.SOC(slope * forces[:, 2] + lift, forces[:, 0:2], axis=1))
        # plus the problem's tie-break w/2 sum |F_i|^2
        objective = objective + 0.5 * p.tie_break * cp.sum_squares(x)
        return Formulation(forces, objective, constraints,
                           {"gains": gains, "offsets": offsets, "penalty": penalty,
                            "carrier": (slope, lift),
                            "parts": [t, sigma, x] if slacks else [t, x]})

    def update(self, problem: AllocationProblem, formulation: Formulation,
               data: Any = None) -> None:
        own = formulation.parameters
        for j, g in enumerate(own["gains"]):
            g.value = data.rows.gains[:, j, :]
        own["offsets"].value = data.rows.offsets.T
        if own["penalty"] is not None:
            own["penalty"].value = data.penalty
        slope, lift = own["carrier"]
        if slope is not None:
            slope.value, lift.value = data.carrier[0], data.carrier[0] * data.carrier[1]

    def _backend_solve(self, problem: AllocationProblem, rows: ConeRows,
                       penalty: float | None) -> BackendAnswer:
        data = sample_data(problem, rows, penalty)
        slacks = penalty is not None
        first = self._attempt(problem, data, slacks, None)
        if first.status not in RETRY_ON:
            return first
        again = self._attempt(problem, data, slacks, RETRY_SETTINGS)
        return BackendAnswer(again.forces, again.status, first.iterations + again.iterations,
                             again.cost, retried_after=first.status, slacks=again.slacks,
                             prices=again.prices)

    def _attempt(self, problem: AllocationProblem, data: SampleData, slacks: bool,
                 extra: Any) -> BackendAnswer:
        variant = (slacks, data.carrier is not None) if data.carrier is not None else slacks
        got: ProgramAnswer = self.solve_program(problem, variant, data, extra)
        if got.error is not None:
            return BackendAnswer(None, f"NumericalError ({got.error})", 0, float("nan"))
        status = _native(got.status)
        parts = got.program.formulation.parameters["parts"]
        if any(v.value is None for v in parts):
            return BackendAnswer(None, status, got.iterations, float("nan"))
        x = np.concatenate([np.asarray(v.value, dtype=float) for v in parts])
        dual = got.program.problem.constraints[0].dual_value
        return answer(x, x.shape[0] - 3 * data.n, data.n, data.scale, data.penalty, status,
                      got.iterations, got.value / got.scale,
                      prices=None if dual is None else dual)


_CVXPY_TO_TEXT = {
    cp.OPTIMAL: "Solved",
    cp.OPTIMAL_INACCURATE: "AlmostSolved",
    cp.INFEASIBLE: "PrimalInfeasible",
    cp.INFEASIBLE_INACCURATE: "AlmostPrimalInfeasible",
    cp.UNBOUNDED: "DualInfeasible",
    cp.UNBOUNDED_INACCURATE: "AlmostDualInfeasible",
    cp.USER_LIMIT: "MaxIterations",
    cp.SOLVER_ERROR: "NumericalError",
}
"""cvxpy's status -> Clarabel's text, used only if Clarabel's own status is not reachable."""


def _native(status: str) -> str:
    """Clarabel's status text (``solver_status`` gives cvxpy's when it cannot read it)."""
    return _CVXPY_TO_TEXT.get(status, status)
