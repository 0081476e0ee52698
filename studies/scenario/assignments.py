"""``--set KEY=VALUE`` arguments of the command line: the value a TOML literal, or plain text
when it is not one (``rope.model=elastic``)."""

from __future__ import annotations

import tomllib
from collections.abc import Sequence
from typing import Any

from ..errors import ScenarioError


def parse_value(text: str) -> Any:
    """A ``--set`` value: a TOML literal (``50``, ``true``, ``[1, 1, 1]``, ``"x"``), or the
    text itself when it is not one (``elastic``)."""
    try:
        return tomllib.loads(f"value = {text}")["value"]
    except tomllib.TOMLDecodeError:
        return text


def parse_assignments(items: Sequence[str] | None) -> dict[str, Any]:
    """``["rope.stiffness=50", ...]`` -> ``{"rope.stiffness": 50, ...}`` (last one wins)."""
    values: dict[str, Any] = {}
    for item in items or ():
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ScenarioError("--set", item, "must be KEY=VALUE, e.g. rope.stiffness=50")
        values[key.strip()] = parse_value(text.strip())
    return values
