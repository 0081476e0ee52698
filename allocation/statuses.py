"""Solvers' own status codes read into ``AllocationStatus`` (one table per solver family).

Clarabel's table serves ``socp`` (both backends) and ``CvxpyAllocator`` when its solver is
Clarabel; cvxpy's statuses (every other solver behind cvxpy) are read in
``allocation.cvxpy_allocator``. Anything a table does not list is ``FAILED``.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from .result import AllocationStatus

CLARABEL_STATUS: Mapping[str, AllocationStatus] = MappingProxyType({
    "Solved": AllocationStatus.OPTIMAL,
    "AlmostSolved": AllocationStatus.INACCURATE,
    "PrimalInfeasible": AllocationStatus.INFEASIBLE,
    "AlmostPrimalInfeasible": AllocationStatus.INFEASIBLE,
    # rope forces make every objective of this kind bounded below: a dual-infeasibility
    # claim is a breakdown
    "DualInfeasible": AllocationStatus.FAILED,
    "AlmostDualInfeasible": AllocationStatus.FAILED,
    "MaxIterations": AllocationStatus.FAILED,
    "MaxTime": AllocationStatus.FAILED,
    "NumericalError": AllocationStatus.FAILED,
    "InsufficientProgress": AllocationStatus.FAILED,
    "CallbackTerminated": AllocationStatus.FAILED,
    "Unsolved": AllocationStatus.FAILED,
})
"""Clarabel's status text -> ``AllocationStatus``."""
