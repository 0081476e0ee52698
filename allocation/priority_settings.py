"""The choices of ``AllocationProblem.priority`` (see ``allocation.priority``)."""

from __future__ import annotations

from .errors import AllocationError

PRIORITIES = ("exact", "force-first")
"""``"exact"``: (10) must hold, else ``infeasible`` (the paper's program, the default);
``"force-first"``: the closest wrench, force before torque, else nothing (``degraded``)."""


def check_priority(value: object) -> str:
    """``value`` if it is one of ``PRIORITIES``; ``AllocationError`` naming ``priority``."""
    if not isinstance(value, str) or value not in PRIORITIES:
        raise AllocationError("priority", value, f"must be one of {', '.join(PRIORITIES)}")
    return value
