"""The ``"daqp"`` backend of ``QPAllocator``: DAQP's own Python API (``daqp.Model``).

Measured needed for speed: qpsolvers' DAQP path re-creates, validates and converts the
problem every call (about 10 us more per sample at n = 4 on the project machine, against a
whole-``solve`` target of 50 us) and cannot keep DAQP's working set between samples.

The QP is ``allocation.qp_data.DenseQP`` with DAQP's infinity; the six equalities get ``sense``
5. Rows of a rope out of service are zero: DAQP leaves such rows out. One ``daqp.Model``
per QP shape and mask: each sample updates ``A`` and the bounds in place and solves from the
previous working set (DAQP's warm start: usually one iteration for a slowly varying wrench).
A change of mask, shape or weights, or a solve that did not end optimal, sets the model up
again from scratch (DAQP marks zero rows immutable inside its workspace).
"""

from __future__ import annotations

from ctypes import c_int

import daqp
import numpy as np

from .base import Outcome
from .qp_data import DenseQP, QPData, QPSettings
from .result import AllocationStatus

INFINITY = 1e30
"""DAQP's infinity (``DAQP_INF``)."""
EXIT = {1: "optimal", 2: "soft optimal", -1: "infeasible", -2: "cycling", -3: "unbounded",
        -4: "iteration limit", -5: "non-convex", -6: "overdetermined initial working set",
        -7: "time limit", -8: "unsupported"}
"""DAQP exit flags (``DAQP_EXIT_*`` of daqp's ``constants.h``)."""
STATUS = {1: AllocationStatus.OPTIMAL, -1: AllocationStatus.INFEASIBLE}
"""DAQP exit flag -> ours; the rest are ``FAILED`` (no soft constraints are used, so
"soft optimal" cannot arise; a strictly convex QP is never unbounded)."""


class DAQPBackend:
    """Keeps one ``daqp.Model`` and the ``DenseQP`` buffers it reads."""

    def __init__(self, settings: QPSettings):
        self.settings = settings
        self.setups = 0
        self._dense: DenseQP | None = None
        self._model: daqp.Model | None = None
        self._mask: np.ndarray | None = None
        self._full = False

    def reset(self) -> None:
        self._dense = None
        self._model = None

    def solve(self, data: QPData, warm: np.ndarray | None) -> Outcome:
        dense = self._dense
        if dense is None or dense.shape != (data.n, data.n_faces, data.n_caps) or (
                dense.weights is not data.weights):
            dense = self._dense = DenseQP(data, INFINITY)
            self._model = None
        full = dense.fill(data)
        model = self._model
        if model is None or not (full and self._full or np.array_equal(data.mask, self._mask)):
            model = self._setup(dense, data, warm)
        else:
            model.update(A=dense.a, bupper=dense.upper, blower=dense.lower)
        x, fval, exitflag, info = model.solve()
        status = STATUS.get(exitflag, AllocationStatus.FAILED)
        message = f"daqp: {EXIT.get(exitflag, 'unknown exit flag')} ({exitflag})"
        iterations = int(info["iterations"])
        if status is not AllocationStatus.OPTIMAL:
            self._model = None  # start the next sample from a clean working set
            return Outcome(None, status, iterations, message)
        return Outcome(np.asarray(x).reshape(data.n, 3), status, iterations, message,
                       float(fval))

    def _setup(self, dense: DenseQP, data: QPData, warm: np.ndarray | None) -> daqp.Model:
        model = daqp.Model()
        model.settings = {"primal_tol": self.settings.eps_abs,
                          "iter_limit": self.settings.max_iterations}
        sense = np.zeros(dense.lower.size, dtype=c_int)
        sense[:6] = 5  # equality
        start = None if warm is None or warm.shape != (data.n, 3) else warm.ravel()
        model.setup(dense.h, np.zeros(3 * data.n), dense.a, dense.upper, dense.lower, sense,
                    primal_start=start)
        self._model = model
        self._mask = data.mask.copy()
        self._full = bool(self._mask.all())
        self.setups += 1
        return model
