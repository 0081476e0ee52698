"""``sqp``'s residual phases of a prioritised wrench (``allocation.priority``): SLSQP on

    force phase:   min 1/2 |sum F_i - f|^2                  s.t. (12), (13), the bound
    torque phase:  min 1/2 |sum (R p_i) x F_i - tau|^2      s.t. the same and sum F_i = f*

in ``RopeProgram``'s scaled variables and rows (the same inequalities as the exact program).
The set is non-convex, so the answers are LOCAL: the force phase runs from the feasible cold
start (``sqp_start.cone_start``) and, when there is one, from the warm start, and keeps the
smaller residual; the torque phase starts from the force phase's answer, which meets its
equality.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .base import Outcome
from .problem import AllocationProblem
from .result import AllocationStatus
from .sqp_program import RopeProgram
from .sqp_start import cone_start, warm_start

if TYPE_CHECKING:
    from .sqp import SQPAllocator

USABLE = 1e-3
"""Relative to ``max(1, |wrench|_inf)``: the largest inequality (and torque-phase equality)
violation of a usable phase answer (the exact program's ``inaccurate`` tolerance)."""


PHASE_TOLERANCE = 1e-12
"""SLSQP's ``ftol`` in the phases: their objective is a SQUARED residual (N^2), so the exact
program's ``ftol`` would stop them at a residual near its square root."""


def _within_bounds(program: RopeProgram, x: np.ndarray) -> np.ndarray:
    """``x`` ``(3k,)`` with each bounded rope above its bound scaled back onto it (SLSQP ends
    its phases on the bound to within its tolerance; scaling keeps (12) and (13))."""
    if not program.caps.size:
        return x
    forces = x.reshape(program.k, 3).copy()
    bounded = program.layout.bounded
    mags = np.linalg.norm(forces[bounded], axis=1)
    over = mags > program.caps
    if over.any():
        rows = bounded[over]
        forces[rows] *= (program.caps[over] / mags[over])[:, None]
    return forces.ravel()


class ResidualPhase:
    """``min 1/2 |B x - r|^2`` under ``program``'s inequalities, with the equalities
    ``E x = e`` (``meq`` rows, ``E`` ``(meq, 3k)``) when given. ``SmoothProgram`` in the
    program's scaled variables; call ``program.scale_at`` first."""

    def __init__(self, program: RopeProgram, matrix: np.ndarray, target: np.ndarray,
                 equality: np.ndarray | None = None, value: np.ndarray | None = None):
        self.program = program
        self.nv = program.nv
        self.mineq = program.mineq
        self.matrix, self.target = matrix, target
        self.equality = np.zeros((0, program.nv)) if equality is None else equality
        self.rhs = np.zeros(0) if value is None else value
        self.meq = self.equality.shape[0]

    def value(self, y: np.ndarray, constraints: np.ndarray) -> float:
        prog = self.program
        x = prog.scale @ y
        forces = x.reshape(prog.k, 3)
        constraints[:self.meq] = self.equality @ x - self.rhs
        prog._inequalities(forces, (forces * forces).sum(axis=1), constraints[self.meq:])
        res = self.matrix @ x - self.target
        return 0.5 * float(res @ res)

    def gradient(self, y: np.ndarray, grad: np.ndarray, jacobian: np.ndarray) -> None:
        prog = self.program
        x = prog.scale @ y
        grad[:] = prog.scale @ (self.matrix.T @ (self.matrix @ x - self.target))
        jacobian[:self.meq] = self.equality @ prog.scale
        jacobian[self.meq:] = prog.fixed[prog.meq:]
        prog._inequality_jacobian(x.reshape(prog.k, 3), jacobian, self.meq)


def sqp_least_residual(allocator: SQPAllocator, problem: AllocationProblem,
                       force: np.ndarray | None, start: np.ndarray | None) -> Outcome:
    """``Allocator._least_residual`` for ``sqp`` (module docstring)."""
    n = problem.n
    if not problem.mask.any():
        return Outcome(np.zeros((n, 3)), AllocationStatus.OPTIMAL, 0, "no rope in service")
    work = allocator._workspace_for(problem)
    program = allocator.program(problem, work)
    act = work.layout.active
    rows = program.full_matrix
    loose = USABLE * max(1.0, float(np.abs(problem.wrench).max()))
    floor = 1e-2 * max(1.0, float(np.linalg.norm(problem.force))) / program.k
    if force is None:
        phase = ResidualPhase(program, rows[:3], problem.force)
        driver = work.phase_one
        starts = [cone_start(problem, program, floor)]
        if allocator.warm_start and allocator.previous is not None \
                and allocator.previous.shape == (n, 3):
            starts.append(warm_start(allocator.previous, problem, program,
                                     0.1 * allocator.smoothing, allocator.smoothing))
    else:
        target = np.asarray(force, dtype=float)
        phase = ResidualPhase(program, rows[3:], problem.torque, rows[:3], target)
        driver = allocator._priority_driver(program.nv, program.mineq)
        starts = [np.asarray(start, dtype=float)[act].ravel()]
    best, best_miss, iterations, notes = None, np.inf, 0, []
    for x0 in starts:
        y0 = program.scale_at(x0)
        run = driver.run(phase, y0, -program.free, program.free,
                         min(allocator.tolerance, PHASE_TOLERANCE), allocator.max_iterations)
        x = _within_bounds(program, program.unscale(run.x))
        iterations += run.iterations
        notes.append(f"{run.message}, {run.iterations} it")
        violation = program.violation(x)
        if phase.meq:
            violation = max(violation, float(np.abs(phase.equality @ x - phase.rhs).max()))
        if violation > loose:
            notes[-1] += f" (violation {violation:.3g})"
            continue
        miss = float(np.linalg.norm(phase.matrix @ x - phase.target))
        if miss < best_miss:
            best, best_miss = x, miss
    what = "force" if force is None else "torque"
    text = f"{what} residual by SLSQP: " + "; ".join(notes)
    if best is None:
        return Outcome(None, AllocationStatus.FAILED, iterations, text + ": no usable point")
    return Outcome(program.forces(best, n), AllocationStatus.OPTIMAL, iterations, text)
