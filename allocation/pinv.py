"""``"pinv"``: the closed-form minimum-norm solution of (10) alone (what RotorTM does).

``F = A^+ w`` with ``A`` the ``(6, 3n)`` equality matrix of (10) restricted to the ropes in
service: the smallest ``sum |F_i|^2`` that produces the wrench, ignoring (11)-(13). Its
violations of the sphere (12) and upward (13) constraints are not hidden: they are in
``Allocation.violations``, and the message names them.

With ``max_force``, ropes whose minimum-norm force exceeds the bound are saturated at the
bound along their direction and the rest of the wrench is re-solved among the others
(the redistributed pseudo-inverse of control allocation); if every rope saturates and the
wrench is still not met, the status is ``infeasible``.
"""

from __future__ import annotations

import numpy as np

from .base import Allocator, Outcome
from .errors import AllocationError
from .problem import AllocationProblem
from .result import AllocationStatus


class PinvAllocator(Allocator):
    """Minimum-norm (pseudo-inverse) allocation; ``tolerance`` is the equality test (N, N m)."""

    name = "pinv"
    constraint_set = "equality"

    def __init__(self, tolerance: float = 1e-8):
        super().__init__()
        if not (tolerance > 0 and np.isfinite(tolerance)):
            raise AllocationError("tolerance", tolerance, "must be a finite number > 0")
        self.tolerance = float(tolerance)

    def _solve(self, problem: AllocationProblem) -> Outcome:
        mat = problem.equality_matrix
        cols = np.repeat(problem.mask, 3)
        free = problem.mask.copy()
        fixed = np.zeros((problem.n, 3))
        forces = np.zeros((problem.n, 3))
        rounds = 0
        while True:
            rounds += 1
            target = problem.wrench - mat @ fixed.ravel()
            cols = np.repeat(free, 3)
            sol = np.zeros(3 * problem.n)
            if cols.any():
                sol[cols] = np.linalg.lstsq(mat[:, cols], target, rcond=None)[0]
            forces = fixed + sol.reshape(problem.n, 3)
            mags = np.linalg.norm(forces, axis=1)
            over = free & (mags > problem.bounds * (1 + 1e-12))
            if not over.any():
                break
            fixed[over] = forces[over] * (problem.bounds[over] / mags[over])[:, None]
            free &= ~over
        residual = float(np.abs(problem.residual(forces)).max())
        scale = max(1.0, float(np.abs(problem.wrench).max()))
        if residual > self.tolerance * scale:
            return Outcome(forces, AllocationStatus.INFEASIBLE, rounds,
                           f"the ropes in service cannot produce the wrench within their bounds "
                           f"(residual {residual:.3g})", cost=float(np.sum(forces**2)))
        broken = []
        viol = problem.violations(forces)
        if viol.sphere > 0:
            broken.append(f"sphere (12) by {viol.sphere:.3g} N")
        if viol.upward > 0:
            broken.append(f"upward (13) by {viol.upward:.3g} N")
        message = "minimum-norm solution of (10); ignores (11)-(13)"
        if broken:
            message += ": violates " + ", ".join(broken)
        return Outcome(forces, AllocationStatus.OPTIMAL, rounds, message,
                       cost=float(np.sum(forces**2)))

    def options(self) -> dict[str, object]:
        return {}

    def _least_residual(self, problem: AllocationProblem, force: np.ndarray | None,
                        start: np.ndarray | None) -> Outcome:
        """Bounded least squares: ``min |A_r F - r|^2`` with ``|F_i| <= max_force_i``
        (``allocation.priority_clarabel``); (12)-(13) stay ignored, as in ``_solve``."""
        from .priority_clarabel import least_residual

        return least_residual(problem, force, cone_rows=None, upward=False, epigraph=False,
                              tolerance=min(self.tolerance, 1e-9))
