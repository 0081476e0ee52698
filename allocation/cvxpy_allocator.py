"""``CvxpyAllocator``: a new formulation in a few lines of cvxpy, with everything else done.

A subclass writes only its variables, objective and constraints, against the cvxpy
``Parameters`` this base keeps up to date (tie-point arms and the matrix of (10), the
wrench, the sphere data of (12), the inscribed cones, the bounds, the active mask, the
previous forces, the tie-break)::

    class MinimumForce(CvxpyAllocator):
        name = "minimum-force"
        constraint_set = "inscribed"

        def formulate(self, p):
            forces = cp.Variable((p.n, 3))
            objective = cp.sum(cp.norm(forces, axis=1))                       # (14)
            return Formulation(forces, objective, p.inscribed_program(forces))

The base provides, for every subclass:

- the Problem built and checked to be DPP (cvxpy's disciplined parametrised programming)
  ONCE per number of ropes (and ``variant``; ``builds`` counts it), so a sample costs a
  parameter update and a solve, never a re-compilation (a formulation that is not DPP, or
  whose ``forces`` are not ``(n, 3)``, is an ``AllocationError`` naming it);
- parameter values per sample, only those the Problem uses (the inscribed cones are
  computed only when it names them);
- the warm start: each Problem's solver is kept and updated (``warm_start=True``), so the
  solvers that warm-start (OSQP, SCS, ...) start from the last answer; ``reset()`` drops
  it, after which the answers are those of a new allocator;
- any installed cvxpy solver by name (``solver="SCS"``; Clarabel by default), with
  ``solver_options``;
- the solver's status read into ``AllocationStatus`` (Clarabel's own status text when the
  solver is Clarabel, cvxpy's status otherwise); a solver exception is ``failed``;
- the problem's exact infeasibility certificate before any solve, finite forces, the
  fallback, out-of-service ropes at exactly zero and the timing (``Allocator.solve``,
  ``last_timing``);
- the ``constraint_set`` label (a class attribute, ``"inscribed"`` by default) and a
  ``label`` listing every constructor option that differs from its default;
- the residual check of (10): an answer the solver calls found but that misses the wrench
  by more than ``equality_tolerance`` (relative to the largest wrench component, at least
  1) is ``failed``, with the miss in the message.

Forces are in N unless a subclass overrides ``scale``: then the Problem is solved for
``F / scale`` and every force-valued parameter (wrench, bounds, previous forces,
``tie_break``) comes divided by it (the built-in ``socp`` subclass does this; data of order
one suit interior-point solvers). ``Allocation.cost`` is the Problem's value times
``scale``. ``Parameters``, ``Formulation``, ``Program`` and ``ProgramAnswer`` are defined in
``allocation.cvxpy_program`` (and importable from here).
"""

from __future__ import annotations

import inspect
import time
import warnings
from abc import abstractmethod
from collections.abc import Mapping
from typing import Any

import cvxpy as cp
import numpy as np

from .base import Allocator, Outcome
from .cones import inscribed_cones
from .cvxpy_program import (
    CVXPY_STATUS,
    SOLVER_ERROR,
    Formulation,
    Parameters,
    Program,
    ProgramAnswer,
    equality_matrix,
    solver_status,
)
from .errors import AllocationError
from .plugins import constructor_options
from .problem import AllocationProblem
from .result import AllocationStatus
from .statuses import CLARABEL_STATUS


class CvxpyAllocator(Allocator):
    """Base class of allocators written in cvxpy (module docstring: what it provides).

    Subclasses implement ``formulate`` and may override ``update`` (their own Parameters),
    ``scale`` and ``variant``; their constructor passes ``solver``, ``solver_options`` and
    ``equality_tolerance`` on (``**kwargs`` is enough).

    Parameters
    ----------
    solver : str
        An installed cvxpy solver's name, any case (``"CLARABEL"``, ``"SCS"``, ``"ECOS"``,
        ...; ``cvxpy.installed_solvers()``).
    solver_options : mapping or None
        Keyword options handed to that solver on every solve.
    equality_tolerance : float
        In ``(0, 1)``: an answer whose residual of (10) exceeds this times
        ``max(1, max |wrench|)`` is ``failed``.

    Raises
    ------
    AllocationError
        For an unknown solver or a tolerance out of range, naming it.
    """

    name = "cvxpy"
    constraint_set = "inscribed"

    def __new__(cls, *args: Any, **kwargs: Any) -> CvxpyAllocator:
        self = super().__new__(cls)
        self._arguments = _given_arguments(cls, args, kwargs)
        return self

    def __init__(self, solver: str = "CLARABEL", solver_options: Mapping[str, Any] | None = None,
                 equality_tolerance: float = 1e-6):
        super().__init__()
        if not isinstance(solver, str) or solver.upper() not in cp.installed_solvers():
            raise AllocationError("solver", solver, "must be an installed cvxpy solver: "
                                  + ", ".join(sorted(cp.installed_solvers())))
        if solver_options is not None and not isinstance(solver_options, Mapping):
            raise AllocationError("solver_options", solver_options, "must be a mapping")
        if isinstance(equality_tolerance, bool) or not isinstance(
                equality_tolerance, (int, float)) or not 0.0 < equality_tolerance < 1.0:
            raise AllocationError("equality_tolerance", equality_tolerance,
                                  "must be a number in (0, 1)")
        self.solver = solver.upper()
        self.solver_options = dict(solver_options or {})
        self.equality_tolerance = float(equality_tolerance)
        self.builds = 0
        self._programs: dict[tuple[int, Any], Program] = {}
        self._last: Program | None = None
        self._timing: dict[str, float] = {}

    # -- for subclasses --------------------------------------------------------------------
    @abstractmethod
    def formulate(self, p: Parameters) -> Formulation:
        """The Problem for ``p.n`` ropes: variables, objective and constraints in cvxpy,
        written against ``p`` (and the subclass's own Parameters). Called once per size
        and ``variant``."""

    def update(self, problem: AllocationProblem, formulation: Formulation,
               data: Any = None) -> None:
        """Set the subclass's own Parameters in ``formulation.parameters`` for ``problem``
        (``data``: what the caller of ``solve_program`` passed); the base's are set."""

    def scale(self, problem: AllocationProblem) -> float:
        """N per unit of the Problem's forces for ``problem`` (default 1: forces in N)."""
        return 1.0

    def variant(self, problem: AllocationProblem) -> Any:
        """Which of several Problems ``_solve`` uses for ``problem`` (hashable; ``None``)."""
        return None

    # -- what the base provides ------------------------------------------------------------
    def options(self) -> dict[str, Any]:
        """Every constructor option given that differs from its default, in the
        constructor's order (``solver`` in lower case)."""
        defaults = constructor_options(type(self))
        given = getattr(self, "_arguments", {})
        out: dict[str, Any] = {}
        for key, default in defaults.items():
            if key not in given:
                continue
            value = given[key]
            if key == "solver" and isinstance(value, str):
                value, default = value.lower(), str(default).lower()
            if not _same(value, default):
                out[key] = value
        return out

    @property
    def last_problem(self) -> cp.Problem | None:
        """The cvxpy Problem solved last, or ``None``."""
        return None if self._last is None else self._last.problem

    @property
    def last_timing(self) -> dict[str, float]:
        """Seconds spent in the last ``solve_program``: ``build`` (0 when the Problem was
        compiled before), ``parameters`` (setting values) and ``solve`` (cvxpy and the
        solver, the first solve of a Problem including its compilation)."""
        return dict(self._timing)

    def program(self, n: int, variant: Any = None) -> Program:
        """The compiled Problem for ``n`` ropes and ``variant``, built on first use."""
        key = (n, variant)
        program = self._programs.get(key)
        if program is not None:
            return program
        if any(k[0] != n for k in self._programs):
            self._programs = {}  # a new size: the old ones will not come back soon
        params = Parameters.create(n, variant)
        formulation = self.formulate(params)
        what = f"{type(self).__name__}.formulate"
        if not isinstance(formulation, Formulation):
            raise AllocationError(what, type(formulation).__name__, "must return a Formulation")
        forces = formulation.forces
        if not isinstance(forces, cp.Expression) or forces.shape != (n, 3):
            raise AllocationError(f"{what} forces", getattr(forces, "shape", forces),
                                  f"must be a cvxpy expression of shape ({n}, 3)")
        objective = formulation.objective
        if not isinstance(objective, cp.Minimize):
            objective = cp.Minimize(objective)
        problem = cp.Problem(objective, list(formulation.constraints))
        if not problem.is_dcp(dpp=True):
            raise AllocationError(what, type(self).__name__,
                                  "is not DPP (cvxpy's disciplined parametrised programming)"
                                  ": multiply Parameters only with Parameter-free terms")
        named = params.named()
        ids = {par.id for par in problem.parameters()}
        used = frozenset(k for k, par in named.items() if par.id in ids)
        program = self._programs[key] = Program(params, formulation, problem, used)
        self.builds += 1
        return program

    def solve_program(self, problem: AllocationProblem, variant: Any = None, data: Any = None,
                      solver_options: Mapping[str, Any] | None = None) -> ProgramAnswer:
        """Set the Parameters for ``problem``, solve the Problem of ``variant`` and read the
        answer (never raises for a solver breakdown: ``status`` says it)."""
        start = time.perf_counter()
        built = self.builds
        program = self.program(problem.n, variant)
        built_at = time.perf_counter()
        scale = float(self.scale(problem))
        self._set(program, problem, scale)
        self.update(problem, program.formulation, data)
        set_at = time.perf_counter()
        options = {**self.solver_options, **(solver_options or {})}
        error = None
        cvx = program.problem
        try:
            with warnings.catch_warnings():
                # cvxpy warns on inaccurate answers; the status is read below
                warnings.simplefilter("ignore", UserWarning)
                cvx.solve(solver=self.solver, warm_start=not program.fresh, **options)
        except cp.error.SolverError as exc:
            error = " ".join(str(exc).split())
        solved_at = time.perf_counter()
        program.fresh = False
        self._last = program
        self._timing = {"build": built_at - start if self.builds > built else 0.0,
                        "parameters": set_at - built_at, "solve": solved_at - set_at}
        if error is not None:
            return ProgramAnswer(None, SOLVER_ERROR, 0, float("nan"), solved_at - set_at,
                                 program, scale, error)
        stats = cvx.solver_stats
        iterations = int(getattr(stats, "num_iters", 0) or 0)
        value = cvx.value
        value = float(value) * scale if value is not None and np.isfinite(value) else float(
            "nan")
        raw = program.formulation.forces.value
        forces = None if raw is None else np.asarray(raw, dtype=float).reshape(
            problem.n, 3) * scale
        return ProgramAnswer(forces, solver_status(cvx, self.solver), iterations, value,
                             solved_at - set_at, program, scale)

    def status_of(self, answer: ProgramAnswer) -> AllocationStatus:
        """``answer.status`` read into ``AllocationStatus`` (``CLARABEL_STATUS`` for
        Clarabel's own text, ``CVXPY_STATUS`` otherwise)."""
        text = answer.status.split(" ")[0]
        if text in CLARABEL_STATUS:
            return CLARABEL_STATUS[text]
        return CVXPY_STATUS.get(text, AllocationStatus.FAILED)

    def equality_miss(self, problem: AllocationProblem, forces: np.ndarray) -> float | None:
        """The largest residual of (10) of ``forces`` ``(n, 3)`` (ropes out of service
        zeroed) when it exceeds ``equality_tolerance * max(1, max |wrench|)``, else
        ``None``."""
        forces = np.where(problem.mask[:, None], forces, 0.0)
        miss = float(np.abs(problem.residual(forces)).max())
        limit = self.equality_tolerance * max(1.0, float(np.abs(problem.wrench).max()))
        return miss if miss > limit else None

    def _solve(self, problem: AllocationProblem) -> Outcome:
        answer = self.solve_program(problem, self.variant(problem))
        status = self.status_of(answer)
        text = f"cvxpy/{self.solver} {answer.status} after {answer.iterations} iterations"
        if answer.error:
            text += f": {answer.error}"
        forces = answer.forces
        if status.found and (forces is None or not np.all(np.isfinite(forces))):
            status, text = AllocationStatus.FAILED, text + "; no finite forces"
        if status.found:
            miss = self.equality_miss(problem, forces)
            if miss is not None:
                status = AllocationStatus.FAILED
                text += (f"; the answer misses (10) by {miss:.3g} (equality_tolerance "
                         f"{self.equality_tolerance:g})")
        return Outcome(forces if status.found else None, status, answer.iterations, text,
                       cost=answer.value)

    def _reset(self) -> None:
        """Drop every Problem's solver state and variable values (the compilations stay)."""
        for program in self._programs.values():
            program.fresh = True
            for var in program.problem.variables():
                var.value = None

    def _set(self, program: Program, problem: AllocationProblem, scale: float) -> None:
        used, p = program.used, program.parameters
        mask = problem.mask
        col = mask.astype(float)
        values: dict[str, Any] = {}
        if "arms" in used:
            values["arms"] = problem.arms
        if "equality" in used:
            values["equality"] = equality_matrix(problem.arms, col)
        if "wrench" in used:
            values["wrench"] = problem.wrench / scale
        if "axes" in used:
            values["axes"] = problem.axes / problem.axis_norms[:, None]
        if "sphere_ratio" in used:
            values["sphere_ratio"] = problem.sphere_radius / problem.axis_norms
        if "cone_axes" in used or "cone_cos" in used:
            cones = inscribed_cones(problem)
            values["cone_axes"] = cones.axes
            values["cone_cos"] = np.cos(cones.half_angles)
        if "bound_gain" in used or "bound_value" in used:
            bounded = np.isfinite(problem.bounds) & mask
            values["bound_gain"] = bounded.astype(float)
            values["bound_value"] = np.where(bounded, problem.bounds / scale, 1.0)
        values["active"] = col
        values["inactive"] = (~mask).astype(float)
        previous = self.previous
        has = previous is not None and previous.shape == (problem.n, 3)
        values["previous"] = previous / scale if has else np.zeros((problem.n, 3))
        values["has_previous"] = 1.0 if has else 0.0
        values["tie_break"] = problem.tie_break * scale
        values["scale"] = scale
        slope = problem.carrier_slope
        values["carrier_on"] = 0.0 if slope is None else 1.0
        values["carrier_slope"] = 0.0 if slope is None else slope
        values["carrier_offset"] = 0.0 if slope is None else slope * problem.carrier_lift / scale
        for key, value in values.items():
            if key in used:
                getattr(p, key).value = value


def _given_arguments(cls: type, args: tuple, kwargs: dict[str, Any]) -> dict[str, Any]:
    """The constructor arguments given, by name (``**kwargs`` flattened); empty when they
    do not bind (the constructor then raises its own error)."""
    try:
        bound = inspect.signature(cls.__init__).bind(None, *args, **kwargs)
    except TypeError:
        return {}
    out: dict[str, Any] = {}
    params = inspect.signature(cls.__init__).parameters
    for key, value in list(bound.arguments.items())[1:]:
        if params[key].kind is inspect.Parameter.VAR_KEYWORD:
            out.update(value)
        elif params[key].kind is not inspect.Parameter.VAR_POSITIONAL:
            out[key] = value
    return out


def _same(a: Any, b: Any) -> bool:
    try:
        return bool(a == b) and type(a) is type(b) or (
            isinstance(a, (int, float)) and isinstance(b, (int, float))
            and not isinstance(a, bool) and not isinstance(b, bool) and a == b)
    except (TypeError, ValueError):
        return False


# the program's names were defined here; importable from here still
__all__ = ["CVXPY_STATUS", "SOLVER_ERROR", "CvxpyAllocator", "Formulation", "Parameters",
           "Program", "ProgramAnswer", "equality_matrix", "solver_status"]
