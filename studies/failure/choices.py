"""The values a failure study crosses besides its failures: rope models (``RopeChoice``),
force limits (``LimitChoice``) and failure responses (``ResponseChoice``), each parsed from
its TOML form (``rope_choice``, ``limit_choice``, ``response_choice``) and written back to
it (``to_plain``)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from ..errors import ScenarioError


@dataclasses.dataclass(frozen=True)
class RopeChoice:
    """One rope model of the study: ``ideal``, or ``elastic`` with an optional
    ``stiffness`` (N/m) and ``damping`` (N s/m) (``None``: the base scenario's)."""

    model: str = "ideal"
    stiffness: float | None = None
    damping: float | None = None

    def values(self) -> dict[str, Any]:
        """The dotted scenario fields it sets."""
        out: dict[str, Any] = {"rope.model": self.model}
        if self.stiffness is not None:
            out["rope.stiffness"] = self.stiffness
        if self.damping is not None:
            out["rope.damping"] = self.damping
        return out

    def to_plain(self) -> Any:
        if self.stiffness is None and self.damping is None:
            return self.model
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}


@dataclasses.dataclass(frozen=True)
class LimitChoice:
    """One force-limit setting: ``none`` (unbounded), ``thrust`` (the thrust margin, with
    ``value`` the ``thrust_reserve`` or ``None`` for the base's), or ``max_force`` (``value``
    N on every rope)."""

    kind: str = "none"
    value: float | None = None

    def values(self) -> dict[str, Any]:
        """The dotted scenario fields it sets (``max_force`` cleared unless it is the one)."""
        if self.kind == "none":
            return {"allocation.force_limit": "none", "allocation.max_force": None}
        if self.kind == "thrust":
            out: dict[str, Any] = {"allocation.force_limit": "thrust",
                                   "allocation.max_force": None}
            if self.value is not None:
                out["allocation.thrust_reserve"] = self.value
            return out
        return {"allocation.force_limit": "none", "allocation.max_force": self.value}

    def to_plain(self) -> Any:
        if self.kind == "max_force":
            return self.value
        if self.kind == "thrust" and self.value is not None:
            return {"thrust_reserve": self.value}
        return self.kind


@dataclasses.dataclass(frozen=True)
class ResponseChoice:
    """One failure response of the study: ``"base"`` (the base scenario's), ``"none"``,
    ``"flyable"``, or a table of ``failure_response`` fields (``{envelope = false}``: the
    flyable response without its envelope, for ablations). ``label`` names it in the table."""

    fields: tuple[tuple[str, Any], ...] = ()
    label: str = "base"

    def values(self) -> dict[str, Any]:
        """The dotted scenario fields it sets."""
        return {f"failure_response.{k}": v for k, v in self.fields}

    def to_plain(self) -> Any:
        if not self.fields:
            return "base"
        if len(self.fields) == 1 and self.fields[0][0] == "strategy":
            return self.fields[0][1]
        return dict(self.fields)



def rope_choice(where: str, value: Any) -> RopeChoice:
    if isinstance(value, RopeChoice):
        return value
    if isinstance(value, str):
        if value not in ("ideal", "elastic"):
            raise ScenarioError(where, value, "must be 'ideal', 'elastic' or {model = ...}")
        return RopeChoice(value)
    if not isinstance(value, Mapping):
        raise ScenarioError(where, value, "must be 'ideal', 'elastic' or {model = ...}")
    unknown = sorted(set(value) - {"model", "stiffness", "damping"})
    if unknown:
        raise ScenarioError(f"{where}.{unknown[0]}", value[unknown[0]],
                            "unknown key; known keys: model, stiffness, damping")
    model = value.get("model", "elastic")
    if model not in ("ideal", "elastic"):
        raise ScenarioError(f"{where}.model", model, "must be 'ideal' or 'elastic'")
    if model == "ideal" and len(value) > 1:
        raise ScenarioError(where, value, "stiffness and damping are for elastic ropes")
    return RopeChoice(model, value.get("stiffness"), value.get("damping"))


def response_choice(where: str, value: Any) -> ResponseChoice:
    if isinstance(value, ResponseChoice):
        return value
    if value == "base":
        return ResponseChoice()
    if value in ("none", "flyable"):
        return ResponseChoice((("strategy", value),), value)
    if isinstance(value, Mapping) and value:
        fields = tuple(sorted((str(k), v) for k, v in value.items()))
        table = dict(fields)
        strategy = table.pop("strategy", "flyable")
        parts = ",".join(f"{k}={str(v).lower()}" for k, v in sorted(table.items()))
        return ResponseChoice(fields, f"{strategy}({parts})" if parts else str(strategy))
    raise ScenarioError(where, value, "must be 'base', 'none', 'flyable' or a table of "
                                      "failure_response fields")


def limit_choice(where: str, value: Any) -> LimitChoice:
    if isinstance(value, LimitChoice):
        return value
    if isinstance(value, str):
        if value not in ("none", "thrust"):
            raise ScenarioError(where, value, "must be 'none', 'thrust', {thrust_reserve = "
                                "...} or a force in N")
        return LimitChoice(value)
    if isinstance(value, int | float) and not isinstance(value, bool):
        if not math.isfinite(value) or value <= 0:
            raise ScenarioError(where, value, "a force bound must be a number > 0 (N)")
        return LimitChoice("max_force", float(value))
    if isinstance(value, Mapping):
        if set(value) != {"thrust_reserve"}:
            raise ScenarioError(where, value, "a table must be {thrust_reserve = ...}")
        return LimitChoice("thrust", value["thrust_reserve"])
    raise ScenarioError(where, value, "must be 'none', 'thrust', {thrust_reserve = ...} or a "
                        "force in N")



__all__ = ["LimitChoice", "ResponseChoice", "RopeChoice", "limit_choice", "response_choice",
           "rope_choice"]
