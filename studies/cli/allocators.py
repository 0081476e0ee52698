"""``squadlift allocators``: the built-in and plug-in allocators, their options, where each
comes from, and example specs.

A plug-in that cannot be used (it does not import, is no ``Allocator``, takes a built-in's
name) is listed with the reason on one line; it never hides the others.
"""

from __future__ import annotations

import argparse
import inspect
import textwrap
from collections.abc import Mapping
from typing import Any

from .options import EXIT_CODES, FORMATTER

EXAMPLE_SPECS: Mapping[str, tuple[str, ...]] = {
    "sqp": ("sqp", "sqp:tolerance=1e-6,max_iterations=100"),
    "socp": ("socp:cone=inscribed,backend=clarabel", "socp:cone=linearized",
             "socp:cone=linearized,passes=2",
             "socp:backend=cvxpy"),
    "qp": ("qp:backend=osqp", "qp:backend=daqp", "qp:backend=daqp,faces=16,cap=tent",
           "qp:backend=qpsolvers.proxqp"),
    "pinv": ("pinv",),
}
"""Example allocator specs that ``squadlift allocators`` prints (each one constructs)."""


def register(sub) -> None:
    """Add ``allocators`` to ``sub`` (the ``add_subparsers()`` of the ``squadlift`` parser)."""
    alc = sub.add_parser(
        "allocators", formatter_class=FORMATTER, epilog=EXIT_CODES,
        help="list the built-in and plug-in allocators, their options and example specs",
        description="List the built-in allocators and the plug-ins installed (entry-point "
        "group squadlift.allocators): their default labels, options, where each comes from, "
        "and example specs (NAME:option=value,...). A spec may also name a class, "
        "module:Class[:option=value,...].")
    alc.set_defaults(handler=cmd_allocators)


def option_text(value: Any) -> str:
    """A default as a spec writes it (``none``, ``true``, bare strings)."""
    if value is inspect.Parameter.empty:
        return "<required>"
    if value is None:
        return "none"
    if isinstance(value, bool):
        return str(value).lower()
    return str(value)


def _summary(cls: type) -> list[str]:
    """The first paragraph of the class's docstring (else its module's), wrapped."""
    import sys

    for doc in (cls.__doc__, getattr(sys.modules.get(cls.__module__), "__doc__", None)):
        paragraph = (doc or "").strip().split("\n\n")[0]
        if paragraph:
            return textwrap.wrap(" ".join(paragraph.replace("``", "").split()), 96,
                                 initial_indent="    ", subsequent_indent="    ")
    return []


def _describe(source: Any) -> list[str]:
    """The lines of one allocator; its last line says why when it cannot be used."""
    from allocation import AllocationError, make_allocator
    from allocation.plugins import constructor_options

    where = f"{source.origin}, {source.target}"
    if source.problem is not None:
        return [f"{source.name}  ({where}): {source.problem}"]
    try:
        cls = source.load()
        label = make_allocator(source.name).label
    except AllocationError as exc:
        return [f"{source.name}  ({where}): {exc}"]
    lines = [f"{source.name}  (default: {label}; {where})"]
    lines += _summary(cls)
    opts = constructor_options(cls)
    if opts:
        text = "options: " + ", ".join(f"{k}={option_text(v)}" for k, v in opts.items())
        lines += textwrap.wrap(text, 96, initial_indent="    ", subsequent_indent="        ",
                               break_on_hyphens=False)
    for spec in EXAMPLE_SPECS.get(source.name, (source.name,)):
        lines.append(f"    --allocator {spec}")
    return lines


def cmd_allocators(args: argparse.Namespace) -> int:
    from allocation.plugins import ENTRY_POINT_GROUP, builtin_sources, plugin_sources

    from ..loop.comparison import DEFAULT_ALLOCATORS

    print("built-in allocators:")
    for source in builtin_sources():
        print("\n".join(_describe(source)))
    plugins = plugin_sources()
    print(f"plug-in allocators (entry-point group {ENTRY_POINT_GROUP}):"
          + ("" if plugins else " none installed"))
    for source in plugins:
        print("\n".join(_describe(source)))
    print("any class: --allocator module:Class[:option=value,...] (an allocation.Allocator "
          "subclass)")
    print("compare's default set: " + " ".join(DEFAULT_ALLOCATORS))
    return 0
