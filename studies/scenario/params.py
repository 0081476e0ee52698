"""Validated parameter sections: frozen dataclasses that load from and save to plain dicts.

A section is a frozen dataclass whose fields are declared with ``param(default, ...)``: the
metadata holds the range and a one-line ``why`` (where the value comes from). Sections
validate themselves on construction and name the offending field by its dotted path
(``rope.stiffness``); ``from_dict`` refuses unknown keys and coerces TOML values (lists to
tuples) by the field's annotation. Nested sections and tuples of sections are supported.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from collections.abc import Mapping
from typing import Any, ClassVar, Literal, TypeVar, get_args, get_origin, get_type_hints

from ..errors import ScenarioError

S = TypeVar("S", bound="Section")


def param(default: Any = dataclasses.MISSING, *, why: str = "", min: float | None = None,
          max: float | None = None, above: float | None = None, choices: tuple | None = None,
          default_factory: Any = dataclasses.MISSING) -> Any:
    """A section field: ``min``/``max`` inclusive bounds, ``above`` an exclusive lower bound,
    ``choices`` the allowed values, ``why`` the one-line reason for the default."""
    meta = {"why": why, "min": min, "max": max, "above": above, "choices": choices}
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    """The resolved annotations of a section class (resolved once: a class does not change,
    and resolving them is most of what building a scenario costs)."""
    return get_type_hints(cls)


@dataclasses.dataclass(frozen=True)
class Section:
    """Base of every parameter section; subclasses set ``SECTION`` (their dotted name)."""

    SECTION: ClassVar[str] = ""

    def __post_init__(self) -> None:
        hints = _hints(type(self))
        for f in dataclasses.fields(self):
            path = f"{self.SECTION}.{f.name}" if self.SECTION else f.name
            value = _coerce(path, getattr(self, f.name), hints[f.name])
            _check_range(path, value, f.metadata)
            object.__setattr__(self, f.name, value)
        self.validate()

    def validate(self) -> None:
        """Cross-field checks; override and raise ``ScenarioError`` naming the field."""

    # -- dict round trip --------------------------------------------------------------------
    @classmethod
    def from_dict(cls: type[S], data: Mapping[str, Any], path: str | None = None) -> S:
        """Build from a mapping (a parsed TOML table); unknown keys raise ``ScenarioError``."""
        path = cls.SECTION if path is None else path
        if not isinstance(data, Mapping):
            raise ScenarioError(path or "scenario", data, "must be a table")
        names = {f.name: f for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - set(names))
        if unknown:
            where = f"{path}.{unknown[0]}" if path else unknown[0]
            raise ScenarioError(where, data[unknown[0]],
                                f"unknown key; known keys here: {', '.join(sorted(names))}")
        hints = _hints(cls)
        kwargs = {}
        for key, value in data.items():
            sub = f"{path}.{key}" if path else key
            kwargs[key] = _from_plain(sub, value, hints[key])
        try:
            return cls(**kwargs)
        except ScenarioError:
            raise
        except (TypeError, ValueError) as exc:
            raise ScenarioError(path or "scenario", dict(data), str(exc)) from exc

    def to_dict(self) -> dict[str, Any]:
        """Plain, TOML-ready values (tuples as lists, ``None`` fields left out)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = _to_plain(getattr(self, f.name))
            if value is not None:
                out[f.name] = value
        return out

    def describe(self) -> list[tuple[str, Any, str]]:
        """``(dotted field, value, why)`` for every field, nested sections expanded."""
        rows = []
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            path = f"{self.SECTION}.{f.name}" if self.SECTION else f.name
            if isinstance(value, Section):
                rows.extend(value.describe())
            else:
                rows.append((path, value, f.metadata.get("why", "")))
        return rows


def _is_section(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, Section)


def _optional_inner(tp: Any) -> Any | None:
    if get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in get_args(tp) if a is not type(None)]
        if len(args) == 1 and len(get_args(tp)) == 2:
            return args[0]
    return None


def _from_plain(path: str, value: Any, tp: Any) -> Any:
    inner = _optional_inner(tp)
    if inner is not None:
        return None if value is None else _from_plain(path, value, inner)
    if _is_section(tp):
        return tp.from_dict(value, path)
    origin = get_origin(tp)
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(value, list | tuple):
            raise ScenarioError(path, value, "must be a list")
        elem = args[0]
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_from_plain(f"{path}[{i}]", v, elem) for i, v in enumerate(value))
        if len(value) != len(args):
            raise ScenarioError(path, value, f"must have {len(args)} entries")
        return tuple(_from_plain(f"{path}[{i}]", v, a)
                     for i, (v, a) in enumerate(zip(value, args, strict=True)))
    return value


def _coerce(path: str, value: Any, tp: Any) -> Any:
    """Check (and gently convert) ``value`` against annotation ``tp``."""
    inner = _optional_inner(tp)
    if inner is not None:
        return None if value is None else _coerce(path, value, inner)
    if _is_section(tp):
        if not isinstance(value, tp):
            raise ScenarioError(path, value, f"must be a {tp.__name__} section")
        return value
    origin = get_origin(tp)
    if origin is Literal:
        if value not in get_args(tp):
            raise ScenarioError(path, value, f"must be one of {list(get_args(tp))}")
        return value
    if origin is tuple:
        args = get_args(tp)
        if isinstance(value, str) or not hasattr(value, "__iter__"):
            raise ScenarioError(path, value, "must be a list")
        items = list(value)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(f"{path}[{i}]", v, args[0]) for i, v in enumerate(items))
        if len(items) != len(args):
            raise ScenarioError(path, value, f"must have {len(args)} entries")
        return tuple(_coerce(f"{path}[{i}]", v, a)
                     for i, (v, a) in enumerate(zip(items, args, strict=True)))
    if tp is bool:
        if not isinstance(value, bool):
            raise ScenarioError(path, value, "must be true or false")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int | float) or value != int(value):
            raise ScenarioError(path, value, "must be an integer")
        return int(value)
    if tp is float:
        if isinstance(value, str | bytes):
            raise ScenarioError(path, value, "must be a number, not a string")
        if isinstance(value, bool) or not isinstance(value, int | float):
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise ScenarioError(path, value, "must be a number") from None
        if not math.isfinite(float(value)):
            raise ScenarioError(path, value, "must be finite")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ScenarioError(path, value, "must be a string")
        return value
    return value


def _check_range(path: str, value: Any, meta: Mapping[str, Any]) -> None:
    if value is None:
        return
    if isinstance(value, tuple) and all(isinstance(v, int | float) for v in value):
        for i, v in enumerate(value):
            _check_range(f"{path}[{i}]", v, meta)
        return
    if meta.get("choices") is not None and value not in meta["choices"]:
        raise ScenarioError(path, value, f"must be one of {list(meta['choices'])}")
    if not isinstance(value, int | float) or isinstance(value, bool):
        return
    if meta.get("above") is not None and not value > meta["above"]:
        raise ScenarioError(path, value, f"must be > {meta['above']}")
    if meta.get("min") is not None and value < meta["min"]:
        raise ScenarioError(path, value, f"must be >= {meta['min']}")
    if meta.get("max") is not None and value > meta["max"]:
        raise ScenarioError(path, value, f"must be <= {meta['max']}")


def _to_plain(value: Any) -> Any:
    if isinstance(value, Section):
        return value.to_dict()
    if isinstance(value, tuple):
        return [_to_plain(v) for v in value]
    return value
