"""A reusable SLSQP workspace for the ``"sqp"`` allocator (Kraft's SLSQP, as in scipy).

``SLSQPDriver`` runs scipy's SLSQP on a smooth program that writes its own values into
preallocated arrays (see ``SmoothProgram`` below). Two ways to drive the same algorithm:

- ``direct=True`` calls scipy's compiled SLSQP step ``scipy.optimize._slsqplib.slsqp``
  (scipy >= 1.16) in the same reverse-communication loop that ``scipy.optimize.minimize``
  runs, on buffers allocated once per problem size. It skips ``minimize``'s per-call set-up
  (constraint triage, ``ScalarFunction``, finite-difference wrappers, a fresh workspace) and
  its per-evaluation wrappers, which cost more than the iterations themselves for four ropes
  (measured, warm-started, four ropes: 0.40 ms against 1.05 ms median per whole ``solve``).
  The iterates are identical to ``minimize``'s (a test pins it).
- ``direct=False`` calls the public ``scipy.optimize.minimize(method="SLSQP")`` with the
  same analytic derivatives. It is the fallback when the private entry point is missing or
  its signature changed (a ``TypeError`` on the first call switches this driver over).

Exit modes (``SLSQP_MODES``) are Kraft's; 0 is success.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.optimize import minimize

try:  # scipy >= 1.16: the C rewrite of SLSQP with a dict of state variables
    from scipy.optimize._slsqplib import slsqp as _slsqp_step
except ImportError:  # pragma: no cover - older scipy
    _slsqp_step = None

DIRECT_AVAILABLE = _slsqp_step is not None
"""Whether scipy's compiled SLSQP step can be called directly."""

SLSQP_MODES: dict[int, str] = {
    -1: "Gradient evaluation required (g & a)",
    0: "Optimization terminated successfully",
    1: "Function evaluation required (f & c)",
    2: "More equality constraints than independent variables",
    3: "More than 3*n iterations in LSQ subproblem",
    4: "Inequality constraints incompatible",
    5: "Singular matrix E in LSQ subproblem",
    6: "Singular matrix C in LSQ subproblem",
    7: "Rank-deficient equality constraint subproblem HFTI",
    8: "Positive directional derivative for linesearch",
    9: "Iteration limit reached",
}


class SmoothProgram(Protocol):
    """A smooth program ``min f(x)`` s.t. ``c_eq(x) = 0``, ``c_in(x) >= 0``, box bounds.

    ``constraints`` ``(m,)`` stacks the ``meq`` equalities first; ``jacobian`` ``(m, nv)``.
    """

    nv: int
    meq: int
    mineq: int

    def value(self, x: np.ndarray, constraints: np.ndarray) -> float:
        """``f(x)``; writes the constraint values into ``constraints`` ``(m,)``."""

    def gradient(self, x: np.ndarray, grad: np.ndarray, jacobian: np.ndarray) -> None:
        """Writes ``grad f(x)`` ``(nv,)`` and the constraint Jacobian ``(m, nv)`` in place."""


@dataclass(frozen=True)
class SLSQPRun:
    """One SLSQP run: final point ``x`` ``(nv,)``, exit ``mode``, major iterations."""

    x: np.ndarray
    mode: int
    iterations: int
    objective: float

    @property
    def converged(self) -> bool:
        return self.mode == 0

    @property
    def message(self) -> str:
        return f"SLSQP mode {self.mode}: {SLSQP_MODES.get(self.mode, 'unknown exit mode')}"


class SLSQPDriver:
    """SLSQP workspace for programs with ``nv`` variables, ``meq`` equalities and ``mineq``
    inequalities; reuse it across samples of the same size."""

    def __init__(self, nv: int, meq: int, mineq: int, direct: bool | None = None):
        self.nv, self.meq, self.mineq = nv, meq, mineq
        self.direct = DIRECT_AVAILABLE if direct is None else bool(direct and DIRECT_AVAILABLE)
        n, m = nv, meq + mineq
        self._m = m
        # workspace sizes exactly as scipy.optimize._slsqp_py._minimize_slsqp computes them
        size = (n * (n + 1) // 2 + 3 * m * n - (m + 5 * n + 7) * meq + 9 * m + 8 * n * n
                + 35 * n + meq * meq + 28)
        if mineq == 0:
            size += 2 * n * (n + 1)
        self._buffer = np.zeros(max(size, 1))
        self._indices = np.zeros(max(m + 2 * n + 2, 1), dtype=np.int32)
        self._mult = np.zeros(max(1, m + 2 * n + 2))
        self._jac = np.zeros((max(1, m), n), order="F")
        self._con = np.zeros(max(1, m))
        self._grad = np.zeros(n)
        self._no_lower, self._no_upper = np.full(n, np.nan), np.full(n, np.nan)

    def run(self, program: SmoothProgram, x0: np.ndarray, lower: np.ndarray,
            upper: np.ndarray, ftol: float, max_iterations: int) -> SLSQPRun:
        """Minimise ``program`` from ``x0`` ``(nv,)`` within ``lower <= x <= upper`` ``(nv,)``
        (``nan`` or ``inf`` where unbounded). The returned ``x`` is clipped to the box."""
        if self.direct:
            try:
                return self._run_direct(program, x0, lower, upper, ftol, max_iterations)
            except TypeError:  # the private signature changed (a test forces it)
                self.direct = False
        return self._run_public(program, x0, lower, upper, ftol, max_iterations)

    # -- the compiled step in scipy's own reverse-communication loop -------------------------
    def _run_direct(self, program: SmoothProgram, x0: np.ndarray, lower: np.ndarray,
                    upper: np.ndarray, ftol: float, max_iterations: int) -> SLSQPRun:
        boxed = bool(np.isfinite(lower).any() or np.isfinite(upper).any())
        if boxed:
            lo = np.where(np.isfinite(lower), lower, -np.inf)
            up = np.where(np.isfinite(upper), upper, np.inf)
            xl = np.where(np.isfinite(lower), lower, np.nan)  # the C code reads nan as "none"
            xu = np.where(np.isfinite(upper), upper, np.nan)
            x = np.clip(x0, lo, up)
        else:  # no box (every sqp program): nothing to clip
            xl, xu = self._no_lower, self._no_upper
            x = np.array(x0, dtype=float)
        state = {"acc": ftol, "alpha": 0.0, "f0": 0.0, "gs": 0.0, "h1": 0.0, "h2": 0.0,
                 "h3": 0.0, "h4": 0.0, "t": 0.0, "t0": 0.0, "tol": 10.0 * ftol, "exact": 0,
                 "inconsistent": 0, "reset": 0, "iter": 0, "itermax": int(max_iterations),
                 "line": 0, "m": self._m, "meq": self.meq, "mode": 0, "n": self.nv}
        buffer, indices, mult = self._buffer, self._indices, self._mult
        buffer.fill(0.0)
        indices.fill(0)
        mult.fill(0.0)
        grad, jac, con = self._grad, self._jac, self._con
        fx = program.value(x, con)
        program.gradient(x, grad, jac)
        step = _slsqp_step
        while True:
            step(state, fx, grad, jac, con, x, mult, xl, xu, buffer, indices)
            mode = state["mode"]
            if mode == 1:
                fx = program.value(x, con)
            elif mode == -1:
                program.gradient(x, grad, jac)
            else:
                break
        return SLSQPRun(x=np.clip(x, lo, up) if boxed else x, mode=int(mode),
                        iterations=int(state["iter"]), objective=float(fx))

    # -- the public API ---------------------------------------------------------------------
    def _run_public(self, program: SmoothProgram, x0: np.ndarray, lower: np.ndarray,
                    upper: np.ndarray, ftol: float, max_iterations: int) -> SLSQPRun:
        m, meq, n = self._m, self.meq, self.nv
        con = np.zeros(max(1, m))
        jac = np.zeros((max(1, m), n))
        grad = np.zeros(n)

        def fun(x: np.ndarray) -> tuple[float, np.ndarray]:
            fx = program.value(x, con)
            program.gradient(x, grad, jac)
            return fx, grad.copy()

        def values(x: np.ndarray) -> np.ndarray:
            program.value(x, con)
            return con[:m].copy()

        def jacobian(x: np.ndarray) -> np.ndarray:
            program.gradient(x, grad, jac)
            return jac[:m].copy()

        constraints = []
        if meq:
            constraints.append({"type": "eq", "fun": lambda x: values(x)[:meq],
                                "jac": lambda x: jacobian(x)[:meq]})
        if m > meq:
            constraints.append({"type": "ineq", "fun": lambda x: values(x)[meq:],
                                "jac": lambda x: jacobian(x)[meq:]})
        bounds = [(lo if np.isfinite(lo) else None, up if np.isfinite(up) else None)
                  for lo, up in zip(lower, upper, strict=True)]
        res = minimize(fun, x0, jac=True, method="SLSQP", bounds=bounds,
                       constraints=constraints,
                       options={"ftol": ftol, "maxiter": int(max_iterations)})
        lo = np.where(np.isfinite(lower), lower, -np.inf)
        up = np.where(np.isfinite(upper), upper, np.inf)
        return SLSQPRun(x=np.clip(res.x, lo, up), mode=int(res.status),
                        iterations=int(res.nit), objective=float(res.fun))
