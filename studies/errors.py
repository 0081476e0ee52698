"""The errors of studies/: ``ScenarioError`` for bad scenario or spec input (a ValueError, and
the project's ``squadlift.errors.FieldError``), ``DivergenceError`` when a simulation's state
blows up (it carries what was computed)."""

from __future__ import annotations

from typing import Any

from squadlift.errors import FieldError


class ScenarioError(FieldError):
    """A bad scenario, spec file or option; ``field`` is a dotted path such as
    ``rope.stiffness``."""


class DivergenceError(RuntimeError):
    """The closed loop left the model's domain (NaN, gimbal lock, runaway state).

    ``partial`` holds the ``SimulationResult`` of every sample up to the failure.
    """

    def __init__(self, message: str, partial: Any = None):
        super().__init__(message)
        self.partial = partial
