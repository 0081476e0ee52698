"""The qpsolvers backends of ``QPAllocator``: any solver of ``qpsolvers.available_solvers``.

The QP is ``allocation.qp_data.DenseQP`` in qpsolvers' form ``min 1/2 x'Px + q'x, G x <= h,
A x = b``: ``A, b`` the six equalities (10); ``G, h`` the faces ``-N_ik . F_i <= 0`` and the
finite caps ``C_ij . F_i <= b_ij`` of the ropes in service (zero rows of ropes out of
service and caps of unbounded ropes are left out: an interior-point solver cannot live with
a row ``0 <= 0``). qpsolvers builds a new solver every call (so ``setups`` counts calls); the
previous solution is passed as ``initvals`` (solvers that cannot warm-start ignore it).

Status: ``Solution.found`` is the solver's own "solved"; when it is false the solver's
extras are read for a primal-infeasibility certificate (clarabel, osqp, proxqp, scs) or a
reduced-accuracy solution; a solver that reports nothing more (daqp and highs through
qpsolvers) gives ``FAILED``.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import qpsolvers
from osqp import OSQPException, SolverStatus
from qpsolvers.exceptions import QPError

from .base import Outcome
from .qp_data import DenseQP, QPData, QPSettings
from .result import AllocationStatus

SETTINGS: dict[str, Callable[[QPSettings], dict[str, Any]]] = {
    "clarabel": lambda s: {"tol_feas": s.eps_abs, "tol_gap_abs": s.eps_abs,
                           "tol_gap_rel": s.eps_rel, "max_iter": s.max_iterations},
    "daqp": lambda s: {"primal_tol": s.eps_abs, "iter_limit": s.max_iterations},
    "highs": lambda s: {"primal_feasibility_tolerance": s.eps_abs,
                        "dual_feasibility_tolerance": s.eps_abs,
                        "qp_iteration_limit": s.max_iterations},
    "osqp": lambda s: {"eps_abs": s.eps_abs, "eps_rel": s.eps_rel,
                       "max_iter": s.max_iterations, "polishing": s.polish},
    "proxqp": lambda s: {"eps_abs": s.eps_abs, "eps_rel": s.eps_rel,
                         "max_iter": s.max_iterations},
    "scs": lambda s: {"eps_abs": s.eps_abs, "eps_rel": s.eps_rel,
                      "max_iters": s.max_iterations},
}
"""Our tolerances and iteration limit in each solver's own keywords; a solver not listed
runs with its defaults."""


class QpsolversBackend:
    """Calls ``qpsolvers.solve_problem`` with the solver ``settings.solver``."""

    def __init__(self, settings: QPSettings):
        self.settings = settings
        self.solver = settings.solver
        self.keywords = SETTINGS.get(self.solver, lambda _: {})(settings)
        self.setups = 0
        self._dense: DenseQP | None = None

    def reset(self) -> None:
        self._dense = None

    def solve(self, data: QPData, warm: np.ndarray | None) -> Outcome:
        dense = self._dense
        if dense is None or dense.shape != (data.n, data.n_faces, data.n_caps) or (
                dense.weights is not data.weights):
            dense = self._dense = DenseQP(data)
        dense.fill(data)
        faces = dense.rows[data.mask, :data.n_faces].ravel()
        caps = dense.rows[data.mask, data.n_faces:].ravel()
        caps = caps[np.isfinite(dense.upper[caps])]
        problem = qpsolvers.Problem(
            P=dense.h, q=np.zeros(3 * data.n),
            G=np.concatenate([-dense.a[faces], dense.a[caps]]),
            h=np.concatenate([np.zeros(faces.size), dense.upper[caps]]),
            A=dense.a[:6], b=dense.upper[:6].copy())
        initvals = None if warm is None or warm.shape != (data.n, 3) else warm.ravel()
        self.setups += 1
        try:
            with warnings.catch_warnings():  # a status is returned, not warned
                warnings.simplefilter("ignore")
                solution = qpsolvers.solve_problem(problem, solver=self.solver,
                                                   initvals=initvals, **self.keywords)
        except (QPError, OSQPException) as exc:  # OSQP's own escapes qpsolvers
            return Outcome(None, AllocationStatus.FAILED, 0,
                           f"qpsolvers/{self.solver}: {type(exc).__name__}: {exc}")
        status, detail = _status(self.solver, solution)
        message = f"qpsolvers/{self.solver}: {detail}"
        iterations = _iterations(solution)
        if not status.found or solution.x is None:
            return Outcome(None, status, iterations, message)
        forces = np.asarray(solution.x, dtype=float).reshape(data.n, 3)
        return Outcome(forces, status, iterations, message, data.cost(forces))


INFEASIBLE = {
    "clarabel": {"PrimalInfeasible", "AlmostPrimalInfeasible"},
    "osqp": {"OSQP_PRIMAL_INFEASIBLE", "OSQP_PRIMAL_INFEASIBLE_INACCURATE"},
    "proxqp": {"PROXQP_PRIMAL_INFEASIBLE", "PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE"},
    "scs": {"infeasible", "infeasible_inaccurate"},
}
"""Solver statuses that certify primal infeasibility (proxqp's "closest primal feasible"
is its answer to an infeasible problem)."""
INACCURATE = {
    "clarabel": {"AlmostSolved"},
    "osqp": {"OSQP_SOLVED_INACCURATE"},
    "scs": {"solved_inaccurate"},
}
"""Solver statuses of a solution to reduced accuracy."""


def solver_status(solver: str, solution: qpsolvers.Solution) -> str:
    """The solver's own status name, read from ``solution.extras`` (``""`` if none)."""
    extras = solution.extras or {}
    if solver == "clarabel":
        value = extras.get("status")
    elif solver == "scs":
        value = extras.get("status")
    elif solver == "osqp":
        value = getattr(extras.get("info"), "status_val", None)
        if value is not None:
            value = SolverStatus(int(value)).name
    elif solver == "proxqp":
        value = getattr(extras.get("info"), "status", None)
    else:
        value = None
    if value is None:
        return ""
    name = getattr(value, "name", None)
    return str(name if name is not None else value).split(".")[-1]


def _status(solver: str, solution: qpsolvers.Solution) -> tuple[AllocationStatus, str]:
    """Our status and a description, from ``found`` and the solver's extras."""
    text = solver_status(solver, solution)
    if solution.found:
        return AllocationStatus.OPTIMAL, text or "solved"
    if text in INFEASIBLE.get(solver, ()):
        return AllocationStatus.INFEASIBLE, text
    if text in INACCURATE.get(solver, ()):
        x = solution.x
        if x is not None and np.all(np.isfinite(x)):
            return AllocationStatus.INACCURATE, text
    return AllocationStatus.FAILED, text or "not found (the solver reports no status)"


def _iterations(solution: qpsolvers.Solution) -> int:
    extras = solution.extras or {}
    info = extras.get("info")
    for source, key in ((info, "iter"), (info, "iter_ext"), (extras, "iter")):
        if source is None:
            continue
        value = source.get(key) if isinstance(source, dict) else getattr(source, key, None)
        if isinstance(value, int | np.integer):
            return int(value)
    return 0


def solve_ropes(qp: qpsolvers.Problem, settings: QPSettings, act: np.ndarray, n: int,
                scale: float, initvals: np.ndarray | None, what: str,
                polish: bool = True) -> Outcome:
    """Solve ``qp`` over the scaled forces of the ropes in service by the allocator's solver.

    Parameters
    ----------
    qp : qpsolvers.Problem
        The program in ``y = F[act] / scale``, stacked ``(3 k,)``.
    settings : QPSettings
        The allocator's solver and tolerances.
    act : ndarray, shape (k,)
        Indices of the ropes in service.
    n : int
        Number of ropes.
    scale : float
        The variables' scale (newtons).
    initvals : ndarray, shape (3 k,), or None
        Warm start in scaled variables.
    what : str
        What is solved, for the message.
    polish : bool
        ``False`` turns OSQP's polishing off (it prints when it has nothing to polish).

    Returns
    -------
    Outcome
        Forces ``(n, 3)`` (zero for ropes out of service) or ``None``, the status read from
        the solver, its iterations and a message; an exception of qpsolvers is ``failed``.
    """
    solver = settings.solver
    keywords = {"verbose": False, **SETTINGS.get(solver, lambda _: {})(settings)}
    if not polish and "polishing" in keywords:
        keywords["polishing"] = False
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            solution = qpsolvers.solve_problem(qp, solver=solver, initvals=initvals, **keywords)
    except QPError as exc:
        return Outcome(None, AllocationStatus.FAILED, 0,
                       f"{what} by qpsolvers/{solver}: {type(exc).__name__}: {exc}")
    status, detail = _status(solver, solution)
    text = f"{what} by qpsolvers/{solver}: {detail}"
    if not status.found or solution.x is None:
        return Outcome(None, status, _iterations(solution), text)
    forces = np.zeros((n, 3))
    forces[act] = np.asarray(solution.x, dtype=float).reshape(act.size, 3) * scale
    return Outcome(forces, status, _iterations(solution), text)
