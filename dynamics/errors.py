"""The errors of dynamics/: bad model input is a ``ModelError`` (a ``ValueError``, and the
project's ``squadlift.errors.FieldError``)."""

from __future__ import annotations

from squadlift.errors import FieldError


class ModelError(FieldError):
    """A physical model got a bad parameter or state; the message names the field and value."""


class GimbalLockError(ModelError):
    """The Euler-angle rate maps are singular (|cos theta| too small, NOTES section 2)."""
