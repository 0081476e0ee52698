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
``scale``.
"""

from __future__ import annotations

import inspect
import time
import warnings
from abc import abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Any

import cvxpy as cp
import numpy as np

from .base import Allocator, Outcome
from .cones import inscribed_cones
from .errors import AllocationError
from .plugins import constructor_options
from .problem import AllocationProblem
from .result import AllocationStatus
from .statuses import CLARABEL_STATUS

CVXPY_STATUS: Mapping[str, AllocationStatus] = MappingProxyType({
    cp.OPTIMAL: AllocationStatus.OPTIMAL,
    cp.OPTIMAL_INACCURATE: AllocationStatus.INACCURATE,
    cp.INFEASIBLE: AllocationStatus.INFEASIBLE,
    cp.INFEASIBLE_INACCURATE: AllocationStatus.INFEASIBLE,
    cp.UNBOUNDED: AllocationStatus.FAILED,
    cp.UNBOUNDED_INACCURATE: AllocationStatus.FAILED,
    cp.USER_LIMIT: AllocationStatus.FAILED,
    cp.SOLVER_ERROR: AllocationStatus.FAILED,
})
"""cvxpy's status -> ``AllocationStatus`` (solvers other than Clarabel); unlisted: ``FAILED``."""

SOLVER_ERROR = "solver_error"
"""The status text of a solve that raised (``cp.error.SolverError``)."""


@dataclass(frozen=True)
class Parameters:
    """The cvxpy Parameters a formulation is written against, for ``n`` ropes.

    Force-valued ones are in units of ``scale`` N (``CvxpyAllocator.scale``; 1 unless the
    subclass overrides it); ``forces`` below means the formulation's ``(n, 3)`` expression.

    - ``arms`` ``(n, 3)``: ``R p_i`` (m), the torque arms of (10);
    - ``equality`` ``(6, 3n)``: ``A`` of (10), columns of out-of-service ropes zeroed:
      ``equality @ cp.vec(forces, order="C") == wrench``;
    - ``wrench`` ``(6,)``: ``(f, tau)``;
    - ``axes`` ``(n, 3)``: unit ``a_i / |a_i|``; ``sphere_ratio`` ``(n,)`` ``>= 0``:
      ``r / |a_i|``. (12) reads ``sphere_ratio_i |F_i| <= |axes_i x F_i|`` (non-convex);
    - ``cone_axes`` ``(n, 3)``, ``cone_cos`` ``(n,)`` ``>= 0``: the largest circular cone
      inside (12)-(13), ``cone_cos_i |F_i| <= cone_axes_i . F_i``
      (``allocation.cones.inscribed_cones``);
    - ``bound_gain``, ``bound_value`` ``(n,)`` ``>= 0``: ``bound_gain_i |F_i| <=
      bound_value_i`` is the force bound (``1, max_force_i`` where bounded, ``0, 1``
      elsewhere and for ropes out of service);
    - ``active``, ``inactive`` ``(n,)`` ``>= 0``: 1 for ropes in service (resp. out of
      service), else 0; (13) reads ``active_i F_iz >= -inactive_i``;
    - ``previous`` ``(n, 3)``: the last answer found (the warm start), zeros when none;
      ``has_previous`` ``>= 0``: 1 when there is one, else 0 (``change`` uses both);
    - ``tie_break`` ``>= 0``: the problem's tie-break weight times ``scale`` (the term
      ``tie_break / 2 * cp.sum_squares(forces)`` is the problem's, in scaled units);
    - ``scale`` ``> 0``: N per unit of force;
    - ``variant``: the key the subclass asked this Problem for (``None`` by default).
    """

    n: int
    arms: cp.Parameter
    equality: cp.Parameter
    wrench: cp.Parameter
    axes: cp.Parameter
    sphere_ratio: cp.Parameter
    cone_axes: cp.Parameter
    cone_cos: cp.Parameter
    bound_gain: cp.Parameter
    bound_value: cp.Parameter
    active: cp.Parameter
    inactive: cp.Parameter
    previous: cp.Parameter
    has_previous: cp.Parameter
    tie_break: cp.Parameter
    scale: cp.Parameter
    variant: Any = None

    @classmethod
    def create(cls, n: int, variant: Any = None) -> Parameters:
        """Fresh Parameters for ``n`` ropes."""
        def par(name: str, shape: tuple[int, ...] = (), **sign: bool) -> cp.Parameter:
            return cp.Parameter(shape, name=name, **sign)

        return cls(
            n=n, arms=par("arms", (n, 3)), equality=par("equality_matrix", (6, 3 * n)),
            wrench=par("wrench", (6,)), axes=par("axes", (n, 3)),
            sphere_ratio=par("sphere_ratio", (n,), nonneg=True),
            cone_axes=par("cone_axes", (n, 3)), cone_cos=par("cone_cos", (n,), nonneg=True),
            bound_gain=par("bound_gain", (n,), nonneg=True),
            bound_value=par("bound_value", (n,), nonneg=True),
            active=par("active", (n,), nonneg=True), inactive=par("inactive", (n,), nonneg=True),
            previous=par("previous", (n, 3)), has_previous=par("has_previous", nonneg=True),
            tie_break=par("tie_break", nonneg=True), scale=par("scale", pos=True),
            variant=variant)

    def named(self) -> dict[str, cp.Parameter]:
        """Every Parameter by its field name."""
        return {f.name: getattr(self, f.name) for f in fields(self)
                if isinstance(getattr(self, f.name), cp.Parameter)}

    def change(self, forces: cp.Expression) -> cp.Expression:
        """``forces - previous`` ``(n, 3)`` when there is a previous answer, else 0: the
        change from the last step, in a DPP form (``cp.sum_squares(p.change(F))`` is a
        penalty on it that is off on the first sample and after ``reset``)."""
        return cp.multiply(self.has_previous, forces) - self.previous

    # -- the usual constraints, written once ----------------------------------------------
    def equality_constraint(self, forces: cp.Expression) -> cp.Constraint:
        """(10): ``sum F_i = f``, ``sum (R p_i) x F_i = tau`` (ropes in service)."""
        return self.equality @ cp.vec(forces, order="C") == self.wrench

    def upward_constraint(self, forces: cp.Expression) -> cp.Constraint:
        """(13): ``F_iz >= 0`` for ropes in service."""
        return cp.multiply(self.active, forces[:, 2]) >= -self.inactive

    def bound_constraint(self, forces: cp.Expression) -> cp.Constraint:
        """``|F_i| <= max_force_i`` where bounded."""
        return cp.multiply(self.bound_gain, cp.norm(forces, 2, axis=1)) <= self.bound_value

    def inscribed_constraint(self, forces: cp.Expression) -> cp.Constraint:
        """Each force in its rope's inscribed cone, a convex inner approximation of (12)."""
        return (cp.multiply(self.cone_cos, cp.norm(forces, 2, axis=1))
                <= cp.sum(cp.multiply(self.cone_axes, forces), axis=1))

    def inscribed_program(self, forces: cp.Expression) -> list[cp.Constraint]:
        """(10), (13), the bounds and the inscribed cones: the constraints of
        ``socp:cone=inscribed``, whose answers meet the original (12)-(13)."""
        return [self.equality_constraint(forces), self.upward_constraint(forces),
                self.bound_constraint(forces), self.inscribed_constraint(forces)]


@dataclass(frozen=True)
class Formulation:
    """What ``CvxpyAllocator.formulate`` returns.

    - ``forces``: a cvxpy expression ``(n, 3)``, the rope forces (in units of ``scale``);
    - ``objective``: a scalar expression to minimise (or a ``cp.Minimize``);
    - ``constraints``: cvxpy constraints;
    - ``parameters``: the subclass's own Parameters (set in ``CvxpyAllocator.update``) and
      anything else it wants back after a solve, by name.
    """

    forces: cp.Expression
    objective: Any
    constraints: Sequence[cp.Constraint] = ()
    parameters: Mapping[str, Any] = field(default_factory=dict)


@dataclass
class Program:
    """One compiled Problem: its Parameters, the subclass's Formulation, which Parameters it
    uses, and whether its solver state was dropped (``reset``)."""

    parameters: Parameters
    formulation: Formulation
    problem: cp.Problem
    used: frozenset[str]
    fresh: bool = True


@dataclass(frozen=True)
class ProgramAnswer:
    """One solve of a ``Program``.

    ``forces`` ``(n, 3)`` N (out-of-service ropes not yet zeroed) or ``None``; ``status``:
    the solver's own text (Clarabel's) or cvxpy's status; ``value``: the Problem's value
    times ``scale`` (NaN if none); ``solve_time``: seconds inside ``Problem.solve``.
    """

    forces: np.ndarray | None
    status: str
    iterations: int
    value: float
    solve_time: float
    program: Program
    scale: float
    error: str | None = None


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
        for key, value in values.items():
            if key in used:
                getattr(p, key).value = value


def equality_matrix(arms: np.ndarray, columns: np.ndarray) -> np.ndarray:
    """``A`` ``(6, 3n)`` of (10) for ``arms`` ``(n, 3)``, each rope's columns times
    ``columns`` ``(n,)`` (1 in service, 0 out): ``A @ forces.ravel() = (f, tau)``."""
    n = arms.shape[0]
    x, y, z = (arms * columns[:, None]).T
    mat = np.zeros((6, 3 * n))
    mat[0, 0::3] = columns
    mat[1, 1::3] = columns
    mat[2, 2::3] = columns
    # rows of arm x F (tau_x, tau_y, tau_z) against (F_x, F_y, F_z)
    mat[3, 1::3], mat[3, 2::3] = -z, y
    mat[4, 0::3], mat[4, 2::3] = z, -x
    mat[5, 0::3], mat[5, 1::3] = -y, x
    return mat


def solver_status(problem: cp.Problem, solver: str) -> str:
    """The solver's own status text when it is Clarabel (read from the solver cvxpy keeps;
    private, so guarded), else cvxpy's status."""
    if solver == cp.CLARABEL:
        cached = getattr(problem, "_solver_cache", {}).get(cp.CLARABEL)
        if cached is not None:
            try:
                return str(cached.get_info().status)
            except (AttributeError, RuntimeError):
                pass
    return str(problem.status)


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
