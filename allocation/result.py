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
    - ``FAILED``: the solver broke down or hit a limit without an answer;
    - ``DEGRADED``: the exact program has no solution, and the problem asked for a
      prioritised wrench (``AllocationProblem.priority``): the forces keep every hard
      constraint of the allocator and come as close to (10) as they can, force first, then
      torque (``Allocation.residual_force``, ``residual_torque``). Usable, not ``found``.
    - ``ILL_POSED``: the problem itself has no meaning at this rotation (a tie point inside
      the constraint sphere, ``AllocationProblem.defect``): nothing was solved.
    """

    OPTIMAL = "optimal"
    INACCURATE = "inaccurate"
    INFEASIBLE = "infeasible"
    FAILED = "failed"
    DEGRADED = "degraded"
    ILL_POSED = "ill-posed"

    @property
    def found(self) -> bool:
        """Whether the exact program was solved (``optimal`` or ``inaccurate``)."""
        return self is _OPTIMAL or self is _INACCURATE  # module names: no enum look-ups

    @property
    def usable(self) -> bool:
        """Whether the forces are this sample's own answer (``found`` or ``degraded``), so a
        loop should fly them rather than an older answer."""
        return self is _OPTIMAL or self is _INACCURATE or self is _DEGRADED


_OPTIMAL, _INACCURATE, _DEGRADED = (AllocationStatus.OPTIMAL, AllocationStatus.INACCURATE,
                                    AllocationStatus.DEGRADED)


@dataclass(frozen=True, eq=False)
class Allocation:
    """The answer to one ``AllocationProblem``.

    ``forces`` ``(n, 3)`` is always finite. When ``degraded`` they are this problem's closest
    wrench (``residual_force``, ``residual_torque``). When not ``usable`` they are the
    allocator's best fallback (its last good solution with out-of-service ropes zeroed, or
    zeros) so a loop may keep flying on it; ``violations`` then say how far it is from
    feasible.
    """

    forces: np.ndarray
    status: AllocationStatus
    objective: float
    """``sum_i |F_i|`` (14) of ``forces``, whatever the allocator's own cost."""
    cost: float
    """The allocator's own objective value (e.g. ``sum |F_i|^2`` for ``qp``); NaN if none."""
    solve_time: float
    """Wall seconds of the whole ``solve`` call, data building and this answer included."""
    iterations: int
    message: str
    allocator: str
    problem: AllocationProblem = field(repr=False)

    @property
    def found(self) -> bool:
        """Whether ``forces`` solve the allocator's program (``optimal`` or ``inaccurate``)."""
        return self.status.found

    @property
    def usable(self) -> bool:
        """Whether ``forces`` answer THIS problem (``found`` or ``degraded``); see
        ``AllocationStatus.usable``."""
        return self.status.usable

    @cached_property
    def residual(self) -> np.ndarray:
        """``(sum F_i - f, sum (R p_i) x F_i - tau)`` ``(6,)`` of ``forces`` (N, N m): what
        the ropes miss of the wrench asked (about zero unless ``degraded`` or not found)."""
        out = self.problem.residual(self.forces)
        out.setflags(write=False)
        return out

    @property
    def residual_force(self) -> np.ndarray:
        """The force part of ``residual`` ``(3,)``, N."""
        return self.residual[:3]

    @property
    def residual_torque(self) -> np.ndarray:
        """The torque part of ``residual`` ``(3,)``, N m (world frame)."""
        return self.residual[3:]

    @cached_property
    def violations(self) -> Violations:
        """Violations of the ORIGINAL constraints (10)-(13) and bounds; computed on demand."""
        return self.problem.violations(self.forces)


def allocation(forces: np.ndarray, status: AllocationStatus, objective: float, cost: float,
               solve_time: float, iterations: int, message: str, allocator: str,
               problem: AllocationProblem) -> Allocation:
    """``Allocation(...)`` with these fields, without the frozen dataclass's per-field
    ``object.__setattr__`` (``Allocator.solve`` builds one per sample)."""
    new = object.__new__(Allocation)
    new.__dict__.update(forces=forces, status=status, objective=objective, cost=cost,
                        solve_time=solve_time, iterations=iterations, message=message,
                        allocator=allocator, problem=problem)
    return new


def record(cls: type, **fields: object) -> object:
    """``cls(**fields)`` for a frozen dataclass without its ``__post_init__``, and without
    the per-field ``object.__setattr__`` of its ``__init__`` (the allocators' per-pass
    records are built several times a sample). A field not given keeps its default (the
    dataclass's class attribute); the caller passes every field that has none."""
    new = object.__new__(cls)
    new.__dict__.update(fields)
    return new
