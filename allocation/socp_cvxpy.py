"""The ``socp`` allocator's "cvxpy" backend: one DPP-parametrised cvxpy Problem per size.

The same program as ``allocation.socp_clarabel`` (its docstring lists the rows), written
with cvxpy parameters for everything that changes between samples: the equality matrix of
(10) (tie-point arms, inactive ropes' columns zeroed), the wrench, the bound rows and each
rope's cone rows ``G_i F_i + h_i in SOC(3)`` (inscribed cone or linearisation data) and,
for the penalty passes, the slack weight. The Problem is built and checked to be DPP once
per ``n`` and kind (with or without slacks; ``builds`` counts it); a sample only
sets parameter values and calls ``solve`` with Clarabel, so cvxpy reuses its compiled
canonicalisation and (``warm_start=True``, presolve off) updates Clarabel's data in place.
"""

from __future__ import annotations

import warnings

import cvxpy as cp
import numpy as np

from .socp_clarabel import RETRY_ON, RETRY_SETTINGS, BackendAnswer, answer, solver_settings
from .socp_data import SampleData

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


class _Program:
    """The parametrised Problem for ``n`` ropes, with cone slacks or without."""

    def __init__(self, n: int, slacks: bool = False):
        self.n = n
        self.slacks = slacks
        self.x = cp.Variable(3 * n, name="forces")
        self.t = cp.Variable(n, name="magnitudes")
        self.sigma = cp.Variable(n, name="slacks") if slacks else None
        self.penalty = cp.Parameter(nonneg=True, name="penalty") if slacks else None
        self.equality = cp.Parameter((6, 3 * n), name="equality_matrix")
        self.wrench = cp.Parameter(6, name="wrench")
        self.columns = cp.Parameter(n, name="columns")
        self.upward_value = cp.Parameter(n, name="upward_value")
        self.bound_gain = cp.Parameter(n, name="bound_gain")
        self.bound_value = cp.Parameter(n, name="bound_value")
        self.gains = [cp.Parameter((n, 3), name=f"cone_gain_{j}") for j in range(3)]
        self.offsets = cp.Parameter((3, n), name="cone_offset")
        self.quadratic = cp.Parameter(nonneg=True, name="tie_break")
        forces = cp.reshape(self.x, (n, 3), order="C")
        s = [cp.sum(cp.multiply(g, forces), axis=1) + self.offsets[j]
             for j, g in enumerate(self.gains)]
        constraints = [
            self.equality @ self.x == self.wrench,  # (10)
            cp.multiply(self.columns, forces[:, 2]) >= -self.upward_value,  # (13)
            cp.multiply(self.bound_gain, self.t) <= self.bound_value,
        ]
        objective = cp.sum(self.t)  # (14)
        if slacks:
            s[0] = s[0] + self.sigma  # each rope's approximation relaxed by its slack
            constraints.append(self.sigma >= 0)
            objective = objective + self.penalty * cp.sum(self.sigma)
        constraints += [
            cp.SOC(self.t, forces, axis=1),  # |F_i| <= t_i, epigraph of (14)
            cp.SOC(s[0], cp.vstack([s[1], s[2]]), axis=0),  # inner approximation of (12)
        ]
        # plus the problem's tie-break w/2 sum |F_i|^2
        objective = objective + 0.5 * self.quadratic * cp.sum_squares(self.x)
        self.problem = cp.Problem(cp.Minimize(objective), constraints)
        if not self.problem.is_dpp():
            raise RuntimeError("the socp cvxpy program is not DPP")

    def set(self, data: SampleData) -> None:
        n = self.n
        col = data.columns
        x, y, z = (data.arms * col[:, None]).T
        mat = np.zeros((6, 3 * n))
        mat[0, 0::3] = col
        mat[1, 1::3] = col
        mat[2, 2::3] = col
        # rows of arm x F (tau_x, tau_y, tau_z) against (F_x, F_y, F_z)
        mat[3, 1::3], mat[3, 2::3] = -z, y
        mat[4, 0::3], mat[4, 2::3] = z, -x
        mat[5, 0::3], mat[5, 1::3] = -y, x
        self.equality.value = mat
        self.wrench.value = data.wrench
        self.columns.value = col
        self.upward_value.value = data.upward_value
        self.bound_gain.value = data.bound_gain
        self.bound_value.value = data.bound_value
        for j, g in enumerate(self.gains):
            g.value = data.rows.gains[:, j, :]
        self.offsets.value = data.rows.offsets.T
        self.quadratic.value = data.quadratic
        if self.penalty is not None:
            self.penalty.value = data.penalty


class CvxpyBackend:
    """cvxpy + Clarabel, the Problems (without slacks and with them) kept between samples of
    the same size."""

    name = "cvxpy"

    def __init__(self, tolerance: float, max_iterations: int):
        self.tolerance = tolerance
        self.max_iterations = max_iterations
        self.builds = 0
        self._programs: dict[bool, _Program] = {}
        self._program: _Program | None = None
        self._options = solver_settings(tolerance, max_iterations)
        del self._options["verbose"]  # cvxpy sets it from its own argument

    @property
    def problem(self) -> cp.Problem | None:
        """The parametrised cvxpy Problem used last, or ``None``."""
        return None if self._program is None else self._program.problem

    def reset(self) -> None:
        self._programs = {}
        self._program = None

    def solve(self, data: SampleData) -> BackendAnswer:
        n = data.n
        slacks = data.penalty is not None
        if any(prog.n != n for prog in self._programs.values()):
            self._programs = {}
        if slacks not in self._programs:
            self._programs[slacks] = _Program(n, slacks)
            self.builds += 1
        self._program = self._programs[slacks]
        prog = self._program
        prog.set(data)
        answer = self._attempt(data, self._options)
        if answer.status not in RETRY_ON:
            return answer
        again = self._attempt(data, {**self._options, **RETRY_SETTINGS})
        return BackendAnswer(again.forces, again.status, answer.iterations + again.iterations,
                             again.cost, retried_after=answer.status)

    def _attempt(self, data: SampleData, options: dict[str, object]) -> BackendAnswer:
        prog = self._program
        assert prog is not None
        try:
            with warnings.catch_warnings():
                # cvxpy warns on inaccurate answers; Clarabel's own status is read below
                warnings.simplefilter("ignore", UserWarning)
                prog.problem.solve(solver=cp.CLARABEL, warm_start=True, **options)
        except cp.error.SolverError as exc:
            return BackendAnswer(None, f"NumericalError ({exc})", 0, float("nan"))
        status = _clarabel_status(prog.problem)
        iterations = int(prog.problem.solver_stats.num_iters or 0)
        value = prog.problem.value
        value = float(value) if value is not None and np.isfinite(value) else float("nan")
        parts = [prog.t, prog.sigma, prog.x] if prog.slacks else [prog.t, prog.x]
        if any(v.value is None for v in parts):
            return BackendAnswer(None, status, iterations, float("nan"))
        x = np.concatenate([np.asarray(v.value, dtype=float) for v in parts])
        dual = prog.problem.constraints[0].dual_value
        return answer(x, x.shape[0] - 3 * data.n, data, status, iterations, value,
                      prices=None if dual is None else dual)


def _clarabel_status(problem: cp.Problem) -> str:
    """Clarabel's own status text, read from the solver cvxpy keeps (private, so guarded)."""
    solver = getattr(problem, "_solver_cache", {}).get(cp.CLARABEL)
    if solver is not None:
        try:
            return str(solver.get_info().status)
        except (AttributeError, RuntimeError):
            pass
    return _CVXPY_TO_TEXT.get(problem.status, "NumericalError")
