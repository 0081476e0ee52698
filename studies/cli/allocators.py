"""``squadlift allocators``: the available allocators, their default labels and example specs."""

from __future__ import annotations

import argparse
from collections.abc import Mapping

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
        help="list the allocators and example specs",
        description="List the available allocators, their default labels and example specs "
        "(NAME:option=value,...).")
    alc.set_defaults(handler=cmd_allocators)


def cmd_allocators(args: argparse.Namespace) -> int:
    import importlib

    from allocation import available_allocators, make_allocator
    from allocation.base import REGISTRY

    from ..loop.comparison import DEFAULT_ALLOCATORS

    for name in available_allocators():
        module = importlib.import_module(REGISTRY[name].split(":")[0])
        doc = (module.__doc__ or "").strip().splitlines()
        line = doc[0].replace("``", "") if doc else ""
        print(f"{name}  (default: {make_allocator(name).label})")
        if line:
            print(f"    {line}")
        for spec in EXAMPLE_SPECS.get(name, ()):
            print(f"    --allocator {spec}")
    print("compare's default set: " + " ".join(DEFAULT_ALLOCATORS))
    return 0
