"""The errors of studies/: ``ScenarioError`` for bad scenario or spec input (a ValueError),
``DivergenceError`` when a simulation's state blows up (it carries what was computed)."""

from __future__ import annotations

from typing import Any


class ScenarioError(ValueError):
    """A bad scenario, spec file or option; ``field`` is a dotted path such as
    ``rope.stiffness``."""

    def __init__(self, field: str, value: object, reason: str):
        self.field = field
        self.value = value
        self.reason = reason
        text = " ".join(repr(value).split())
        if len(text) > 120:
            text = text[:117] + "..."
        super().__init__(f"{field}={text}: {reason}")


class DivergenceError(RuntimeError):
    """The closed loop left the model's domain (NaN, gimbal lock, runaway state).

    ``partial`` holds the ``SimulationResult`` of every sample up to the failure.
    """

    def __init__(self, message: str, partial: Any = None):
        super().__init__(message)
        self.partial = partial
