"""The errors of dynamics/: bad model input is a ``ModelError`` (a ``ValueError``)."""

from __future__ import annotations


class ModelError(ValueError):
    """A physical model got a bad parameter or state; the message names the field and value."""

    def __init__(self, field: str, value: object, reason: str):
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field}={_short(value)}: {reason}")


class GimbalLockError(ModelError):
    """The Euler-angle rate maps are singular (|cos theta| too small, NOTES section 2)."""


def _short(value: object, limit: int = 120) -> str:
    text = repr(value).replace("\n", " ")
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."
