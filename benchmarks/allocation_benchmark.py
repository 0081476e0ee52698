#!/usr/bin/env python3
"""Benchmark every allocator and backend on one fixed sequence of wrenches.

The sequence: 2,000 samples of the paper's helix flight (Section 7: rho = 10 m, Omega = 0.1
rad/s, V_c = 0.1 m/s) for one 62.8 s turn, with the wrench a perfect load controller would
ask -- f = m (xi_ddot_r + g e3) - gust, tau_w = Q^-T (J_eta eta_ddot_r + C) -- under the
paper's gust pulses (49) scaled by --gust (default 3, i.e. 6 N pulses) and a small attitude
wobble (roll/pitch +-0.05 rad at 0.5 rad/s) so the geometry moves. n > 4 ropes sit on the
perimeter of the paper's 4 m x 2 m rectangle (studies.scenario.layouts.rectangle).

Per allocator and n it prints: median and p95 of ``solve_time`` (the whole solve call), the
failures (status not optimal/inaccurate), max equality residual, max violation of the
ORIGINAL constraints (12) in N of perpendicular miss and (13) in N, and the objective's
ratio to the best ORIGINAL-feasible objective found by any allocator at that sample (mean
and max), and the median number of convex programs per call (``passes``, for ``socp``).
Rows marked ``[cold]`` solve every sample from a cold start (``reset()`` first: no previous
answer, solver workspace rebuilt), as the survivability maps do; the others warm-start from
the previous sample, as the loop does. Timing ratios are taken inside one run, since the
machine is shared and noisy.

    python benchmarks/allocation_benchmark.py [--samples 2000] [--sizes 4 8 16 32]

``--split [ALLOCATOR ...]`` instead records the allocation problems of one closed-loop paper
maneuver and replays them through each allocator, splitting the time of ``solve`` into the
backend solver's own calls (DAQP, OSQP, Clarabel, the SLSQP step; timed around the calls,
and the time the solver reports for itself where it does) and the allocator's wrapper
(matrix assembly, solver updates, statuses, the ``Allocation``):

    python benchmarks/allocation_benchmark.py --split
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import time
import warnings

import numpy as np
import pandas as pd

from allocation import AllocationProblem, make_allocator
from dynamics.rigid_body import RigidBody
from dynamics.rotations import world_rate_map_inverse_transpose
from dynamics.wind import GaussianGust
from studies.scenario import PAPER_TIE_POINTS
from studies.scenario.layouts import rectangle

ALLOCATORS = [
    "sqp",
    "socp:cone=inscribed,backend=clarabel",
    "socp:cone=inscribed,backend=cvxpy",
    "socp:cone=linearized,backend=clarabel",
    "socp:cone=linearized,backend=cvxpy",
    "socp:cone=linearized,backend=clarabel,passes=1",
    "qp:backend=osqp",
    "qp:backend=daqp",
    "qp:backend=proxqp",
    "pinv",
]
COLD = [
    "sqp",
    "socp:cone=inscribed,backend=clarabel",
    "socp:cone=linearized,backend=clarabel",
]
"""Allocators also run cold (``[cold]`` rows)."""
LINEARIZED = "socp:cone=linearized,backend=clarabel"
FEASIBLE_TOL = 1e-6


def wrench_sequence(samples: int, gust_scale: float, duration: float = 2 * np.pi / 0.1):
    """``(times, attitudes (k, 3), forces (k, 3), torques (k, 3))`` along the helix."""
    load = RigidBody(3.0, np.diag([1.04, 4.04, 5.0]), name="load")  # physical plate (quiet)
    gust = GaussianGust.paper()
    rho, omega = 10.0, 0.1  # the climb (0.1 m/s) asks no force: constant velocity
    t = np.linspace(0.0, duration, samples)
    wob = 0.05
    eta = np.column_stack([wob * np.sin(0.5 * t), wob * np.cos(0.5 * t), omega * t])
    eta_d = np.column_stack([wob * 0.5 * np.cos(0.5 * t), -wob * 0.5 * np.sin(0.5 * t),
                             np.full_like(t, omega)])
    eta_dd = np.column_stack([-wob * 0.25 * np.sin(0.5 * t), -wob * 0.25 * np.cos(0.5 * t),
                              np.zeros_like(t)])
    acc = np.column_stack([-rho * omega**2 * np.sin(omega * t), -rho * omega**2 * np.cos(omega * t),
                           np.zeros_like(t)])
    forces = np.empty((samples, 3))
    torques = np.empty((samples, 3))
    for k in range(samples):
        wind = gust_scale * np.asarray(gust.force(float(t[k])))
        forces[k] = load.mass * (acc[k] + load.gravity * np.array([0, 0, 1.0])) - wind
        tau_eta = load.inertia_eta(eta[k]) @ eta_dd[k] + load.coriolis(eta[k], eta_d[k])
        torques[k] = world_rate_map_inverse_transpose(eta[k]) @ tau_eta
    return t, eta, forces, torques


def problems_for(n: int, eta: np.ndarray, forces: np.ndarray, torques: np.ndarray):
    from dynamics.rotations import rotation

    tie = np.array(PAPER_TIE_POINTS) if n == 4 else rectangle(n)
    rots = rotation(eta)
    return [AllocationProblem(tie, rots[k], forces[k], torques[k], 4.0, 3.5)
            for k in range(len(forces))]


def run(spec: str, problems: list[AllocationProblem], cold: bool = False) -> pd.DataFrame:
    allocator = make_allocator(spec)
    rows = []
    gc.disable()
    try:
        for k, problem in enumerate(problems):
            if cold:
                allocator.reset()
            result = allocator.solve(problem)
            v = result.violations
            rows.append((k, result.solve_time, result.found, result.objective, v.equality,
                         v.sphere, v.upward, result.iterations,
                         getattr(allocator, "last_passes", np.nan)))
    finally:
        gc.enable()
    label = f"{spec} [cold]" if cold else spec
    return pd.DataFrame(rows, columns=["sample", "solve_time", "found", "objective", "equality",
                                       "sphere", "upward", "iterations", "passes"]
                        ).assign(allocator=label)


SPLIT = ["sqp", "socp:cone=inscribed,backend=clarabel", "socp:cone=linearized,backend=clarabel",
         "qp:backend=osqp", "qp:backend=daqp"]
"""Allocators of the ``--split`` table (the loop's default ones that have a backend solver)."""


class _BackendClock:
    """Adds up the wall time of the backend solvers' own calls (DAQP's ``update``/``solve``,
    OSQP's data updates and ``solve``, Clarabel's ``update``/``solve``, scipy's compiled
    SLSQP step) and the time the solver reports for itself (DAQP ``solve_time``, OSQP
    ``run_time``). It wraps the solver objects the backend modules hold (their private
    attributes: a benchmark's instrumentation, not an API)."""

    def __init__(self) -> None:
        self.calls = 0.0
        self.own = 0.0
        self.has_own = False

    def timed(self, call, *args, **kwargs):
        start = time.perf_counter()
        out = call(*args, **kwargs)
        self.calls += time.perf_counter() - start
        return out

    def install(self) -> None:
        import types

        import clarabel
        import daqp

        import allocation.qp_daqp as qp_daqp
        import allocation.qp_osqp as qp_osqp
        import allocation.socp_clarabel as socp_clarabel
        import allocation.sqp_driver as sqp_driver

        clock = self

        class Model(daqp.Model):
            def setup(self, *args, **kwargs):
                return clock.timed(super().setup, *args, **kwargs)

            def update(self, *args, **kwargs):
                return clock.timed(super().update, *args, **kwargs)

            def solve(self):
                out = clock.timed(super().solve)
                clock.own += out[3]["solve_time"]
                clock.has_own = True
                return out

        qp_daqp.daqp = types.SimpleNamespace(Model=Model)

        class Raw:
            def __init__(self, raw):
                self._raw = raw

            def update_data_vec(self, *args):
                return clock.timed(self._raw.update_data_vec, *args)

            def update_data_mat(self, *args):
                return clock.timed(self._raw.update_data_mat, *args)

            def solve(self):
                out = clock.timed(self._raw.solve)
                clock.own += self._raw.info.run_time
                clock.has_own = True
                return out

            def __getattr__(self, name):
                return getattr(self._raw, name)

        setup = qp_osqp.OSQPWorkspace.__init__

        def workspace(self, *args, **kwargs):
            setup(self, *args, **kwargs)
            if self._raw is not None:
                self._raw = Raw(self._raw)

        qp_osqp.OSQPWorkspace.__init__ = workspace

        class Solver:
            def __init__(self, *args):
                self._solver = clock.timed(clarabel.DefaultSolver, *args)

            def update(self, **kwargs):
                return clock.timed(self._solver.update, **kwargs)

            def solve(self):
                return clock.timed(self._solver.solve)

            def __getattr__(self, name):
                return getattr(self._solver, name)

        names = [name for name in dir(clarabel)
                 if not name.startswith("__") and name != "DefaultSolver"]
        socp_clarabel.clarabel = types.SimpleNamespace(
            **{name: getattr(clarabel, name) for name in names}, DefaultSolver=Solver)
        step = sqp_driver._slsqp_step
        sqp_driver._slsqp_step = lambda *args: clock.timed(step, *args)


def loop_problems(duration: float | None = None) -> list[AllocationProblem]:
    """The allocation problems of one closed-loop paper maneuver (qp on DAQP), in order."""
    from studies.loop.closed_loop import simulate
    from studies.scenario import Scenario

    scenario = Scenario.paper()
    if duration is not None:
        scenario = scenario.with_values({"simulation.duration": duration})
    allocator = make_allocator("qp:backend=daqp")
    problems: list[AllocationProblem] = []
    solve = allocator.solve

    def recording(problem):
        problems.append(problem)
        return solve(problem)

    allocator.solve = recording  # type: ignore[method-assign]
    simulate(scenario, allocator)
    return problems


def split_table(specs: list[str], problems: list[AllocationProblem], repeat: int = 3,
                warmup: int = 200) -> pd.DataFrame:
    """Per allocator, microseconds per ``solve`` on ``problems`` (replayed in order, warm):
    the whole call (``solve_us``), the backend solver's own calls (``backend_us``), what
    the solver reports for itself (``solver_own_us``, NaN when it reports nothing usable)
    and the rest, the allocator's own Python and compiled code (``wrapper_us``). Of
    ``repeat`` replays (each by a new allocator) the fastest is kept."""
    clock = _BackendClock()
    clock.install()
    rows = []
    for spec in specs:
        allocator = make_allocator(spec)
        for problem in problems[:warmup]:
            allocator.solve(problem)
        best = None
        for _ in range(repeat):
            allocator = make_allocator(spec)
            clock.calls = clock.own = 0.0
            clock.has_own = False
            total = 0.0
            gc.disable()
            try:
                for problem in problems:
                    total += allocator.solve(problem).solve_time
            finally:
                gc.enable()
            per = 1e6 / len(problems)
            row = {"allocator": allocator.label, "solve_us": total * per,
                   "backend_us": clock.calls * per,
                   "solver_own_us": clock.own * per if clock.has_own else np.nan,
                   "wrapper_us": (total - clock.calls) * per}
            if best is None or row["solve_us"] < best["solve_us"]:
                best = row
        rows.append(best)
    return pd.DataFrame(rows).set_index("allocator")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=2000)
    parser.add_argument("--sizes", type=int, nargs="+", default=[4, 8, 16, 32])
    parser.add_argument("--gust", type=float, default=3.0, help="gust amplitude scale")
    parser.add_argument("--allocators", nargs="+", default=ALLOCATORS)
    parser.add_argument("--cold", nargs="*", default=COLD,
                        help="allocators also run from a cold start at every sample")
    parser.add_argument("--cold-samples", type=int, default=500,
                        help="every k-th sample of the sequence for the cold rows (count)")
    parser.add_argument("--csv", help="also write the per-sample table here")
    parser.add_argument("--split", nargs="*", metavar="ALLOCATOR",
                        help="only the wrapper/backend split on the closed-loop paper "
                             "maneuver's own problems (default: " + " ".join(SPLIT) + ")")
    parser.add_argument("--split-duration", type=float, default=None,
                        help="seconds of the maneuver recorded for --split (default: all)")
    parser.add_argument("--split-repeat", type=int, default=3,
                        help="replays per allocator for --split (the fastest is kept)")
    args = parser.parse_args(argv)
    if args.split is not None:
        warnings.simplefilter("ignore")
        problems = loop_problems(args.split_duration)
        print(f"# {len(problems)} allocation problems of the closed-loop paper maneuver "
              f"(qp on DAQP), replayed warm, best of {args.split_repeat}; microseconds per "
              f"solve; load average "
              f"{os.getloadavg()}")
        table = split_table(args.split or SPLIT, problems, args.split_repeat)
        with pd.option_context("display.width", 200, "display.float_format", "{:.1f}".format):
            print(table.to_string())
        print(f"# load average after: {os.getloadavg()}")
        return 0

    _, eta, forces, torques = wrench_sequence(args.samples, args.gust)
    print(f"# {args.samples} wrenches, helix + gust x{args.gust}; "
          f"numpy {np.__version__}; python {sys.version.split()[0]}")
    all_rows = []
    for n in args.sizes:
        problems = problems_for(n, eta, forces, torques)
        frames = []
        for spec in args.allocators:
            start = time.perf_counter()
            frame = run(spec, problems)
            frame["wall"] = time.perf_counter() - start
            frames.append(frame.assign(n=n))
        step = max(1, len(problems) // max(1, args.cold_samples))
        picked = problems[::step]
        for spec in args.cold:
            frame = run(spec, picked, cold=True)
            frame["sample"] = frame["sample"] * step  # the same sample numbers as warm
            frames.append(frame.assign(n=n))
        table = pd.concat(frames, ignore_index=True)
        feasible = ((table.equality <= FEASIBLE_TOL * 30) & (table.sphere <= FEASIBLE_TOL * 10)
                    & (table.upward <= FEASIBLE_TOL * 10) & table.found)
        best = table[feasible].groupby("sample").objective.min()
        table["ratio"] = table.objective / table["sample"].map(best)
        all_rows.append(table)
        summary = table.groupby("allocator", sort=False).agg(
            median_ms=("solve_time", lambda s: 1e3 * s.median()),
            p95_ms=("solve_time", lambda s: 1e3 * s.quantile(0.95)),
            failures=("found", lambda s: int((~s).sum())),
            max_equality=("equality", "max"),
            max_sphere_N=("sphere", "max"),
            max_upward_N=("upward", "max"),
            ratio_mean=("ratio", "mean"),
            ratio_max=("ratio", "max"),
            iterations=("iterations", "median"),
            passes=("passes", "median"),
        )
        ref = summary.median_ms.get("socp:cone=inscribed,backend=clarabel", np.nan)
        summary["x_socp_clarabel"] = summary.median_ms / ref
        print(f"\n## n = {n}")
        with pd.option_context("display.width", 200, "display.max_columns", 20,
                               "display.float_format", "{:.4g}".format):
            print(summary.to_string())
        pairs = [("socp:cone=inscribed,backend=cvxpy", "socp:cone=inscribed,backend=clarabel"),
                 ("socp:cone=linearized,backend=cvxpy", "socp:cone=linearized,backend=clarabel")]
        for slow, fast in pairs:
            if slow in summary.index and fast in summary.index:
                print(f"speed-up {fast} over {slow}: "
                      f"{summary.median_ms[slow] / summary.median_ms[fast]:.1f}x (same run)")
        both = table.pivot_table(index="sample", columns="allocator", values="objective")
        for mine, ref in ((LINEARIZED, "sqp"), (f"{LINEARIZED} [cold]", "sqp"),
                          (f"{LINEARIZED} [cold]", "sqp [cold]")):
            if mine in both and ref in both:
                gap = (both[mine] / both[ref] - 1.0).dropna()
                print(f"{mine} vs {ref} objective: mean {100 * gap.mean():+.4f}%, "
                      f"median {100 * gap.median():+.5f}%, max {100 * gap.max():+.4f}% "
                      f"({len(gap)} samples)")
    if args.csv:
        pd.concat(all_rows).to_csv(args.csv, index=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
