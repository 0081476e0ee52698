"""The one field/value/reason error of the project: ``FieldError`` (a ``ValueError``).

    raise FieldError("rope.stiffness", -5.0, "must be > 0")
    # ValueError: rope.stiffness=-5.0: must be > 0

Every package subclasses it (``allocation.AllocationError``, ``dynamics.errors.ModelError``,
``studies.errors.ScenarioError``) and raises the subclass; the message, its one-line form and
the ``field``, ``value`` and ``reason`` attributes are defined here once.
"""

from __future__ import annotations

VALUE_LIMIT = 120
"""The most characters of the value's ``repr`` a message shows (the rest as ``...``)."""


class FieldError(ValueError):
    """Bad input: ``field`` (a name or a dotted path such as ``rope.stiffness``), the
    ``value`` given and the ``reason`` it was refused; the message is one line,
    ``field=value: reason``.

    Parameters
    ----------
    field : str
        What was wrong, as the caller named it.
    value : object
        The value given (its ``repr`` on one line, at most ``VALUE_LIMIT`` characters).
    reason : str
        Why it was refused (``"must be > 0"``).
    """

    def __init__(self, field: str, value: object, reason: str):
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field}={short_repr(value)}: {reason}")


def short_repr(value: object, limit: int = VALUE_LIMIT) -> str:
    """``repr(value)`` on one line (white space folded), cut to ``limit`` characters."""
    text = " ".join(repr(value).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


__all__ = ["VALUE_LIMIT", "FieldError", "short_repr"]
