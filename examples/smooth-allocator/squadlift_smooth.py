"""An example squadlift plug-in: the least total rope force (14) over the inscribed cones,
plus a penalty on the change from the previous step (smoother rope forces in the loop)."""

from __future__ import annotations

import cvxpy as cp

from allocation import AllocationError
from allocation.cvxpy_allocator import CvxpyAllocator, Formulation, Parameters


class SmoothAllocator(CvxpyAllocator):
    """``sum_i |F_i| + weight * sum_i |F_i - F_i,prev|^2`` (N, and N per N^2) subject to
    (10), (13), the bounds and each rope's inscribed cone (so (12) holds).

    Parameters
    ----------
    weight : float
        ``>= 0``, 1/N: the price of a change of 1 N squared; 0 gives ``socp:cone=inscribed``.
    **options
        ``CvxpyAllocator``'s: ``solver`` (Clarabel by default), ``solver_options``,
        ``equality_tolerance``.
    """

    name = "smooth"
    constraint_set = "inscribed"

    def __init__(self, weight: float = 0.05, **options):
        super().__init__(**options)
        if isinstance(weight, bool) or not isinstance(weight, int | float) or not weight >= 0:
            raise AllocationError("weight", weight, "must be a number >= 0")
        self.weight = float(weight)

    def formulate(self, p: Parameters) -> Formulation:
        forces = cp.Variable((p.n, 3), name="forces")
        total = cp.sum(cp.norm(forces, 2, axis=1))  # (14)
        change = cp.sum_squares(p.change(forces))  # 0 on the first step and after reset()
        return Formulation(forces, total + self.weight * change, p.inscribed_program(forces))
