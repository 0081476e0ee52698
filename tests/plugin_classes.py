"""Allocator classes for the plug-in tests: named by ``module:Class`` paths and by the entry
points that ``tests/test_plugins.py`` installs in a temporary folder."""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from allocation import AllocationStatus, Allocator, Outcome
from allocation.cvxpy_allocator import CvxpyAllocator, Formulation


class MinimumForce(CvxpyAllocator):
    """``sum |F_i|`` over the inscribed cones: ``socp:cone=inscribed`` in a few lines."""

    name = "minimum-force"

    def formulate(self, p):
        forces = cp.Variable((p.n, 3))
        return Formulation(forces, cp.sum(cp.norm(forces, 2, axis=1)),
                           p.inscribed_program(forces))


class NoCarrierCone(CvxpyAllocator):
    """The inscribed program without the carrier cone (``inscribed_program`` has it)."""

    def formulate(self, p):
        forces = cp.Variable((p.n, 3))
        return Formulation(forces, cp.sum(cp.norm(forces, 2, axis=1)),
                           [p.equality_constraint(forces), p.upward_constraint(forces),
                            p.bound_constraint(forces), p.inscribed_constraint(forces)])


class NoEquality(CvxpyAllocator):
    """Forgets (10): the base's residual check must refuse its answers."""

    def formulate(self, p):
        forces = cp.Variable((p.n, 3))
        return Formulation(forces, cp.sum(cp.norm(forces, 2, axis=1)) - cp.sum(forces[:, 2]),
                           [p.upward_constraint(forces), p.inscribed_constraint(forces),
                            forces[:, 2] <= 10.0])


class NotDPP(CvxpyAllocator):
    """Multiplies two Parameter-dependent terms."""

    def formulate(self, p):
        forces = cp.Variable((p.n, 3))
        objective = p.has_previous * cp.sum_squares(forces - p.previous)
        return Formulation(forces, objective, p.inscribed_program(forces))


class WrongShape(CvxpyAllocator):
    def formulate(self, p):
        forces = cp.Variable(3 * p.n)
        return Formulation(forces, cp.sum_squares(forces), [])


class IgnoresTheMask(Allocator):
    """Least squares on (10) with every rope: fails the active-mask and cone checks."""

    name = "ignores-the-mask"
    constraint_set = "original"

    def _solve(self, problem):
        full = problem.updated(problem.rotation, problem.force, problem.torque)
        forces = np.linalg.lstsq(full.equality_matrix, full.wrench, rcond=None)[0]
        return Outcome(forces.reshape(-1, 3), AllocationStatus.OPTIMAL)


class Refuses(Allocator):
    """Its constructor raises on any option."""

    def __init__(self, level: int = 0):
        super().__init__()
        if level:
            raise RuntimeError("level must be 0\nreally")

    def _solve(self, problem):
        return Outcome(np.zeros((problem.n, 3)), AllocationStatus.OPTIMAL)


class NotAnAllocator:
    """Has a solve method, but is no ``Allocator``."""

    def solve(self, problem):
        return None
