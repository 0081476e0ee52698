"""The errors of allocation/: one tree, so no solver's own exception leaks through.

- ``AllocationError`` (a ``ValueError``, and the project's ``squadlift.errors.FieldError``):
  a malformed problem or a bad allocator option; the message names the field and the value.
- An infeasible wrench or a solver that breaks down is NOT an exception: it is a status of
  the returned ``Allocation``.
"""

from __future__ import annotations

from squadlift.errors import FieldError


class AllocationError(FieldError):
    """Bad allocation input; ``field`` and ``value`` name what was wrong."""
