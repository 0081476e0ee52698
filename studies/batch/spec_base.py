"""What every study spec shares.

``StudySpec`` gives the sweep and failure specs (frozen dataclasses) their ``from_toml`` and
``from_dict``: the file read (``read_spec``, also the survivability grid's), unknown keys
refused (``check_keys``), the base scenario (``base_scenario``), lists and tables checked
for their type, and tables read into a settings dataclass (``read_section``); the spec's own
``__post_init__`` validates the values, so a spec built in Python is checked the same way.
Every error is one ``ScenarioError`` line naming the dotted key as written, the value and
the reason. Also shared: a spec's ``name`` as one output folder (``check_folder_name``), the
batch size limit (``MAX_RUNS``, ``check_size``), the checks of dotted scenario fields
(``check_field``, ``with_section``, ``lookup``, ``is_integer_field``) and the flattening of
nested TOML tables into dotted pairs (``dotted_pairs``)."""

from __future__ import annotations

import dataclasses
import os
import re
import tomllib
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar, TypeVar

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


def read_spec(source: str | os.PathLike[str], default_name: str, label: str = "spec"
              ) -> tuple[dict[str, Any], Path, str]:
    """A spec's ``(table, folder, name)``: from a ``.toml`` path (its folder and file stem)
    or from TOML text (the working directory and ``default_name``); errors name ``label``
    (``spec``; ``--grid`` for a survivability grid)."""
    path: Path | None = None
    if isinstance(source, os.PathLike) or (isinstance(source, str) and "\n" not in source
                                           and source.strip().endswith(".toml")):
        path = Path(source)
        text = read_text_file(path, label)
    else:
        text = str(source)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(label, str(path) if path else label,
                            f"is not valid TOML: {exc}") from exc
    if path is None:
        return data, Path.cwd(), default_name
    return data, path.parent, path.stem


def check_keys(where: str, table: Mapping[str, Any], known: Sequence[str]) -> None:
    """Refuse the first key of ``table`` not in ``known``.

    Raises
    ------
    ScenarioError
        naming ``where.key`` (``key`` at the top level, ``where = ""``), its value and the
        known keys.
    """
    for key in table:
        if key not in known:
            raise ScenarioError(f"{where}.{key}" if where else key, table[key],
                                f"unknown key; known keys: {', '.join(known)}")


D = TypeVar("D")


def read_section(where: str, table: Mapping[str, Any], cls: Callable[..., D]) -> D:
    """A TOML table as the settings dataclass ``cls`` (its fields are the known keys).

    Raises
    ------
    ScenarioError
        for a table that is not one, an unknown key (``where.key``), or what ``cls``
        refuses.
    """
    if not isinstance(table, Mapping):
        raise ScenarioError(where, table, "must be a table")
    check_keys(where, table, [f.name for f in dataclasses.fields(cls)])  # type: ignore[arg-type]
    return cls(**table)


S = TypeVar("S", bound="StudySpec")


class StudySpec:
    """``from_toml`` and ``from_dict`` for a study spec (a frozen dataclass with ``base``,
    ``name`` and ``source`` fields and the keys of ``TOP_LEVEL``).

    A subclass says which top-level keys it takes (``TOP_LEVEL``, in the order their errors
    are reported), which are lists (``LISTS``, passed on as tuples), tables (``TABLES``,
    passed on as read) and settings tables (``SECTIONS``: key -> dataclass, ``read_section``),
    and the default ``name`` (``KIND``). Other keys are passed on as read; ``scenario`` is
    the base (``base_scenario``, relative to the spec's folder).
    """

    KIND: ClassVar[str] = "spec"
    TOP_LEVEL: ClassVar[tuple[str, ...]] = ()
    LISTS: ClassVar[tuple[str, ...]] = ()
    TABLES: ClassVar[tuple[str, ...]] = ()
    SECTIONS: ClassVar[Mapping[str, Any]] = {}

    @classmethod
    def from_toml(cls: type[S], source: str | os.PathLike[str], **replace: Any) -> S:
        """A spec file (a path; a scenario path in it is relative to the file) or TOML text
        (relative to the working directory); ``replace`` sets top-level keys over the
        file's (``None``: keep the file's).

        Raises
        ------
        ScenarioError
            for a file that cannot be read, is not UTF-8 or not TOML, or a bad spec.
        """
        data, folder, stem = read_spec(source, cls.KIND)
        data = {**data, **{k: v for k, v in replace.items() if v is not None}}
        return cls.from_dict(data, folder, stem)

    @classmethod
    def from_dict(cls: type[S], data: Mapping[str, Any], folder: str | os.PathLike[str] = ".",
                  default_name: str | None = None) -> S:
        """From a parsed TOML table; a scenario path is relative to ``folder``; ``name``
        defaults to ``default_name`` (``KIND``).

        Raises
        ------
        ScenarioError
            naming the first bad key: not a table, unknown, a list or table of another
            type, or a value the spec refuses.
        """
        if not isinstance(data, Mapping):
            raise ScenarioError("spec", data, "must be a table")
        check_keys("", data, cls.TOP_LEVEL)
        kwargs: dict[str, Any] = {
            "base": base_scenario(data.get("scenario"), Path(folder)), "source": dict(data),
            "name": data.get("name", cls.KIND if default_name is None else default_name)}
        for key in cls.TOP_LEVEL:
            if key in ("name", "scenario") or key not in data:
                continue
            value = data[key]
            if key in cls.LISTS:
                if not isinstance(value, list):
                    raise ScenarioError(key, value, "must be a list")
                value = tuple(value)
            elif key in cls.SECTIONS:
                value = read_section(key, value, cls.SECTIONS[key])
            elif key in cls.TABLES and not isinstance(value, Mapping):
                raise ScenarioError(key, value, "must be a table")
            kwargs[key] = value
        return cls(**kwargs)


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


def with_section(base: Scenario, values: Mapping[str, Any], section: str) -> Scenario:
    """``base.with_values(values)``, an error naming ``section.field`` (``overrides.rope.x``)."""
    try:
        return base.with_values(values)
    except ScenarioError as exc:
        raise ScenarioError(f"{section}.{exc.field}", exc.value, exc.reason) from exc


def dotted_pairs(section: str, table: Any, leaf: Callable[[Any], bool] | None = None,
                 reserved: Mapping[str, str] | None = None) -> tuple[tuple[str, Any], ...]:
    """``{"rope": {"stiffness": v}}`` or ``{"rope.stiffness": v}`` -> ``(("rope.stiffness",
    v),)``; nested tables (TOML dotted keys) are flattened until ``leaf(value)`` or a
    non-table; ``(field, value)`` pairs are taken as they are. ``reserved``: fields the
    section may not set, each with the reason.

    Raises
    ------
    ScenarioError
        for a section that is not a table, a key that is not a non-empty string, or (at the
        top of ``section``) a reserved field or a field given twice.
    """
    if isinstance(table, tuple | list):
        items: Iterable[tuple[str, Any]] = table
    elif isinstance(table, Mapping):
        items = table.items()
    else:
        raise ScenarioError(section, table, "must be a table of dotted scenario fields")
    out: list[tuple[str, Any]] = []
    for key, value in items:
        if not isinstance(key, str) or not key:
            raise ScenarioError(section, key, "keys must be dotted scenario field names")
        if isinstance(value, Mapping) and not (leaf is not None and leaf(value)):
            out.extend((f"{key}.{k}", v) for k, v in dotted_pairs(f"{section}.{key}", value,
                                                                   leaf))
        else:
            out.append((key, value))
    if section.count(".") == 0:
        fields = [f for f, _ in out]
        for f in fields:
            if reserved and f in reserved:
                raise ScenarioError(f"{section}.{f}", dict(out)[f], reserved[f])
            if fields.count(f) > 1:
                raise ScenarioError(f"{section}.{f}", dict(out)[f], "is given twice")
    return tuple(out)


__all__ = ["FOLDER_NAME", "MAX_RUNS", "StudySpec", "base_scenario", "check_field",
           "check_folder_name", "check_keys", "check_size", "check_str", "dotted_pairs",
           "is_integer_field", "lookup", "read_section", "read_spec", "with_section"]
