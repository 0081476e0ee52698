"""allocation: the rope-force allocation problem (10)-(15) and the allocators that solve it.

    from allocation import AllocationProblem, make_allocator
    problem = AllocationProblem(tie_points, rotation, force, torque, sphere_height=4,
                                sphere_radius=3.5)
    result = make_allocator("socp", backend="clarabel").solve(problem)
    result.forces, result.status, result.solve_time, result.violations

A wrench the ropes cannot meet: ``AllocationProblem(..., priority="force-first")`` gives the
closest one, force first, then torque, status ``degraded`` (``allocation.priority``;
``result.residual_force``, ``result.residual_torque``, ``result.usable``). Rate-aware
allocation: ``make_allocator("sqp", rate_weight=..., max_change=..., max_turn=...)`` (also
``socp`` and ``qp``; ``allocation.rates``).

Depends on numpy and its solvers only (cvxpy, clarabel, osqp, qpsolvers, scipy).
"""

from .base import Allocator, Outcome, available_allocators, make_allocator, parse_spec
from .cones import InscribedCones, inscribed_cones
from .errors import AllocationError
from .priority_settings import PRIORITIES
from .problem import AllocationProblem, Violations
from .rates import RateLimits
from .result import Allocation, AllocationStatus

__all__ = [
    "Allocation",
    "AllocationError",
    "AllocationProblem",
    "AllocationStatus",
    "Allocator",
    "InscribedCones",
    "Outcome",
    "PRIORITIES",
    "RateLimits",
    "Violations",
    "available_allocators",
    "inscribed_cones",
    "make_allocator",
    "parse_spec",
]
