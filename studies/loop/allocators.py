"""Allocator lists: a study's allocators are distinct specs that construct; one allocator from
a spec or an instance (``resolve_allocator``).

``check_allocators`` is what ``compare``, sweeps, failure studies and survivability maps
accept: a non-empty list of spec strings (``"qp:backend=daqp"``), each constructing (so a
typo fails before the first simulation), no two the same allocator (same label).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from allocation import AllocationError, Allocator, make_allocator

from ..errors import ScenarioError


def check_allocators(specs: Any, where: str = "allocators") -> tuple[str, ...]:
    """A non-empty list of distinct allocator specs that construct; else ``ScenarioError``
    naming ``allocators[i]``."""
    if isinstance(specs, str) or not isinstance(specs, Sequence) or not specs:
        raise ScenarioError(where, specs, "must be a non-empty list of allocator specs")
    labels: dict[str, int] = {}
    for i, spec in enumerate(specs):
        if not isinstance(spec, str) or not spec.strip():
            raise ScenarioError(f"{where}[{i}]", spec, "must be an allocator spec string")
        try:
            label = make_allocator(spec).label
        except AllocationError as exc:
            raise ScenarioError(f"{where}[{i}]", spec, str(exc)) from exc
        if label in labels:
            raise ScenarioError(f"{where}[{i}]", spec,
                                f"is the same allocator as {where}[{labels[label]}] ({label})")
        labels[label] = i
    return tuple(specs)


def resolve_allocator(allocator: str | Allocator) -> Allocator:
    """An ``Allocator`` from a spec string (``"socp:cone=linearized"``) or an instance."""
    if isinstance(allocator, Allocator):
        return allocator
    if isinstance(allocator, str):
        return make_allocator(allocator)
    raise ScenarioError("allocator", allocator, "must be an allocator name or an Allocator")
