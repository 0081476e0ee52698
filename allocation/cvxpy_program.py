"""What a ``CvxpyAllocator`` builds and reads: the cvxpy ``Parameters`` it keeps up to date
(tie-point arms and the matrix of (10), the wrench, the sphere data of (12), the inscribed
cones, the bounds, the active mask, the previous forces, the tie-break), the subclass's
``Formulation``, the compiled ``Program`` and its ``ProgramAnswer``, the matrix of (10)
(``equality_matrix``) and the solver's status (``solver_status``, ``CVXPY_STATUS``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Any

import cvxpy as cp
import numpy as np

from .result import AllocationStatus

CVXPY_STATUS: Mapping[str, AllocationStatus] = MappingProxyType({
    cp.OPTIMAL: AllocationStatus.OPTIMAL,
    cp.OPTIMAL_INACCURATE: AllocationStatus.INACCURATE,
    cp.INFEASIBLE: AllocationStatus.INFEASIBLE,
    cp.INFEASIBLE_INACCURATE: AllocationStatus.INFEASIBLE,
    cp.UNBOUNDED: AllocationStatus.FAILED,
    cp.UNBOUNDED_INACCURATE: AllocationStatus.FAILED,
    cp.USER_LIMIT: AllocationStatus.FAILED,
    cp.SOLVER_ERROR: AllocationStatus.FAILED,
})
"""cvxpy's status -> ``AllocationStatus`` (solvers other than Clarabel); unlisted: ``FAILED``."""

SOLVER_ERROR = "solver_error"
"""The status text of a solve that raised (``cp.error.SolverError``)."""


@dataclass(frozen=True)
class Parameters:
    """The cvxpy Parameters a formulation is written against, for ``n`` ropes.

    Force-valued ones are in units of ``scale`` N (``CvxpyAllocator.scale``; 1 unless the
    subclass overrides it); ``forces`` below means the formulation's ``(n, 3)`` expression.

    - ``arms`` ``(n, 3)``: ``R p_i`` (m), the torque arms of (10);
    - ``equality`` ``(6, 3n)``: ``A`` of (10), columns of out-of-service ropes zeroed:
      ``equality @ cp.vec(forces, order="C") == wrench``;
    - ``wrench`` ``(6,)``: ``(f, tau)``;
    - ``axes`` ``(n, 3)``: unit ``a_i / |a_i|``; ``sphere_ratio`` ``(n,)`` ``>= 0``:
      ``r / |a_i|``. (12) reads ``sphere_ratio_i |F_i| <= |axes_i x F_i|`` (non-convex);
    - ``cone_axes`` ``(n, 3)``, ``cone_cos`` ``(n,)`` ``>= 0``: the largest circular cone
      inside (12)-(13), ``cone_cos_i |F_i| <= cone_axes_i . F_i``
      (``allocation.cones.inscribed_cones``);
    - ``bound_gain``, ``bound_value`` ``(n,)`` ``>= 0``: ``bound_gain_i |F_i| <=
      bound_value_i`` is the force bound (``1, max_force_i`` where bounded, ``0, 1``
      elsewhere and for ropes out of service);
    - ``active``, ``inactive`` ``(n,)`` ``>= 0``: 1 for ropes in service (resp. out of
      service), else 0; (13) reads ``active_i F_iz >= -inactive_i``;
    - ``previous`` ``(n, 3)``: the last answer found (the warm start), zeros when none;
      ``has_previous`` ``>= 0``: 1 when there is one, else 0 (``change`` uses both);
    - ``tie_break`` ``>= 0``: the problem's tie-break weight times ``scale`` (the term
      ``tie_break / 2 * cp.sum_squares(forces)`` is the problem's, in scaled units);
    - ``scale`` ``> 0``: N per unit of force;
    - ``carrier_on``, ``carrier_slope``, ``carrier_offset`` ``>= 0``: the problem's carrier
      cone (``AllocationProblem.carrier_tilt``): ``carrier_on |F_ih| <= carrier_slope F_iz +
      carrier_offset`` with ``1, tan(carrier_tilt), tan(carrier_tilt) carrier_lift / scale``,
      and ``0, 0, 0`` (vacuous) when the problem has none (``carrier_constraint``);
    - ``variant``: the key the subclass asked this Problem for (``None`` by default).
    """

    n: int
    arms: cp.Parameter
    equality: cp.Parameter
    wrench: cp.Parameter
    axes: cp.Parameter
    sphere_ratio: cp.Parameter
    cone_axes: cp.Parameter
    cone_cos: cp.Parameter
    bound_gain: cp.Parameter
    bound_value: cp.Parameter
    active: cp.Parameter
    inactive: cp.Parameter
    previous: cp.Parameter
    has_previous: cp.Parameter
    tie_break: cp.Parameter
    scale: cp.Parameter
    carrier_on: cp.Parameter
    carrier_slope: cp.Parameter
    carrier_offset: cp.Parameter
    variant: Any = None

    @classmethod
    def create(cls, n: int, variant: Any = None) -> Parameters:
        """Fresh Parameters for ``n`` ropes."""
        def par(name: str, shape: tuple[int, ...] = (), **sign: bool) -> cp.Parameter:
            return cp.Parameter(shape, name=name, **sign)

        return cls(
            n=n, arms=par("arms", (n, 3)), equality=par("equality_matrix", (6, 3 * n)),
            wrench=par("wrench", (6,)), axes=par("axes", (n, 3)),
            sphere_ratio=par("sphere_ratio", (n,), nonneg=True),
            cone_axes=par("cone_axes", (n, 3)), cone_cos=par("cone_cos", (n,), nonneg=True),
            bound_gain=par("bound_gain", (n,), nonneg=True),
            bound_value=par("bound_value", (n,), nonneg=True),
            active=par("active", (n,), nonneg=True), inactive=par("inactive", (n,), nonneg=True),
            previous=par("previous", (n, 3)), has_previous=par("has_previous", nonneg=True),
            tie_break=par("tie_break", nonneg=True), scale=par("scale", pos=True),
            carrier_on=par("carrier_on", nonneg=True),
            carrier_slope=par("carrier_slope", nonneg=True),
            carrier_offset=par("carrier_offset", nonneg=True),
            variant=variant)

    def named(self) -> dict[str, cp.Parameter]:
        """Every Parameter by its field name."""
        return {f.name: getattr(self, f.name) for f in fields(self)
                if isinstance(getattr(self, f.name), cp.Parameter)}

    def change(self, forces: cp.Expression) -> cp.Expression:
        """``forces - previous`` ``(n, 3)`` when there is a previous answer, else 0: the
        change from the last step, in a DPP form (``cp.sum_squares(p.change(F))`` is a
        penalty on it that is off on the first sample and after ``reset``)."""
        return cp.multiply(self.has_previous, forces) - self.previous

    # -- the usual constraints, written once ----------------------------------------------
    def equality_constraint(self, forces: cp.Expression) -> cp.Constraint:
        """(10): ``sum F_i = f``, ``sum (R p_i) x F_i = tau`` (ropes in service)."""
        return self.equality @ cp.vec(forces, order="C") == self.wrench

    def upward_constraint(self, forces: cp.Expression) -> cp.Constraint:
        """(13): ``F_iz >= 0`` for ropes in service."""
        return cp.multiply(self.active, forces[:, 2]) >= -self.inactive

    def bound_constraint(self, forces: cp.Expression) -> cp.Constraint:
        """``|F_i| <= max_force_i`` where bounded."""
        return cp.multiply(self.bound_gain, cp.norm(forces, 2, axis=1)) <= self.bound_value

    def inscribed_constraint(self, forces: cp.Expression) -> cp.Constraint:
        """Each force in its rope's inscribed cone, a convex inner approximation of (12)."""
        return (cp.multiply(self.cone_cos, cp.norm(forces, 2, axis=1))
                <= cp.sum(cp.multiply(self.cone_axes, forces), axis=1))

    def carrier_constraint(self, forces: cp.Expression) -> cp.Constraint:
        """The problem's carrier cone, ``|F_ih| <= tan(carrier_tilt) (carrier_lift + F_iz)``
        (each quad-rotor holds its force within ``carrier_tilt`` of upright); vacuous when
        the problem has none. A hard constraint of the problem: write it in every
        formulation (``inscribed_program`` does)."""
        return (cp.multiply(self.carrier_on, cp.norm(forces[:, 0:2], 2, axis=1))
                <= self.carrier_slope * forces[:, 2] + self.carrier_offset)

    def inscribed_program(self, forces: cp.Expression) -> list[cp.Constraint]:
        """(10), (13), the bounds, the inscribed cones and the carrier cone: the constraints
        of ``socp:cone=inscribed``, whose answers meet the original (12)-(13)."""
        return [self.equality_constraint(forces), self.upward_constraint(forces),
                self.bound_constraint(forces), self.inscribed_constraint(forces),
                self.carrier_constraint(forces)]


@dataclass(frozen=True)
class Formulation:
    """What ``CvxpyAllocator.formulate`` returns.

    - ``forces``: a cvxpy expression ``(n, 3)``, the rope forces (in units of ``scale``);
    - ``objective``: a scalar expression to minimise (or a ``cp.Minimize``);
    - ``constraints``: cvxpy constraints;
    - ``parameters``: the subclass's own Parameters (set in ``CvxpyAllocator.update``) and
      anything else it wants back after a solve, by name.
    """

    forces: cp.Expression
    objective: Any
    constraints: Sequence[cp.Constraint] = ()
    parameters: Mapping[str, Any] = field(default_factory=dict)


@dataclass
class Program:
    """One compiled Problem: its Parameters, the subclass's Formulation, which Parameters it
    uses, and whether its solver state was dropped (``reset``)."""

    parameters: Parameters
    formulation: Formulation
    problem: cp.Problem
    used: frozenset[str]
    fresh: bool = True


@dataclass(frozen=True)
class ProgramAnswer:
    """One solve of a ``Program``.

    ``forces`` ``(n, 3)`` N (out-of-service ropes not yet zeroed) or ``None``; ``status``:
    the solver's own text (Clarabel's) or cvxpy's status; ``value``: the Problem's value
    times ``scale`` (NaN if none); ``solve_time``: seconds inside ``Problem.solve``.
    """

    forces: np.ndarray | None
    status: str
    iterations: int
    value: float
    solve_time: float
    program: Program
    scale: float
    error: str | None = None


def equality_matrix(arms: np.ndarray, columns: np.ndarray) -> np.ndarray:
    """``A`` ``(6, 3n)`` of (10) for ``arms`` ``(n, 3)``, each rope's columns times
    ``columns`` ``(n,)`` (1 in service, 0 out): ``A @ forces.ravel() = (f, tau)``."""
    n = arms.shape[0]
    x, y, z = (arms * columns[:, None]).T
    mat = np.zeros((6, 3 * n))
    mat[0, 0::3] = columns
    mat[1, 1::3] = columns
    mat[2, 2::3] = columns
    # rows of arm x F (tau_x, tau_y, tau_z) against (F_x, F_y, F_z)
    mat[3, 1::3], mat[3, 2::3] = -z, y
    mat[4, 0::3], mat[4, 2::3] = z, -x
    mat[5, 0::3], mat[5, 1::3] = -y, x
    return mat


def solver_status(problem: cp.Problem, solver: str) -> str:
    """The solver's own status text when it is Clarabel (read from the solver cvxpy keeps;
    private, so guarded), else cvxpy's status."""
    if solver == cp.CLARABEL:
        cached = getattr(problem, "_solver_cache", {}).get(cp.CLARABEL)
        if cached is not None:
            try:
                return str(cached.get_info().status)
            except (AttributeError, RuntimeError):
                pass
    return str(problem.status)


__all__ = ["CVXPY_STATUS", "SOLVER_ERROR", "Formulation", "Parameters", "Program",
           "ProgramAnswer", "equality_matrix", "solver_status"]
