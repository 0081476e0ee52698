"""``"sqp"``: the paper's exact non-linear program (10)-(15), solved by SLSQP.

    minimise sum_i |F_i|                                        (14)
    s.t.     sum_i F_i = f,  sum_i (R p_i) x F_i = tau           (10), world frame
             c_i |F_i|^2 - (a_i . F_i)^2 >= 0                    (12), NOTES section 3
             F_iz >= 0                                          (13)
             |F_i|^2 <= max_force_i^2,  F_i = 0 out of service

The program (smoothed norm, analytic derivatives, scaling) is in ``allocation.sqp_program``,
what is reused between samples in ``allocation.sqp_layout``, the starting points in
``allocation.sqp_start`` and the SLSQP workspace in ``allocation.sqp_driver``. As in the
paper, each sample starts from the previous sample's solution. This module reads SLSQP's
exit into a status and works around its known weak points:

- it stalls from a zero start, so no rope ever starts at zero (``sqp_start``);
- it stalls on dependent equality rows, so a rank-deficient (10) (fewer than three ropes,
  or tie points on a line) keeps its independent rows, and a wrench outside their span is
  ``infeasible`` (an exact certificate);
- it can report success after a failed line search at a point that is not stationary, so a
  converged point must also pass a KKT test (``RopeProgram.stationarity``); a point that is
  usable but not certified gets one more run, rescaled at that point ("polish");
- it reports an infeasible wrench as an iteration limit or a line-search failure, so when it
  reaches no usable point a PHASE ONE minimises the equality residual under the
  inequalities from a feasible start: a least residual clearly above tolerance returns
  ``infeasible`` (a LOCAL certificate: the feasible set is non-convex); otherwise SLSQP
  restarts from the phase-one point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .base import Allocator, Outcome
from .errors import AllocationError
from .problem import AllocationProblem
from .rates import NO_RATES, rate_options
from .result import AllocationStatus
from .sqp_driver import SLSQPDriver, SLSQPRun
from .sqp_layout import RopeLayout
from .sqp_program import PhaseOne, RopeProgram, SampleRates
from .sqp_start import cone_start, warm_start

FEASIBILITY_TOLERANCE = 1e-6
"""N (N m for torque rows): ``optimal`` needs (10) and (12)/(13)/bound violations below it."""
INACCURATE_TOLERANCE = 1e-3
"""Relative to ``max(1, |wrench|_inf)``: violations up to it still give usable forces
(``inaccurate``); a phase-one residual above it is ``infeasible``."""
STATIONARITY_TOLERANCE = 1e-2
"""``optimal`` needs ``RopeProgram.stationarity`` below it (measured: <= 3e-3 at converged
points of random feasible problems, ~1 at the false convergences it is there to catch)."""
START_FLOOR = 1e-2
"""Smallest cold-start force per rope, as a fraction of ``max(1, |f|) / k`` N."""


@dataclass(frozen=True)
class _Workspace:
    layout: RopeLayout
    main: SLSQPDriver
    phase_one: SLSQPDriver


class SQPAllocator(Allocator):
    """The exact program (10)-(15) by SLSQP, analytic derivatives, warm-started.

    Parameters
    ----------
    tolerance : float
        SLSQP's ``ftol`` (> 0, < 1e-2): it stops when the objective changes by less than this
        (N) and the constraint rows (all scaled to N) violate by less in sum. The default
        1e-8 keeps (10) and (12)/(13) within 1e-6 with margin and the objective within
        about 1e-7 N of the local optimum (measured against ``tolerance=1e-13``).
    max_iterations : int
        Major SLSQP iterations per run (>= 1). A solve makes one run when all goes well, at
        most three (main, polish or phase one, restart).
    smoothing : float
        ``eps`` (N, > 0, < 1) of the smooth norm ``sqrt(|F|^2 + eps^2)``; ``objective`` is
        always reported with the exact norm, ``cost`` is the smoothed value.
    warm_start : bool
        Start from the previous solution (the paper's choice) rather than a cold start.
    rate_weight, max_change, max_turn : float or None
        Rate-aware allocation against the previous answer (``allocation.rates``; off by
        default), as smooth SLSQP rows (``sqp_program.SampleRates``).
    """

    name = "sqp"
    constraint_set = "original"

    def __init__(self, tolerance: float = 1e-8, max_iterations: int = 200,
                 smoothing: float = 1e-3, warm_start: bool = True, rate_weight: float = 0.0,
                 max_change: float | None = None, max_turn: float | None = None):
        super().__init__()
        self.rates = rate_options(rate_weight, max_change, max_turn)
        self.tolerance = _positive("tolerance", tolerance, upper=1e-2)
        if isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer)):
            raise AllocationError("max_iterations", max_iterations, "must be an integer")
        if max_iterations < 1:
            raise AllocationError("max_iterations", max_iterations, "must be >= 1")
        self.max_iterations = int(max_iterations)
        self.smoothing = _positive("smoothing", smoothing, upper=1.0)
        if not isinstance(warm_start, (bool, np.bool_)):
            raise AllocationError("warm_start", warm_start, "must be True or False")
        self.warm_start = bool(warm_start)
        self._workspace: _Workspace | None = None
        self._workspace_key: tuple | None = None
        self._torque_phase: tuple[tuple[int, int], SLSQPDriver] | None = None

    def options(self) -> dict[str, object]:
        """The options that differ from the defaults (so the default label is ``sqp``)."""
        current = {"tolerance": self.tolerance, "max_iterations": self.max_iterations,
                   "smoothing": self.smoothing, "warm_start": self.warm_start}
        defaults = {"tolerance": 1e-8, "max_iterations": 200, "smoothing": 1e-3,
                    "warm_start": True}
        return {**{k: v for k, v in current.items() if v != defaults[k]},
                **self.rates.options()}

    def _reset(self) -> None:
        self._workspace = None
        self._workspace_key = None

    def seed(self, forces: np.ndarray) -> None:
        """Start the next ``solve`` from ``forces`` ``(n, 3)`` (e.g. a known feasible
        allocation, or another allocator's answer) instead of the previous solution.

        Ignored when ``warm_start`` is false; the next problem must have ``n`` ropes.
        """
        try:
            arr = np.array(forces, dtype=float)
        except (TypeError, ValueError) as exc:
            raise AllocationError("forces", forces, "is not numeric") from exc
        if arr.ndim != 2 or arr.shape[1:] != (3,) or not np.all(np.isfinite(arr)):
            raise AllocationError("forces", forces, "must be a finite (n, 3) array")
        self._previous = arr

    # -- one sample -------------------------------------------------------------------------
    def _solve(self, problem: AllocationProblem) -> Outcome:
        if not np.any(problem.wrench):
            return Outcome(np.zeros((problem.n, 3)), AllocationStatus.OPTIMAL, 0,
                           "zero wrench: all ropes slack is the exact optimum", cost=0.0)
        work = self._workspace_for(problem)
        program = self.program(problem, work)
        if program.unreachable > FEASIBILITY_TOLERANCE:
            return Outcome(None, AllocationStatus.INFEASIBLE, 0,
                           f"(10) has rank {program.meq} < 6 for these {program.k} ropes and "
                           f"the wrench has a component of {program.unreachable:.3g} outside "
                           "what they can produce")
        return _Session(self, problem, program, work).solve()

    def _least_residual(self, problem: AllocationProblem, force: np.ndarray | None,
                        start: np.ndarray | None) -> Outcome:
        """A residual phase of SLSQP (``allocation.sqp_priority``)."""
        from .sqp_priority import sqp_least_residual

        return sqp_least_residual(self, problem, force, start)

    def _priority_driver(self, nv: int, mineq: int) -> SLSQPDriver:
        """An SLSQP workspace with three equality rows (the torque phase), kept per size."""
        key = (nv, mineq)
        if self._torque_phase is None or self._torque_phase[0] != key:
            self._torque_phase = (key, SLSQPDriver(nv, 3, mineq))
        return self._torque_phase[1]

    def program(self, problem: AllocationProblem, work: _Workspace) -> RopeProgram:
        """The smooth program of ``problem``, with this sample's rate limits if any."""
        return RopeProgram(problem, work.layout, self.smoothing, self._sample_rates(problem))

    def _sample_rates(self, problem: AllocationProblem) -> SampleRates | None:
        """This sample's extra rows: the rate limits (when they apply) and the problem's
        carrier cone and lie cone (when it has them)."""
        slope = problem.carrier_slope
        carrier = None if slope is None else (slope, problem.carrier_lift)
        act = problem.mask
        lie = (problem.lying[act], problem.lie_angle) if problem.has_lie_cone else None
        if self.rates.applies(self._previous, problem.n):
            return SampleRates(self.rates, self._previous[act],
                               self.rates.turning(self._previous, act)[act], carrier, lie)
        if carrier is None and lie is None:
            return None
        k = int(act.sum())
        return SampleRates(NO_RATES, np.zeros((k, 3)), np.zeros(k, dtype=bool), carrier, lie)

    def _workspace_for(self, problem: AllocationProblem) -> _Workspace:
        rates = self._sample_rates(problem)
        extra = 0 if rates is None else rates.rows
        key = (RopeLayout.key(problem), extra)
        if self._workspace is None or key != self._workspace_key:
            layout = RopeLayout.of(problem)
            self._workspace = _Workspace(
                layout=layout,
                main=SLSQPDriver(layout.nv, layout.meq, layout.mineq + extra),
                phase_one=SLSQPDriver(layout.nv, PhaseOne.meq, layout.mineq + extra),
            )
            self._workspace_key = key
        return self._workspace


class _Session:
    """One ``solve``: its runs, and the reading of their exits into an ``Outcome``."""

    def __init__(self, allocator: SQPAllocator, problem: AllocationProblem,
                 program: RopeProgram, work: _Workspace):
        self.allocator = allocator
        self.problem = problem
        self.program = program
        self.work = work
        fx, fy, fz = problem.force.tolist()
        self.loose = INACCURATE_TOLERANCE * max(1.0, *map(abs, problem.wrench.tolist()))
        self.floor = START_FLOOR * max(1.0, math.sqrt(fx * fx + fy * fy + fz * fz)) / program.k
        self.runs: list[tuple[str, SLSQPRun]] = []

    def solve(self) -> Outcome:
        alloc, problem, program = self.allocator, self.problem, self.program
        cold = alloc.previous is None or not alloc.warm_start
        if cold:
            x0 = cone_start(problem, program, self.floor)
        else:
            x0 = warm_start(alloc.previous, problem, program, 0.1 * alloc.smoothing,
                            alloc.smoothing)
        run = self.run(self.work.main, x0, "cold" if cold else "warm")
        status, note = self.verdict(run)
        if status is AllocationStatus.OPTIMAL:
            return self.outcome(run, status, note)
        if status is AllocationStatus.INACCURATE:
            # usable but not certified: one more run from there, rescaled at that point
            polish = self.run(self.work.main, run.x, "polish")
            polished, polish_note = self.verdict(polish)
            if polished is AllocationStatus.OPTIMAL or (
                    polished is AllocationStatus.INACCURATE and self.miss(polish) < self.miss(run)):
                return self.outcome(polish, polished, polish_note)
            return self.outcome(run, status, note)
        # no usable point: the least residual of (10) the ropes can reach, from a feasible start
        start = x0 if cold else cone_start(problem, program, self.floor)
        phase = self.run(self.work.phase_one, start, "phase one")
        residual = program.residual(phase.x)
        if residual > self.loose:
            if phase.mode in (0, 8):  # converged, or no descent left: a local minimum
                return self.outcome(None, AllocationStatus.INFEASIBLE,
                                    f"phase one stopped at a least residual of (10) of "
                                    f"{residual:.3g} > {self.loose:.3g}: no forces satisfy "
                                    "(10)-(13) near it (a LOCAL certificate)")
            return self.outcome(None, AllocationStatus.FAILED,
                                f"phase one did not converge (residual {residual:.3g})")
        run = self.run(self.work.main, phase.x, "restart")
        status, note = self.verdict(run)
        if status is not None:
            return self.outcome(run, status, note)
        if program.violation(phase.x) <= self.loose:
            return self.outcome(phase, AllocationStatus.INACCURATE,
                                f"restart failed; phase-one point, residual {residual:.3g}")
        return self.outcome(None, AllocationStatus.FAILED, "SLSQP reached no usable point")

    def run(self, driver: SLSQPDriver, start: np.ndarray, label: str) -> SLSQPRun:
        """One SLSQP run from forces ``start`` ``(3k,)``, in variables scaled at ``start``;
        the returned ``x`` is in forces."""
        program, alloc = self.program, self.allocator
        y0 = program.scale_at(start)
        target = program if driver is self.work.main else PhaseOne(program)
        run = driver.run(target, y0, -program.free, program.free, alloc.tolerance,
                         alloc.max_iterations)
        run = SLSQPRun(program.unscale(run.x), run.mode, run.iterations, run.objective)
        self.runs.append((label, run))
        return run

    def miss(self, run: SLSQPRun) -> float:
        return max(self.program.residual(run.x), self.program.violation(run.x))

    def verdict(self, run: SLSQPRun) -> tuple[AllocationStatus | None, str]:
        """Read SLSQP's exit and the point's accuracy into a status; ``None`` when the point
        is not usable (residual or violation above the loose tolerance)."""
        program = self.program
        residual = program.residual(run.x)
        violation = program.violation(run.x)
        tight = FEASIBILITY_TOLERANCE
        feasible = residual <= tight and violation <= tight
        if run.converged and feasible:
            kkt = program.stationarity(run.x)
            if kkt <= STATIONARITY_TOLERANCE:
                return AllocationStatus.OPTIMAL, ""
            return AllocationStatus.INACCURATE, (
                f"feasible, but not a KKT point (stationarity {kkt:.3g} > "
                f"{STATIONARITY_TOLERANCE:g})")
        if residual <= self.loose and violation <= self.loose:
            what = "converged" if run.converged else f"stopped (mode {run.mode})"
            return AllocationStatus.INACCURATE, (
                f"{what} with residual {residual:.3g}, violation {violation:.3g} "
                f"(optimal needs both <= {tight:g} and mode 0)")
        return None, ""

    def outcome(self, run: SLSQPRun | None, status: AllocationStatus, note: str) -> Outcome:
        history = "; ".join(f"{label}: {r.message}, {r.iterations} it" for label, r in self.runs)
        message = history + (f"; {note}" if note else "")
        iterations = sum(r.iterations for _, r in self.runs)
        if run is None:
            return Outcome(None, status, iterations, message)
        return Outcome(self.program.forces(run.x, self.problem.n), status, iterations, message,
                       cost=self.program.objective(run.x))


def _positive(name: str, value: object, upper: float) -> float:
    if isinstance(value, bool):
        raise AllocationError(name, value, "must be a number, not a bool")
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise AllocationError(name, value, "is not a number") from exc
    if not (np.isfinite(number) and 0.0 < number < upper):
        raise AllocationError(name, value, f"must be finite, > 0 and < {upper:g}")
    return number
