"""``socp``'s residual phases of a prioritised wrench (``allocation.priority``): an epigraph
cone ``|A_r F - r| <= s`` over the same inner cone the allocator's program uses this sample
(inscribed, or the tangent cones of (12) at its previous answer), with (13), the bound and
the rate bounds (``allocation.socp_rates``)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .base import Outcome
from .cones import inscribed_cones
from .priority_clarabel import least_residual
from .problem import AllocationProblem
from .socp_data import inscribed_rows, linearization, tangent_rows
from .socp_rates import lie_blocks, rate_blocks

if TYPE_CHECKING:
    from .socp import SOCPAllocator


def socp_least_residual(allocator: SOCPAllocator, problem: AllocationProblem,
                        force: np.ndarray | None) -> Outcome:
    """``Allocator._least_residual`` for ``socp``; a linearised program that cannot be solved
    is retried over the inscribed cones (which contain ``F = 0``, so they always can)."""
    opts = allocator.config
    cones = inscribed_cones(problem, opts.margin)
    inscribed = inscribed_rows(cones)
    attempts = [("inscribed cone", inscribed)]
    if opts.cone == "linearized":
        lin = linearization(problem, allocator.previous, lambda: cones, opts.slack_force)
        attempts.insert(0, ("linearized cone", tangent_rows(problem, lin)))
    extra = None
    lie = lie_blocks(problem)  # the lie cone: hard, kept here too
    if allocator.rates.applies(allocator.previous, problem.n):
        previous = allocator.previous

        def extra(scale: float) -> list:
            return rate_blocks(allocator.rates, previous, problem.mask, scale) + lie
    elif lie:
        def extra(scale: float) -> list:
            return lie

    messages, iterations = [], 0
    for what, rows in attempts:
        out = least_residual(problem, force, cone_rows=rows, upward=True, epigraph=True,
                             tolerance=min(opts.tolerance, 1e-8),
                             max_iterations=opts.max_iterations, extra=extra)
        iterations += out.iterations
        messages.append(f"{what}: {out.message}")
        if out.forces is not None:
            return Outcome(out.forces, out.status, iterations, "; ".join(messages))
    return Outcome(None, out.status, iterations, "; ".join(messages))
