"""The ``Allocator`` interface, and ``make_allocator`` (built-in names, plug-ins and
``module:Class`` specs: ``allocation.plugins``).

Every allocator answers the same ``solve(problem) -> Allocation`` call (as CASPR's
inverse-dynamics solvers answer ``resolve``), keeps its warm start and solver workspace
between calls (the paper starts each sample from the previous solution) and forgets them on
``reset()``. ``solve`` is a template: it times the whole call, applies the problem's exact
infeasibility test, calls the subclass's ``_solve``, and guarantees finite forces. When the
exact program has no answer and the problem asks for a prioritised wrench, it runs the
subclass's ``_least_residual`` phases (``allocation.priority``).
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .errors import AllocationError
from .plugins import REGISTRY, construct, find_source, is_class_path, plugin_sources
from .problem import AllocationProblem
from .result import Allocation, AllocationStatus, allocation
from .settle import settle


@dataclass(frozen=True)
class Outcome:
    """What a subclass's ``_solve`` hands back to ``Allocator.solve``.

    ``forces`` ``(n, 3)`` or ``None`` when the solver produced nothing usable.
    """

    forces: np.ndarray | None
    status: AllocationStatus
    iterations: int = 0
    message: str = ""
    cost: float = float("nan")


class Allocator(ABC):
    """Base class of every allocator. Subclasses implement ``_solve`` (and ``_reset``).

    Class attributes: ``name`` (registry name) and ``constraint_set``: which constraints the
    returned forces satisfy when ``found`` ("original" (12)-(13), "inscribed" cone,
    "linearized", "polyhedral" cone, or "equality" (10) only), besides (10), bounds and the
    active mask.
    """

    name: ClassVar[str] = "allocator"
    constraint_set: ClassVar[str] = "original"

    def __init__(self) -> None:
        self._previous: np.ndarray | None = None
        self._label: str | None = None

    # -- the interface ---------------------------------------------------------------------
    def solve(self, problem: AllocationProblem) -> Allocation:
        """Allocate rope forces for ``problem``; never raises for an infeasible wrench."""
        start = time.perf_counter()
        if not isinstance(problem, AllocationProblem):
            raise AllocationError("problem", type(problem).__name__,
                                  "must be an AllocationProblem")
        if self._previous is not None and self._previous.shape != (problem.n, 3):
            self.reset()
        reason = problem.infeasibility_certificate() if problem.defect is None else None
        if problem.defect is not None:
            outcome = Outcome(None, AllocationStatus.ILL_POSED, 0, problem.defect)
        elif reason is not None:
            outcome = Outcome(None, AllocationStatus.INFEASIBLE, 0, reason)
        else:
            outcome = _guarded(self._solve, problem)
        if problem.priority != "exact" and not outcome.status.found \
                and outcome.status is not AllocationStatus.ILL_POSED:
            # the closest wrench the hard constraints allow (allocation.priority)
            from .priority import prioritised

            closest = _guarded(lambda p: prioritised(self, p, outcome), problem)
            outcome = closest if closest.forces is not None else Outcome(
                None, outcome.status, outcome.iterations + closest.iterations,
                f"{outcome.message}; no prioritised wrench: {closest.message}")
        forces = outcome.forces
        status = outcome.status
        message = outcome.message
        objective = math.nan
        if forces is not None:
            forces = np.asarray(forces, dtype=float)
            if forces.shape != (problem.n, 3):
                raise AllocationError("forces", forces, f"from {self.label} have shape "
                                      f"{forces.shape}, expected ({problem.n}, 3)")
            # masked copy, finite check and objective (14) in one compiled pass
            out = np.empty((problem.n, 3))
            objective = settle(forces, problem.mask, out)
            if objective != objective:
                forces, status = None, AllocationStatus.FAILED
                message = ((message + "; " if message else "")
                           + "solver returned non-finite forces")
            else:
                forces = out
                if status.usable:
                    self._previous = out.copy()
        if forces is None:
            forces = self.fallback(problem)
            objective = problem.objective(forces)
        forces.setflags(write=False)
        result = allocation(forces, status, objective, outcome.cost, math.nan,
                            int(outcome.iterations), message, self.label, problem)
        result.__dict__["solve_time"] = time.perf_counter() - start  # the answer built too
        return result

    def reset(self) -> None:
        """Forget the warm start and any solver workspace that depends on the problem size."""
        self._previous = None
        self._reset()

    def fallback(self, problem: AllocationProblem) -> np.ndarray:
        """Finite forces to fly on when no solution was found: the last good solution with
        out-of-service ropes zeroed, or zeros ``(n, 3)``."""
        if self._previous is None:
            return np.zeros((problem.n, 3))
        return np.where(problem.mask[:, None], self._previous, 0.0)

    @property
    def previous(self) -> np.ndarray | None:
        """The last solution found ``(n, 3)`` (the warm start), or ``None``."""
        return self._previous

    @property
    def label(self) -> str:
        """``name`` plus the options that tell variants apart, e.g. ``qp:backend=daqp``."""
        if self._label is None:  # options are fixed at construction: build it once
            opts = self.options()
            self._label = self.name + (
                ":" + ",".join(f"{k}={v}" for k, v in opts.items()) if opts else "")
        return self._label

    def options(self) -> dict[str, Any]:
        """The options that define this allocator (for labels, manifests and run ids)."""
        return {}

    # -- for subclasses --------------------------------------------------------------------
    @abstractmethod
    def _solve(self, problem: AllocationProblem) -> Outcome:
        """Solve ``problem``; read the solver's status code into an ``Outcome``."""

    def _reset(self) -> None:  # noqa: B027 - optional hook
        """Drop solver workspaces (override when the allocator keeps one)."""

    def _least_residual(self, problem: AllocationProblem, force: np.ndarray | None,
                        start: np.ndarray | None) -> Outcome:
        """The residual phase of a prioritised wrench (``allocation.priority``).

        With ``force`` ``None``: forces that keep every hard constraint of this allocator
        and minimise ``|sum F_i - f|``. With ``force`` ``(3,)``: forces with
        ``sum F_i = force`` that minimise ``|sum (R p_i) x F_i - tau|``; ``start``
        ``(n, 3)`` is the force phase's answer (it meets that equality). Allocators
        override it; this default has none (``FAILED``).
        """
        return Outcome(None, AllocationStatus.FAILED, 0,
                       f"{self.name} has no prioritised wrench")


def _guarded(call: Any, problem: AllocationProblem) -> Outcome:
    """``call(problem)``; a solver's own exception never leaks through the abstraction."""
    try:
        return call(problem)
    except AllocationError:
        raise
    except (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError) as exc:
        return Outcome(None, AllocationStatus.FAILED, 0, f"{type(exc).__name__}: {exc}")


def available_allocators(plugins: bool = False) -> list[str]:
    """Names accepted by ``make_allocator``: the built-in ones, and with ``plugins`` the
    usable entry points of ``allocation.plugins.ENTRY_POINT_GROUP`` too (not imported)."""
    names = set(REGISTRY)
    if plugins:
        names.update(s.name for s in plugin_sources() if s.problem is None)
    return sorted(names)


def make_allocator(name: str, **options: Any) -> Allocator:
    """An allocator from its spec and options, e.g. ``make_allocator("qp", backend="daqp")``.

    ``name`` is a built-in name, a plug-in's entry-point name or a ``module:Class`` path
    (``allocation.plugins``), optionally followed by options after a colon, as in
    ``"qp:backend=daqp"`` or ``"mypkg.alloc:MyAllocator:weight=0.1"`` (``parse_spec``);
    keyword ``options`` win over the spec's. A plug-in's allocator is labelled by the name it
    was made by.

    Raises
    ------
    AllocationError
        For a bad option; ``allocation.plugins.PluginError`` (a subclass) for a name that is
        unknown or a plug-in that cannot be imported, is no ``Allocator`` or refuses its
        options, with one line naming it.
    """
    spec = name
    if ":" in name:
        name, parsed = parse_spec(name)
        options = {**parsed, **options}
    source = find_source(name)
    cls = source.load()
    allocator = construct(cls, source, spec, options)
    if not source.builtin and allocator.name != name:
        allocator.name = name  # the label names the allocator as the spec did
        allocator._label = None
    return allocator


def parse_spec(spec: str) -> tuple[str, dict[str, Any]]:
    """``"socp:cone=linearized,backend=cvxpy"`` -> ``("socp", {"cone": ..., ...})``.

    A spec that starts with a ``module:Class`` path (anything but a built-in name followed
    by an identifier) keeps it as the name: ``"mypkg.alloc:MyAllocator:weight=0.1"`` ->
    ``("mypkg.alloc:MyAllocator", {"weight": 0.1})``. Values are read as int, float, bool
    (``true``/``false``) or None (``none``/``null``) when they look like one.
    """
    name, _, rest = spec.partition(":")
    head, colon, tail = rest.partition(":")
    if name.strip() not in REGISTRY and is_class_path(f"{name.strip()}:{head.strip()}"):
        name, rest = f"{name.strip()}:{head.strip()}", tail if colon else ""
    options: dict[str, Any] = {}
    for item in filter(None, (part.strip() for part in rest.split(","))):
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise AllocationError("allocator", spec, f"option {item!r} is not key=value")
        if key.strip() in options:
            raise AllocationError("allocator", spec, f"gives option {key.strip()!r} twice")
        options[key.strip()] = _literal(value.strip())
    return name.strip(), options


def _literal(text: str) -> Any:
    lowered = text.lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    if lowered in ("none", "null"):
        return None
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text
