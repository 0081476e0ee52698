"""The ``"osqp"`` backend of ``QPAllocator``: OSQP's own Python API (osqp 1.x), one workspace.

The QP of ``allocation.qp`` in OSQP's form ``min 1/2 x'Px + q'x, l <= Ax <= u`` with
``x = forces.ravel()`` ``(3n,)``, ``P = diag(2 w_i)``, ``q = 0`` and the rows of ``A``:

- rows 0-5: the equality (10), ``l = u = (f, tau)``;
- for rope i, rows ``6 + i (F + c) + k``: its ``F`` faces (``0 <= N_ik . F_i``), then its ``c``
  caps (``C_ij . F_i <= b_ij``).

The sparsity pattern depends only on ``(n, F, c)``: every column ``(i, axis)`` holds, in row
order, its identity entry of (10), its two torque entries (the diagonal of the cross-product
matrix is structurally zero), its ``F`` face entries and its ``c`` cap entries, kept even when
a value is zero. A rope out of service has its whole column block set to zero (the pattern
keeps the explicit zeros): its variable is then decoupled and ``P`` drives it to 0.

The workspace is set up ONCE per shape (``osqp.OSQP().setup``); each sample writes the values
into a preallocated ``Ax`` buffer in CSC order, updates ``(Ax, l, u)`` and solves
warm-started from OSQP's previous iterate (OSQP keeps it), polishing to make the equality
tight. Per sample the calls go to the solver object that ``osqp.OSQP`` wraps (its
``_solver``: ``update_data_vec``, ``update_data_mat``, ``solve``, ``info``, ``solution``),
skipping the wrapper's per-call bookkeeping (about 20 us a sample at n = 4, a fifth of the
0.1 ms budget); when that object is missing (another osqp version), the public
``update``/``solve`` are used.
"""

from __future__ import annotations

import numpy as np
import osqp
import scipy.sparse as sp
from osqp import SolverStatus

from .base import Outcome
from .qp_data import QPData, QPSettings
from .qp_kernels import osqp_fill
from .result import AllocationStatus

INFINITY = 1e30
"""OSQP's infinity (``OSQP_INFTY``); the wrapper clips to it, the direct calls need it."""
RHO = 0.5
"""Initial ADMM step. OSQP's default 0.1 needed a median 300 iterations from a cold start
on random feasible problems (n = 4, 8) at ``eps = 1e-6``, and ran out of 4000 on some with
16 faces; 0.5 needed 150, and 25 warm-started along a slowly varying trajectory."""
CHECK_EVERY = 10
"""Iterations between OSQP's termination checks (its default 25 made a warm-started sample
run at least 25 iterations; 10 cut the median from 50 to 30-40 along a hover trajectory)."""
TORQUE_ROWS = np.array([[4, 5], [3, 5], [3, 4]])
"""Rows of (10) where force component x, y, z of a rope enters the torque ``(R p) x F``."""

STATUS = {
    int(SolverStatus.OSQP_SOLVED): AllocationStatus.OPTIMAL,
    int(SolverStatus.OSQP_SOLVED_INACCURATE): AllocationStatus.INACCURATE,
    int(SolverStatus.OSQP_PRIMAL_INFEASIBLE): AllocationStatus.INFEASIBLE,
    int(SolverStatus.OSQP_PRIMAL_INFEASIBLE_INACCURATE): AllocationStatus.INFEASIBLE,
}
"""OSQP status -> ours; every other status (dual infeasible: impossible for this strictly
convex QP, so a numerical breakdown; max iterations; time limit; non-convex; interrupted;
unsolved) is ``FAILED``."""
POLISH = {1: "", 0: " (not polished)", -1: " (polishing failed: ADMM accuracy)",
          2: " (polishing: no active set)"}
"""``info.status_polish`` -> a note for the message."""


class OSQPWorkspace:
    """One OSQP solver for one QP shape ``(n ropes, F faces, c caps)`` and weights."""

    def __init__(self, data: QPData, settings: QPSettings, warm: np.ndarray | None,
                 direct: bool = True):
        n, faces, caps = data.n, data.n_faces, data.n_caps
        self.shape = (n, faces, caps)
        self.weights = data.weights
        rows_per_rope = faces + caps
        per_column = 3 + rows_per_rope
        # row indices of each column, (n, 3, per_column), CSC order (sorted within a column)
        rows = np.empty((n, 3, per_column), dtype=np.int64)
        rows[:, :, 0] = np.arange(3)
        rows[:, :, 1:3] = TORQUE_ROWS
        rows[:, :, 3:] = (6 + rows_per_rope * np.arange(n))[:, None, None] + np.arange(
            rows_per_rope)
        self._buffer = np.zeros((n, 3, per_column))
        self._buffer[:, :, 0] = 1.0
        m = 6 + n * rows_per_rope
        self._lower = np.zeros(m)
        self._upper = np.full(m, INFINITY)
        self._lower[6:].reshape(n, rows_per_rope)[:, faces:] = -INFINITY
        self._fill(data)
        a_matrix = sp.csc_matrix((self._buffer.ravel().copy(), rows.ravel(),
                                  per_column * np.arange(3 * n + 1)), shape=(m, 3 * n))
        self.nonzeros = a_matrix.nnz
        """Entries of ``A``'s pattern, zeros included: ``3n (3 + F + c)``."""
        p_matrix = sp.csc_matrix(sp.diags(np.repeat(2.0 * data.weights, 3)))
        self.solver = osqp.OSQP()
        self.solver.setup(p_matrix, np.zeros(3 * n), a_matrix, self._lower, self._upper,
                          eps_abs=settings.eps_abs, eps_rel=settings.eps_rel,
                          max_iter=settings.max_iterations, polishing=settings.polish,
                          rho=RHO, check_termination=CHECK_EVERY, warm_starting=True,
                          verbose=False)
        if warm is not None and warm.shape == (n, 3):
            self.solver.warm_start(x=warm.ravel())
        raw = getattr(self.solver, "_solver", None)
        self.direct = direct and all(hasattr(raw, name) for name in (
            "update_data_vec", "update_data_mat", "solve", "info", "solution"))
        """Whether samples go to the wrapped solver object (see the module docstring)."""
        self._raw = raw if self.direct else None

    def solve(self, data: QPData) -> Outcome:
        self._fill(data)
        raw = self._raw
        if raw is not None:
            error = raw.update_data_vec(None, self._lower, self._upper) or raw.update_data_mat(
                None, None, self._buffer.reshape(-1), None)
            if error:
                return Outcome(None, AllocationStatus.FAILED, 0, f"osqp: update error {error}")
            raw.solve()
            info = raw.info
            x = raw.solution.x
        else:
            self.solver.update(Ax=self._buffer.reshape(-1), l=self._lower, u=self._upper)
            result = self.solver.solve(raise_error=False)
            info, x = result.info, result.x
        status = STATUS.get(int(info.status_val), AllocationStatus.FAILED)
        message = f"osqp: {info.status}"
        if status.found:
            message += POLISH.get(int(info.status_polish), "")
            return Outcome(x.reshape(data.n, 3), status, int(info.iter), message,
                           float(info.obj_val))
        # do not let the next sample start from a diverged iterate
        self.solver.warm_start(x=np.zeros(3 * data.n), y=np.zeros(self._lower.size))
        return Outcome(None, status, int(info.iter), message)

    def _fill(self, data: QPData) -> None:
        """Write this sample's numbers into ``Ax`` (CSC order), ``l`` and ``u`` (compiled:
        ``allocation.qp_kernels.osqp_fill``)."""
        osqp_fill(data.arms, data.blocks, data.mask, data.wrench, data.cap_bounds,
                  data.n_faces, INFINITY, self._buffer, self._lower, self._upper)


class OSQPBackend:
    """Keeps one ``OSQPWorkspace``; a new one only when the QP's shape or weights change.

    ``direct=False`` forces the public ``update``/``solve`` of ``osqp.OSQP`` every sample.
    """

    def __init__(self, settings: QPSettings, direct: bool = True):
        self.settings = settings
        self.direct = direct
        self.setups = 0
        self._workspace: OSQPWorkspace | None = None

    def solve(self, data: QPData, warm: np.ndarray | None) -> Outcome:
        try:
            ws = self._workspace
            if ws is None or ws.shape != (data.n, data.n_faces, data.n_caps) or (
                    ws.weights is not data.weights):
                self._workspace = None
                ws = OSQPWorkspace(data, self.settings, warm, self.direct)
                self._workspace = ws
                self.setups += 1
            return ws.solve(data)
        except osqp.OSQPException as exc:  # e.g. data beyond OSQP's infinity (1e30)
            self._workspace = None
            return Outcome(None, AllocationStatus.FAILED, 0,
                           f"osqp: the solver refused the data (OSQPException {exc})")

    def reset(self) -> None:
        self._workspace = None
