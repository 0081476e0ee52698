"""What an allocator returns: ``Allocation``, and its ``AllocationStatus``."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from functools import cached_property

import numpy as np

from .problem import AllocationProblem, Violations


class AllocationStatus(StrEnum):
    """The outcome of one ``solve`` call, read from the solver's own status code.

    - ``OPTIMAL``: the solver reports convergence to its tolerances;
    - ``INACCURATE``: a solution was found, but only to reduced accuracy (or it breaks a
      bound the allocator cannot enforce exactly); the forces are usable;
    - ``INFEASIBLE``: no forces satisfy the allocator's constraint set (proved by the
      solver's certificate or by ``AllocationProblem.infeasibility_certificate``);
    - ``FAILED``: the solver broke down or hit a limit without an answer.
    """

    OPTIMAL = "optimal"
    INACCURATE = "inaccurate"
    INFEASIBLE = "infeasible"
    FAILED = "failed"

    @property
    def found(self) -> bool:
        return self in (AllocationStatus.OPTIMAL, AllocationStatus.INACCURATE)


@dataclass(frozen=True, eq=False)
class Allocation:
    """The answer to one ``AllocationProblem``.

    ``forces`` ``(n, 3)`` is always finite. When ``found`` is false it holds the allocator's
    best fallback (its last good solution with out-of-service ropes zeroed, or zeros) so a
    loop may keep flying on it; ``violations`` then say how far it is from feasible.
    """

    forces: np.ndarray
    status: AllocationStatus
    objective: float
    """``sum_i |F_i|`` (14) of ``forces``, whatever the allocator's own cost."""
    cost: float
    """The allocator's own objective value (e.g. ``sum |F_i|^2`` for ``qp``); NaN if none."""
    solve_time: float
    """Wall seconds of the whole ``solve`` call, data building included."""
    iterations: int
    message: str
    allocator: str
    problem: AllocationProblem = field(repr=False)

    @property
    def found(self) -> bool:
        """Whether ``forces`` solve the allocator's program (``optimal`` or ``inaccurate``)."""
        return self.status.found

    @cached_property
    def violations(self) -> Violations:
        """Violations of the ORIGINAL constraints (10)-(13) and bounds; computed on demand."""
        return self.problem.violations(self.forces)
