"""The errors of allocation/: one tree, so no solver's own exception leaks through.

- ``AllocationError`` (a ``ValueError``): a malformed problem or a bad allocator option; the
  message names the field and the value.
- An infeasible wrench or a solver that breaks down is NOT an exception: it is a status of
  the returned ``Allocation``.
"""

from __future__ import annotations


class AllocationError(ValueError):
    """Bad allocation input; ``field`` and ``value`` name what was wrong."""

    def __init__(self, field: str, value: object, reason: str):
        self.field = field
        self.value = value
        self.reason = reason
        text = " ".join(repr(value).split())
        if len(text) > 120:
            text = text[:117] + "..."
        super().__init__(f"{field}={text}: {reason}")
