"""Where allocator classes come from: the built-in ones, plug-ins, and ``module:Class`` paths.

An allocator spec names a class in one of three ways (``make_allocator`` resolves it, in
this order):

1. a built-in name (``REGISTRY``: ``sqp``, ``socp``, ``qp``, ``pinv``);
2. a plug-in name: an entry point of the group ``squadlift.allocators`` in any installed
   distribution's metadata, ``name = "module:Class"`` (the ecosystem's convention, read with
   ``importlib.metadata``, so a ``pip install`` is all it takes);
3. a class path ``module:Class`` written in the spec itself (``mypkg.alloc:MyAllocator``).

Options follow after one more colon: ``smooth:weight=0.1``, ``mypkg.alloc:MyAllocator:
weight=0.1``. Built-in names are reserved: a plug-in registering one is ignored (and listed
as such), so no installed package can change what ``socp`` means. Everything that goes
wrong with a plug-in (no such name, a module that does not import, a missing attribute, a
class that is not an ``Allocator``, options it refuses) is one ``PluginError`` naming the
spec, one line; the built-in allocators never depend on any plug-in being importable.
Nothing is cached: each call reads the installed metadata afresh (about 15 ms), so worker
processes (process pools, Dask) resolve a spec exactly as the parent did.
"""

from __future__ import annotations

import importlib
import inspect
import re
from dataclasses import dataclass
from importlib import metadata
from typing import Any

from .errors import AllocationError

ENTRY_POINT_GROUP = "squadlift.allocators"
"""The entry-point group that plug-in distributions register their allocators in."""

REGISTRY: dict[str, str] = {
    "sqp": "allocation.sqp:SQPAllocator",
    "socp": "allocation.socp:SOCPAllocator",
    "qp": "allocation.qp:QPAllocator",
    "pinv": "allocation.pinv:PinvAllocator",
}
"""Built-in allocator name -> ``module:Class``; imported on first use (cvxpy is slow)."""

_DOTTED = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")


class PluginError(AllocationError):
    """An allocator spec that names no usable class: unknown, not importable, not an
    ``Allocator``, or refusing its options (``field`` is ``allocator``, ``value`` the spec)."""


@dataclass(frozen=True)
class AllocatorSource:
    """One allocator class that a spec can name, and where it comes from.

    - ``name``: what a spec writes (``socp``, ``smooth``, or ``module:Class``);
    - ``target``: ``module:Class``;
    - ``origin``: ``"built-in"``, ``"plug-in <distribution> <version>"`` or ``"class path"``;
    - ``problem``: why it cannot be used (a shadowed or malformed entry point), or ``None``.
    """

    name: str
    target: str
    origin: str
    problem: str | None = None

    @property
    def builtin(self) -> bool:
        return self.origin == "built-in"

    def load(self) -> type:
        """The class (imported now); ``PluginError`` with one line when that fails."""
        return load_class(self.target, self.name)


def is_class_path(text: str) -> bool:
    """Whether ``text`` reads ``module:Class`` (dotted identifiers on both sides)."""
    module, sep, attr = text.partition(":")
    return bool(sep) and bool(_DOTTED.match(module)) and bool(_DOTTED.match(attr))


def plugin_sources() -> list[AllocatorSource]:
    """Every entry point of ``ENTRY_POINT_GROUP`` installed, sorted by name; a plug-in with a
    built-in's name, a malformed value, or a name given by two distributions carries its
    ``problem`` (nothing is imported here)."""
    found: list[AllocatorSource] = []
    seen: dict[str, int] = {}
    for point in metadata.entry_points(group=ENTRY_POINT_GROUP):
        dist = getattr(point, "dist", None)
        origin = "plug-in " + (f"{dist.name} {dist.version}" if dist is not None
                               else "(unknown distribution)")
        problem = None
        if point.name in REGISTRY:
            problem = f"ignored: {point.name!r} is a built-in allocator's name"
        elif not is_class_path(point.value):
            problem = f"entry point value {point.value!r} is not module:Class"
        elif point.name in seen:
            problem = (f"ignored: {point.name!r} is also registered by "
                       f"{found[seen[point.name]].origin}")
        if point.name not in seen:
            seen[point.name] = len(found)
        found.append(AllocatorSource(point.name, point.value, origin, problem))
    return sorted(found, key=lambda s: (s.name, s.problem is not None))


def builtin_sources() -> list[AllocatorSource]:
    """The built-in allocators, sorted by name."""
    return [AllocatorSource(name, REGISTRY[name], "built-in") for name in sorted(REGISTRY)]


def find_source(name: str) -> AllocatorSource:
    """The source a spec's ``name`` resolves to (built-in, plug-in, class path), or a
    ``PluginError`` listing the names available."""
    if name in REGISTRY:
        return AllocatorSource(name, REGISTRY[name], "built-in")
    plugins = plugin_sources()
    for source in plugins:
        if source.name == name and source.problem is None:
            return source
    if is_class_path(name):
        return AllocatorSource(name, name, "class path")
    usable = [s.name for s in plugins if s.problem is None]
    broken = [s for s in plugins if s.name == name]
    if broken:
        raise PluginError("allocator", name, f"plug-in {broken[0].origin}: {broken[0].problem}")
    listed = ", ".join(sorted(REGISTRY))
    if usable:
        listed += "; plug-ins: " + ", ".join(sorted(set(usable)))
    raise PluginError("allocator", name, f"unknown allocator; available: {listed} (or a "
                                          "module:Class path)")


def load_class(target: str, spec: str) -> type:
    """Import ``target`` (``module:Class``) and check it is an ``Allocator`` subclass;
    every failure is one ``PluginError`` naming ``spec``."""
    from .base import Allocator

    module_name, _, attr = target.partition(":")
    try:
        obj: Any = importlib.import_module(module_name)
    except Exception as exc:  # noqa: BLE001 - any import failure of foreign code is one line
        raise PluginError("allocator", spec,
                          f"module {module_name!r} does not import: {one_line(exc)}") from exc
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise PluginError("allocator", spec, f"module {module_name!r} has no {attr!r}")
        obj = getattr(obj, part)
    if not (inspect.isclass(obj) and issubclass(obj, Allocator)):
        raise PluginError("allocator", spec, f"{target} is not a subclass of "
                                             "allocation.Allocator")
    if inspect.isabstract(obj):
        missing = ", ".join(sorted(obj.__abstractmethods__))
        raise PluginError("allocator", spec, f"{target} is abstract (does not implement "
                                             f"{missing})")
    return obj


def construct(cls: type, source: AllocatorSource, spec: str, options: dict[str, Any]) -> Any:
    """``cls(**options)``; a refused option is an ``AllocationError`` naming the spec (for a
    plug-in, any exception its constructor raises is one)."""
    try:
        return cls(**options)
    except AllocationError:
        raise
    except TypeError as exc:
        raise AllocationError(f"{source.name} options", options, one_line(exc)) from exc
    except Exception as exc:
        if source.builtin:
            raise
        raise PluginError("allocator", spec, f"{source.target} refused its options "
                                             f"{options}: {one_line(exc)}") from exc


def one_line(exc: BaseException) -> str:
    """``Type: message`` on one line."""
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def constructor_options(cls: type) -> dict[str, Any]:
    """The keyword options of ``cls``'s constructor and their defaults (``inspect.empty``
    when required), following ``**kwargs`` to the base classes' constructors."""
    options: dict[str, Any] = {}
    for klass in cls.__mro__:
        init = klass.__dict__.get("__init__")
        if init is None:
            continue
        try:
            params = inspect.signature(init).parameters
        except (TypeError, ValueError):
            break
        more = False
        for name, param in list(params.items())[1:]:
            if param.kind is inspect.Parameter.VAR_KEYWORD:
                more = True
            elif param.kind is not inspect.Parameter.VAR_POSITIONAL:
                options.setdefault(name, param.default)
        if not more:
            break
    return options
