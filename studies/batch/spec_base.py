"""What every study spec shares: reading its TOML (``read_spec``), its base scenario
(``base_scenario``), its ``name`` as one output folder (``check_folder_name``), the batch
size limit (``MAX_RUNS``, ``check_size``) and the checks of dotted scenario fields
(``check_field``, ``lookup``, ``is_integer_field``)."""

from __future__ import annotations

import os
import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..errors import ScenarioError
from ..files import read_text_file
from ..scenario.model import Scenario

MAX_RUNS = 10_000
"""Batches larger than this are refused unless the spec (``max_runs``) or the caller raises
the limit."""


def check_size(count: int, max_runs: int | None, what: str) -> None:
    """Refuse a batch of ``count`` runs above ``max_runs`` (default ``MAX_RUNS``).

    Raises
    ------
    ScenarioError
        naming ``what`` (the spec's grid), the count and how to allow it.
    """
    if max_runs is not None and (isinstance(max_runs, bool) or not isinstance(max_runs, int)
                                 or max_runs < 1):
        raise ScenarioError("max_runs", max_runs, "must be an integer >= 1")
    limit = MAX_RUNS if max_runs is None else max_runs
    if count > limit:
        raise ScenarioError(what, count, f"makes {count} runs, more than the limit of "
                            f"{limit}; set max_runs = {count} in the spec (squadlift: "
                            f"--max-runs {count}) to run them")


FOLDER_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9 ._+-]*")
"""What a spec's ``name`` may be: one folder name under ``results/sweeps/`` (or
``results/failure/``), never a path, never empty."""


def check_folder_name(key: str, value: Any) -> str:
    """``value`` when it can name one output folder (``FOLDER_NAME``).

    Raises
    ------
    ScenarioError
        when it is not a string, is empty, holds a path separator or starts with a dot.
    """
    check_str(key, value)
    if not FOLDER_NAME.fullmatch(value):
        raise ScenarioError(key, value, "must be a folder name: letters, digits, spaces and "
                            ". _ + - "
                            "starting with a letter or digit (no path, not empty)")
    return value


def check_str(key: str, value: Any) -> None:
    if not isinstance(value, str):
        raise ScenarioError(key, value, "must be a string")


def read_spec(source: str | os.PathLike[str], default_name: str
              ) -> tuple[dict[str, Any], Path, str]:
    """A spec's ``(table, folder, name)``: from a ``.toml`` path (its folder and file stem)
    or from TOML text (the working directory and ``default_name``); errors name the spec."""
    path: Path | None = None
    if isinstance(source, os.PathLike) or (isinstance(source, str) and "\n" not in source
                                           and source.strip().endswith(".toml")):
        path = Path(source)
        text = read_text_file(path, "spec")
    else:
        text = str(source)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError("spec", str(path) if path else "spec",
                            f"is not valid TOML: {exc}") from exc
    if path is None:
        return data, Path.cwd(), default_name
    return data, path.parent, path.stem


def base_scenario(value: Any, folder: Path) -> Scenario:
    """A spec's ``scenario`` key: ``None`` (the paper's), a TOML file name relative to the
    spec's ``folder``, or an inline table; errors name the key."""
    if value is None:
        return Scenario.paper()
    if isinstance(value, str):
        path = Path(value) if Path(value).is_absolute() else folder / value
        try:
            return Scenario.from_toml(path)
        except ScenarioError as exc:
            raise ScenarioError(exc.field, exc.value, f"{exc.reason} (in {path})") from exc
    if isinstance(value, Mapping):
        try:
            return Scenario.from_dict(value, "")
        except ScenarioError as exc:
            raise ScenarioError(f"scenario.{exc.field}", exc.value, exc.reason) from exc
    raise ScenarioError("scenario", value, "must be a scenario file name or a table")


def check_field(section: str, field: str, value: Any, base: Scenario, suffix: str = "") -> None:
    """``base.with_values({field: value})`` or a ScenarioError naming ``section.field``."""
    try:
        base.with_values({field: value})
    except ScenarioError as exc:
        raise ScenarioError(f"{section}.{field}{suffix}", value, str(exc)) from exc


def lookup(data: Mapping[str, Any], dotted: str) -> Any:
    node: Any = data
    for part in dotted.split("."):
        node = node.get(part) if isinstance(node, Mapping) else None
    return node


def is_integer_field(data: Mapping[str, Any], dotted: str) -> bool:
    value = lookup(data, dotted)
    if isinstance(value, list) and value:
        value = value[0]
    return isinstance(value, int) and not isinstance(value, bool)


__all__ = ["FOLDER_NAME", "MAX_RUNS", "base_scenario", "check_field", "check_folder_name",
           "check_size", "check_str", "is_integer_field", "lookup", "read_spec"]
