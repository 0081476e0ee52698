"""A prioritised wrench: the closest answer when (10) cannot hold exactly.

With ``AllocationProblem.priority = "force-first"``, an allocator whose exact program has no
solution (``infeasible``, or ``failed``) answers the lexicographic program

    stage 1:  f* = argmin |sum_i F_i - f|                      over the HARD set H
    stage 2:  t* = argmin |sum_i (R p_i) x F_i - tau|          over H with sum_i F_i = f*
    stage 3:  the allocator's own program (10)-(15) for the wrench (f*, t*)

where ``H`` is everything that is a hard constraint of that allocator today: (12) or its
inner approximation (inscribed, linearised or polyhedral cone), (13), the force bound and the
``active`` mask. Force comes before torque because the load must first be held up; its
attitude may hang. For a convex ``H`` the achievable forces (and, given ``f*``, torques) form
a convex set, so ``f*`` and ``t*`` are unique and stage 3 is the allocator's ordinary cost
(``sum |F_i|``, ``sum w |F_i|^2``) at the closest wrench: the degraded answer joins the exact
one continuously at the edge of feasibility. ``sqp``'s ``H`` is non-convex, so its stages are
local (from a feasible cold start and from the warm start, the better kept).

Each allocator implements stages 1-2 its own way (``Allocator._least_residual``): a residual
phase of SLSQP in ``sqp`` (``allocation.sqp_priority``), an epigraph cone ``|r| <= s`` in
``socp`` and bounded least squares in ``pinv`` (``allocation.priority_clarabel``), a
quadratic residual in ``qp`` with its own solver (``allocation.qp_priority``). When stage 3
cannot be solved (the wrench sits on the edge of the achievable set, where an interior-point
solver may stall) the stage-2 forces are the answer.

The answer's status is ``degraded`` and ``Allocation.residual_force`` / ``residual_torque``
say what is missed. When the exact program is feasible nothing here runs: the answer is the
exact one, whatever ``priority`` says.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from .base import Outcome
from .problem import AllocationProblem
from .result import AllocationStatus

if TYPE_CHECKING:
    from .base import Allocator

RESIDUAL_TOLERANCE = 1e-6
"""Relative to ``max(1, |wrench|_inf)``: a force residual below it counts as zero (the force
target of stage 2 is then ``f`` itself); a residual wrench below it is no degradation at all
(the answer is then ``inaccurate``: the exact program's own report was too pessimistic)."""


SNAP_TOLERANCE = 1e-3
"""Relative to ``max(1, |wrench|_inf)``: a force phase that ends this close to ``f`` is
followed by a torque phase that asks for ``sum F_i = f`` exactly (falling back to the force
reached when that phase cannot meet it)."""


CHECK_TOLERANCE = 1e-3
"""Relative to ``max(1, |wrench|_inf)``: how far a phase's forces may break the bound, the
mask or (12)-(13) (the ``inaccurate`` tolerance of ``sqp``) before they are rejected."""


def retarget(problem: AllocationProblem, force: np.ndarray,
             torque: np.ndarray) -> AllocationProblem:
    """``problem`` with the wrench ``(force, torque)`` (each ``(3,)``) and ``priority`` exact."""
    return replace(problem, force=np.asarray(force, dtype=float),
                   torque=np.asarray(torque, dtype=float), priority="exact")


def prioritised(allocator: Allocator, problem: AllocationProblem, exact: Outcome) -> Outcome:
    """Stages 1-3 of the module docstring for ``allocator`` on ``problem``, whose exact program
    ended in ``exact``. Returns an ``Outcome`` with forces (status ``degraded``, or
    ``inaccurate`` if (10) holds after all) or, when the force phase failed, without."""
    scale = max(1.0, float(np.abs(problem.wrench).max()))
    tol = RESIDUAL_TOLERANCE * scale
    iterations = exact.iterations
    first = _checked(allocator, problem, allocator._least_residual(problem, None, None))
    iterations += first.iterations
    if first.forces is None:
        return Outcome(None, AllocationStatus.FAILED, iterations, f"force phase: {first.message}")
    achieved = np.asarray(first.forces).sum(axis=0)
    force_miss = float(np.linalg.norm(achieved - problem.force))
    notes = [f"force phase: {first.message}"]
    target_force = achieved
    second = Outcome(None, AllocationStatus.FAILED, 0, "not run")
    if force_miss <= SNAP_TOLERANCE * scale:
        # the force looks achievable: ask for exactly f (a local or loose phase ends near it)
        second = _checked(allocator, problem, allocator._least_residual(
            problem, problem.force.copy(), np.asarray(first.forces)))
        iterations += second.iterations
        if second.forces is not None and np.linalg.norm(
                np.asarray(second.forces).sum(axis=0) - problem.force) <= tol:
            target_force = problem.force.copy()
        else:
            notes.append(f"torque phase at f: {second.message}; retried at the force reached")
            second = Outcome(None, AllocationStatus.FAILED, 0, "not run")
    if second.forces is None:
        second = _checked(allocator, problem, allocator._least_residual(
            problem, target_force, np.asarray(first.forces)))
        iterations += second.iterations
    if second.forces is not None and np.linalg.norm(
            np.asarray(second.forces).sum(axis=0) - problem.force) > force_miss + tol:
        notes.append("torque phase gave up force: not used")
        second = Outcome(None, AllocationStatus.FAILED, 0, "gave up force")
    if second.forces is None:
        candidate = np.asarray(first.forces)
        notes.append(f"torque phase failed ({second.message}): force phase forces")
    else:
        candidate = np.asarray(second.forces)
        notes.append(f"torque phase: {second.message}")
    miss = problem.residual(candidate)
    answer, cost = candidate, float("nan")
    # stage 3: the allocator's own program at the closest wrench
    polish_problem = retarget(problem, target_force, miss[3:] + problem.torque)
    try:
        polish = allocator._solve(polish_problem)
    except (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError) as exc:
        polish = Outcome(None, AllocationStatus.FAILED, 0, f"{type(exc).__name__}: {exc}")
    iterations += polish.iterations
    polish = _checked(allocator, problem, polish)
    if polish.status.found and polish.forces is not None:
        polished = problem.residual(np.asarray(polish.forces))
        if (np.linalg.norm(polished[:3]) <= np.linalg.norm(miss[:3]) + tol
                and np.linalg.norm(polished[3:]) <= np.linalg.norm(miss[3:]) + tol):
            answer, miss, cost = np.asarray(polish.forces), polished, polish.cost
            notes.append(f"own program at the closest wrench: {polish.status}")
        else:
            notes.append("own program at the closest wrench moved away from it; not used")
    else:
        notes.append(f"own program at the closest wrench: {polish.status}, not used")
    if float(np.abs(miss).max()) <= tol:
        status = AllocationStatus.INACCURATE
        head = (f"the exact program reported {exact.status.value}, but the prioritised "
                "program meets (10)")
    else:
        status = AllocationStatus.DEGRADED
        head = (f"degraded: misses |force| {np.linalg.norm(miss[:3]):.4g} N, |torque| "
                f"{np.linalg.norm(miss[3:]):.4g} N m (exact program: {exact.status.value})")
    return Outcome(answer, status, iterations, "; ".join([head, *notes]), cost=cost)


def _checked(allocator: Allocator, problem: AllocationProblem, out: Outcome) -> Outcome:
    """``out`` without its forces when they are not finite or break what every allocator's
    hard set implies: the bound and the inactive mask, and (12)-(13) for the allocators whose
    set lies inside them (all but ``pinv``), to ``CHECK_TOLERANCE``."""
    if out.forces is None:
        return out
    forces = np.asarray(out.forces, dtype=float)
    bad = ""
    if not np.all(np.isfinite(forces)):
        bad = "non-finite forces"
    else:
        viol = problem.violations(forces)
        worst = max(viol.bound, viol.inactive)
        if allocator.constraint_set != "equality":
            worst = max(worst, viol.sphere, viol.upward)
        if worst > CHECK_TOLERANCE * max(1.0, float(np.abs(problem.wrench).max())):
            bad = f"its forces break a hard constraint by {worst:.3g} N"
    if not bad:
        return out
    return Outcome(None, AllocationStatus.FAILED, out.iterations, f"{out.message}; {bad}")
