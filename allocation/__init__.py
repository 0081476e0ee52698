"""allocation: the rope-force allocation problem (10)-(15) and the allocators that solve it.

    from allocation import AllocationProblem, make_allocator
    problem = AllocationProblem(tie_points, rotation, force, torque, sphere_height=4,
                                sphere_radius=3.5)
    result = make_allocator("socp", backend="clarabel").solve(problem)
    result.forces, result.status, result.solve_time, result.violations

Depends on numpy and its solvers only (cvxpy, clarabel, osqp, qpsolvers, scipy).
"""

from .base import Allocator, Outcome, available_allocators, make_allocator, parse_spec
from .cones import InscribedCones, inscribed_cones
from .errors import AllocationError
from .problem import AllocationProblem, Violations
from .result import Allocation, AllocationStatus

__all__ = [
    "Allocation",
    "AllocationError",
    "AllocationProblem",
    "AllocationStatus",
    "Allocator",
    "InscribedCones",
    "Outcome",
    "Violations",
    "available_allocators",
    "inscribed_cones",
    "make_allocator",
    "parse_spec",
]
