"""The ``socp`` allocator's "clarabel" backend: Clarabel's own API, set up once per size.

Variables ``x = (t_1, ..., t_n, F_1, ..., F_n)`` ``(4n,)``, or with slacks (the penalty
convex-concave passes, ``SampleData.penalty`` set) ``x = (t, sigma_1, ..., sigma_n, F)``
``(5n,)``; Clarabel's form is ``min q.x  s.t.  b - A x in K``:

    rows 0..5          ZeroCone(6)        E F = (f, tau)                              (10)
    rows 6..6+n        Nonnegative(n)     F_iz >= 0                                   (13)
    rows ..+n          Nonnegative(n)     g_i t_i <= u_i  (the bound on |F_i|)
    [rows ..+n         Nonnegative(n)     sigma_i >= 0]
    then n x SOC(4)                       |F_i| <= t_i  (epigraph of (14))
    then n x SOC(3)                       G_i F_i + h_i [+ (sigma_i, 0, 0)] in SOC(3)
                                          (inner approx. of (12) [relaxed by its slack])
    [then n x SOC(3)                      (k (lift + F_iz), F_ix, F_iy) in SOC(3)
                                          (the carrier cone, when the problem has one)]
    objective          q = (1, [p,] 0)    sum_i t_i [+ p sum_i sigma_i]               (14)
                       P = diag(0, w I)   + w/2 sum_i |F_i|^2 (the problem's tie-break)
                       [+ blocks B_i]     + 1/2 sum_i F_i^T B_i F_i (the ropes' lie, when
                                          the problem has one: a 3 x 3 block per rope)

The sparsity pattern depends only on ``n``: inactive ropes zero their coefficients (and
get vacuous rows, see ``socp_data.SampleData``), unbounded ropes get the vacuous row
``0 t_i <= 1``, and both cone kinds fill the same ``3 x 3`` blocks. The solver is built on
the first sample of a size (``setups`` counts it); every later sample of that size
(``ClarabelBackend.solve_problem``) scales the problem's numbers and writes them into a
preallocated value vector, permutes it into CSC order through a precomputed index array
(one compiled pass, ``socp_kernels.sample_fill``) and calls ``solver.update(A=nzval,
b=b)`` with them as lists (which Clarabel reads fastest).

The variable order, the row order and the explicit zeros are those cvxpy's canonicalisation
produces for the ``socp_cvxpy`` program (``t`` first, as the objective names it first; a
dense ``6 x 3`` equality block per rope), so both backends hand Clarabel the same data and
agree even where the optimum is not unique (a symmetric hover has a segment of optimal
forces, and an interior-point method stops somewhere inside it).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import clarabel
import numpy as np
import scipy.sparse as sp

from .problem import AllocationProblem
from .result import record
from .socp_data import ConeRows, SampleData, sample_data
from .socp_kernels import (
    B_BOUND,
    B_CARRIER,
    B_CONE,
    B_UP,
    BOUND,
    CARRIER,
    CONE,
    EQUALITY,
    UP,
    clarabel_fill,
    sample_fill,
)


@dataclass(frozen=True)
class BackendAnswer:
    """One solve: ``forces`` ``(n, 3)`` or ``None``, the solver's ``status`` text,
    ``iterations`` (both attempts) and the optimal value ``cost`` (``sum t_i`` plus the
    tie-break, without the slack penalty; NaN if none); ``retried_after``: the first
    attempt's status when it was retried (``RETRY_ON``); ``slacks`` ``(n,)`` N, the cone
    slacks when the program had them (else ``None``); ``prices`` ``(6,)``: the multipliers
    of (10), N of objective per N (N m) of wrench (``None`` if none)."""

    forces: np.ndarray | None
    status: str
    iterations: int
    cost: float
    retried_after: str | None = None
    slacks: np.ndarray | None = None
    prices: np.ndarray | None = None


RETRY_ON = frozenset({"AlmostSolved", "AlmostPrimalInfeasible", "InsufficientProgress",
                      "NumericalError"})
"""First-attempt statuses that earn one retry with ``RETRY_SETTINGS``."""

RETRY_SETTINGS: Mapping[str, object] = MappingProxyType(
    {"iterative_refinement_enable": True, "static_regularization_constant": 1e-7})
"""Iterative refinement back on, and more regularisation. About 1 % of the linearised passes
of a slowly varying sequence stall near the optimum (``AlmostSolved``) with the lean
``solver_settings``; every stall we collected was solved by this retry."""


def solver_settings(tolerance: float, max_iterations: int) -> dict[str, object]:
    """Clarabel's settings for both backends (the cvxpy one passes them as solver options).

    Chosen on 2000-sample slowly varying sequences (n = 4 ... 32) and random problems:

    - ``presolve_enable`` off and ``input_sparse_dropzeros`` off: data updates need both;
    - ``equilibrate_enable`` off: the data come scaled to order one
      (``socp_data.SampleData.scale``), and an equilibration computed at set-up goes stale
      under updates (with it, 1-7 % of linearised passes stalled at ``AlmostSolved``);
    - ``iterative_refinement_enable`` off: a third of Clarabel's time on these small KKT
      systems; the ~1 % of linearised passes that then stall are retried with it on
      (``RETRY_SETTINGS``);
    - ``max_step_fraction`` 0.95 (default 0.99): fewer iterations here (9.5 instead of 12
      for n = 4) and fewer stalls;
    - one thread: the problems are tiny, and the loop runs beside other work.
    """
    return {
        "verbose": False,
        "presolve_enable": False,
        "input_sparse_dropzeros": False,
        "equilibrate_enable": False,
        "tol_feas": tolerance,
        "tol_gap_abs": tolerance,
        "tol_gap_rel": tolerance,
        "max_iter": max_iterations,
        "max_threads": 1,
        "max_step_fraction": 0.95,
        "iterative_refinement_enable": False,
        # Clarabel's default, named so that a retry's value never persists (cvxpy merges
        # solver options into the settings of the solver it keeps)
        "static_regularization_constant": 1e-8,
    }


class _Layout:
    """The fixed sparsity pattern for ``n`` ropes and the index arrays into ``nzval``.

    The value vector is assembled block by block in "triplet order" (the order the blocks
    are listed below); ``order`` maps triplet order to CSC order.
    """

    def __init__(self, n: int, slacks: bool = False, carrier: bool = False):
        self.n = n
        self.slacks = slacks
        self.carrier = carrier
        ropes = np.arange(n)
        tcol = ropes  # (n,) column of t_i
        scol = n + ropes  # (n,) column of sigma_i (with slacks)
        f0 = 2 * n if slacks else n
        self.f0 = f0
        self.width = f0 + 3 * n
        fcol = f0 + 3 * ropes[:, None] + np.arange(3)[None, :]  # (n, 3) column of F_ik
        up0, bnd0 = 6, 6 + n
        epi0 = 6 + (3 if slacks else 2) * n
        cone0 = epi0 + 4 * n
        carrier0 = cone0 + 3 * n
        self.m = carrier0 + (3 * n if carrier else 0)
        rows, cols = [], []
        # (10): a dense 6 x 3 block per rope (as cvxpy's parametrised matrix has it), entry
        # (k, j) = row j of (f, tau) against F_ik
        kk, jj = np.meshgrid(np.arange(3), np.arange(6), indexing="ij")
        rows.append(np.tile(jj.ravel(), n))
        cols.append((f0 + 3 * ropes[:, None] + kk.ravel()[None, :]).ravel())
        # (13) F_iz >= 0
        rows.append(up0 + ropes)
        cols.append(fcol[:, 2])
        # bound rows on t_i
        rows.append(bnd0 + ropes)
        cols.append(tcol)
        # epigraph SOC(4): (t_i, F_i)
        rows.append(epi0 + 4 * ropes)
        cols.append(tcol)
        rows.append((epi0 + 4 * ropes[:, None] + 1 + np.arange(3)[None, :]).ravel())
        cols.append(fcol.ravel())
        # approximation SOC(3): dense 3 x 3 block per rope, entry (j, k) -> row j, column k
        jj, kk = np.meshgrid(np.arange(3), np.arange(3), indexing="ij")
        rows.append((cone0 + 3 * ropes[:, None, None] + jj[None]).ravel())
        cols.append((f0 + 3 * ropes[:, None, None] + kk[None]).ravel())
        names = ["equality", "up", "bound", "epi_t", "epi_f", "cone"]
        if slacks:
            # sigma_i >= 0, and sigma_i in the first row of rope i's approximation cone
            rows += [bnd0 + n + ropes, cone0 + 3 * ropes]
            cols += [scol, scol]
            names += ["slack_sign", "slack_cone"]
        if carrier:
            # the carrier cone: rows (slope F_z, F_x, F_y) of rope i
            rows.append((carrier0 + 3 * ropes[:, None] + np.arange(3)[None, :]).ravel())
            cols.append(fcol[:, [2, 0, 1]].ravel())
            names.append("carrier")
        sizes = [len(r) for r in rows]
        self.slices = {}
        start = 0
        for name, size in zip(names, sizes, strict=True):
            self.slices[name] = slice(start, start + size)
            start += size
        self.nnz = start
        rows_all = np.concatenate(rows)
        cols_all = np.concatenate(cols)
        self.order = np.lexsort((rows_all, cols_all))
        self.indices = rows_all[self.order].astype(np.int64)
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(cols_all,
                                                                 minlength=self.width))])
        # the value buffer in triplet order, constant blocks filled once
        self.values = np.zeros(self.nnz)
        self.values[self.slices["epi_t"]] = -1.0
        self.values[self.slices["epi_f"]] = -1.0
        if slacks:
            self.values[self.slices["slack_sign"]] = -1.0
            self.values[self.slices["slack_cone"]] = -1.0
        self.b = np.zeros(self.m)
        self.b_wrench = slice(0, 6)
        self.b_up = slice(up0, up0 + n)
        self.b_bound = slice(bnd0, bnd0 + n)
        self.b_cone = slice(cone0, cone0 + 3 * n)
        self.b_carrier = slice(carrier0, self.m)
        if carrier:
            self.values[self.slices["carrier"]] = -1.0
        starts = np.full(9, -1, dtype=np.int64)
        starts[[EQUALITY, UP, BOUND, CONE]] = [self.slices[name].start for name in
                                               ("equality", "up", "bound", "cone")]
        starts[[B_UP, B_BOUND, B_CONE]] = [up0, bnd0, cone0]
        if carrier:
            starts[CARRIER] = self.slices["carrier"].start
            starts[B_CARRIER] = carrier0
        self.starts = starts
        """First entries of the blocks ``clarabel_fill`` writes (``socp_kernels``)."""
        self.nzval = np.empty(self.nnz)
        self.scratch = np.empty((5, max(n, 6)))
        """``sample_fill``'s rows: the scaled wrench, columns, upward values, bound gains
        and bound values; ``scratch_gains`` ``(n, 3, 3)`` and ``scratch_offsets`` ``(n, 3)``:
        the scaled gains and offsets."""
        self.scratch_gains, self.scratch_offsets = np.empty((n, 3, 3)), np.empty((n, 3))
        self.q = np.zeros(self.width)
        self.q[:n] = 1.0
        self.cones = ([clarabel.ZeroConeT(6),
                       clarabel.NonnegativeConeT((3 if slacks else 2) * n)]
                      + [clarabel.SecondOrderConeT(4) for _ in range(n)]
                      + [clarabel.SecondOrderConeT(3)
                         for _ in range(2 * n if carrier else n)])

    def fill(self, data: SampleData) -> tuple[np.ndarray, np.ndarray]:
        """``nzval`` ``(nnz,)`` in CSC order and ``b`` ``(m,)`` for ``data`` (compiled:
        ``allocation.socp_kernels.clarabel_fill``)."""
        slope, lift = (0.0, 0.0) if data.carrier is None else data.carrier
        nzval = np.empty(self.nnz)
        rows = data.rows
        clarabel_fill(data.arms, data.columns, data.bound_gain, rows.gains, data.wrench,
                      data.upward_value, data.bound_value, rows.offsets, float(slope),
                      float(lift), self.starts, self.values, self.order, nzval, self.b)
        return nzval, self.b

    def fill_problem(self, problem: AllocationProblem, rows: ConeRows, carrier: bool) -> float:
        """``fill(sample_data(problem, rows))`` into ``nzval`` and ``b`` (the layout's own
        buffers), in one compiled pass (``allocation.socp_kernels.sample_fill``); returns
        the scale. ``carrier``: whether the problem has a carrier cone."""
        return sample_fill(problem.force, problem.wrench, problem.mask, problem.bounds,
                           rows.gains, rows.offsets, problem.arms,
                           problem.carrier_slope if carrier else 0.0,
                           problem.carrier_lift if carrier else 0.0, self.scratch,
                           self.scratch_gains, self.scratch_offsets, self.starts,
                           self.values, self.order, self.nzval, self.b)

    def objective(self, penalty: float | None) -> np.ndarray:
        """``q`` ``(width,)`` with the slack ``penalty`` (ignored without slacks)."""
        if self.slacks:
            self.q[self.n:2 * self.n] = penalty
        return self.q

    def quadratic(self, weight: float) -> np.ndarray:
        """The diagonal of ``P`` ``(width,)``: ``weight`` on the force columns."""
        return np.array(self.quadratic_list(weight))

    def quadratic_list(self, weight: float) -> list[float]:
        """``quadratic(weight)`` as a list (what ``solver.update`` reads fastest)."""
        return [0.0] * self.f0 + [float(weight)] * (self.width - self.f0)

    def lie_pattern(self) -> tuple[np.ndarray, np.ndarray]:
        """``(indices, indptr)`` of the upper triangle of ``P`` with each rope's 3 x 3 block
        (the lie term): the diagonal on the other columns, then per force column ``c`` of
        rope ``i`` the rows ``f0 + 3 i .. c``."""
        indices, indptr = list(range(self.f0)), list(range(self.f0 + 1))
        for i in range(self.n):
            for c in range(3):
                indices.extend(self.f0 + 3 * i + r for r in range(c + 1))
                indptr.append(len(indices))
        return np.array(indices), np.array(indptr)

    def lie_values(self, weight: float, lie: np.ndarray) -> np.ndarray:
        """``P``'s nonzeros in ``lie_pattern`` order: ``weight I + lie_i`` on rope i's block."""
        blocks = lie + weight * np.eye(3)[None]
        out = [np.zeros(self.f0)]
        for i in range(self.n):
            for c in range(3):
                out.append(blocks[i, :c + 1, c])
        return np.concatenate(out)

    def matrix(self, nzval: np.ndarray) -> sp.csc_matrix:
        return sp.csc_matrix((nzval, self.indices, self.indptr), shape=(self.m, self.width))


class _Workspace:
    """One kind of program (with or without slacks) for one size: its layout, Clarabel's
    solver and the objective data last written into it."""

    def __init__(self, layout: _Layout):
        self.layout = layout
        self.solver: clarabel.DefaultSolver | None = None
        self.quadratic = 0.0
        self.penalty: float | None = None


class ClarabelBackend:
    """Clarabel's ``DefaultSolver`` kept between samples of the same size.

    ``setups`` counts how many times a solver was built: once per size and kind of program
    (without slacks, and with them for the penalty passes), and again after a size change
    or reset.
    """

    name = "clarabel"

    def __init__(self, tolerance: float, max_iterations: int):
        self.tolerance = tolerance
        self.max_iterations = max_iterations
        self.setups = 0
        self._spaces: dict[tuple[bool, bool], _Workspace] = {}
        self._n: int | None = None

    def settings(self, retry: bool = False) -> clarabel.DefaultSettings:
        settings = clarabel.DefaultSettings()
        values = solver_settings(self.tolerance, self.max_iterations)
        if retry:
            values.update(RETRY_SETTINGS)
        for key, value in values.items():
            setattr(settings, key, value)
        return settings

    def reset(self) -> None:
        self._spaces = {}
        self._n = None

    def solve(self, data: SampleData) -> BackendAnswer:
        n = data.n
        slacks = data.penalty is not None
        if self._n != n:
            self._spaces = {}
            self._n = n
        lie = data.lie is not None
        kind = (slacks, data.carrier is not None, lie)
        space = self._spaces.get(kind)
        if space is None:
            space = self._spaces[kind] = _Workspace(_Layout(n, *kind[:2]))
        layout = space.layout
        nzval, b = layout.fill(data)
        if space.solver is None:
            # P keeps its diagonal pattern on the F columns even when the tie-break is 0
            # (with the lie term: each rope's 3 x 3 block, its upper triangle)
            width = layout.width
            if lie:
                indices, indptr = layout.lie_pattern()
                p = sp.csc_matrix((layout.lie_values(data.quadratic, data.lie), indices,
                                   indptr), shape=(width, width))
            else:
                p = sp.csc_matrix((layout.quadratic(data.quadratic), np.arange(width),
                                   np.arange(width + 1)), shape=(width, width))
            space.solver = clarabel.DefaultSolver(p, layout.objective(data.penalty).copy(),
                                                  layout.matrix(nzval), b, layout.cones,
                                                  self.settings())
            if not space.solver.is_data_update_allowed():
                raise RuntimeError("Clarabel refuses data updates with these settings")
            space.quadratic = data.quadratic
            space.penalty = data.penalty
            self.setups += 1
        else:
            # lists: Clarabel reads them faster than numpy arrays (measured, n = 4)
            update: dict[str, object] = {"A": nzval.tolist(), "b": b.tolist()}
            if lie:  # the ropes' lie changes every sample
                update["P"] = layout.lie_values(data.quadratic, data.lie).tolist()
            elif data.quadratic != space.quadratic:
                update["P"] = layout.quadratic_list(data.quadratic)
                space.quadratic = data.quadratic
            if slacks and data.penalty != space.penalty:
                update["q"] = layout.objective(data.penalty).tolist()
                space.penalty = data.penalty
            space.solver.update(**update)
        return self._solved(space, data.n, data.scale, data.penalty)

    def solve_problem(self, problem: AllocationProblem, rows: ConeRows,
                      penalty: float | None = None) -> BackendAnswer:
        """``solve(sample_data(problem, rows, penalty))``, its numbers written straight into
        the solver's buffers (one compiled pass, ``socp_kernels.sample_fill``) once the
        solver of this size and kind is set up; a problem with a lie term, and a first
        sample, take ``solve``."""
        n = problem.n
        carrier = problem.carrier_tilt is not None
        space = None if self._n != n else self._spaces.get((penalty is not None, carrier,
                                                            False))
        if space is None or space.solver is None or problem.has_lie:
            return self.solve(sample_data(problem, rows, penalty))
        layout = space.layout
        scale = layout.fill_problem(problem, rows, carrier)
        update: dict[str, object] = {"A": layout.nzval.tolist(), "b": layout.b.tolist()}
        quadratic = problem.tie_break * scale  # SampleData.quadratic
        if quadratic != space.quadratic:
            update["P"] = layout.quadratic_list(quadratic)
            space.quadratic = quadratic
        if penalty is not None and penalty != space.penalty:
            update["q"] = layout.objective(penalty).tolist()
            space.penalty = penalty
        space.solver.update(**update)
        return self._solved(space, n, scale, penalty)

    def _solved(self, space: _Workspace, n: int, scale: float,
                penalty: float | None) -> BackendAnswer:
        """Solve the data written into ``space``'s solver (retried once with
        ``RETRY_SETTINGS`` on a ``RETRY_ON`` status) and read its answer."""
        solver = space.solver
        sol = solver.solve()
        status, iterations, first = str(sol.status), int(sol.iterations), None
        if status in RETRY_ON:
            first = status
            solver.update(settings=self.settings(retry=True))
            sol = solver.solve()
            solver.update(settings=self.settings())
            status, iterations = str(sol.status), iterations + int(sol.iterations)
        # (10)'s multipliers are the first six of z
        return answer(sol.x, space.layout.f0, n, scale, penalty, status, iterations,
                      float(sol.obj_val), first, sol.z[:6])


def answer(x: Sequence[float] | np.ndarray | None, f0: int, n: int, scale: float,
           penalty: float | None, status: str, iterations: int, value: float,
           retried_after: str | None = None,
           prices: Sequence[float] | np.ndarray | None = None) -> BackendAnswer:
    """A ``BackendAnswer`` from the scaled solution ``x`` (``t``, [``sigma``,] ``F`` from
    column ``f0``; a list as Clarabel gives it, or a flat array) of ``n`` ropes at
    ``scale`` (``SampleData.scale``) with the slack ``penalty`` (``None``: no slacks), the
    scaled optimal ``value`` and the multipliers ``prices`` ``(6,)`` of (10) in Clarabel's
    sign (``q + A^T z = 0``); both backends read theirs through it. The few numbers are
    scaled as Python floats before they become arrays (the same products)."""
    if x is None or len(x) != f0 + 3 * n or getattr(x, "ndim", 1) != 1:
        return BackendAnswer(None, status, iterations, float("nan"), retried_after)
    forces = np.array([v * scale for v in x[f0:]], dtype=float).reshape(n, 3)
    slacks = None
    if penalty is not None:
        sigma = np.array(x[n:2 * n], dtype=float)
        slacks = sigma * scale
        value -= penalty * float(sigma.sum())
    if prices is not None:  # d(objective) / d(wrench)
        prices = np.array([-float(v) for v in prices], dtype=float)
    return record(BackendAnswer, forces=forces, status=status, iterations=iterations,
                  cost=value * scale, retried_after=retried_after, slacks=slacks,
                  prices=prices)
