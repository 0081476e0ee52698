"""The closed loop of Figure 2 (studies.loop.closed_loop) on the paper's Section 7 maneuver.

Bound on the load position error (ideal ropes, exact load model): the load receives the
allocated forces, so ``m xi_ddot = f + gust - m g e3`` with ``f = m (v_xi + g e3)`` met to the
allocator's tolerance, and each axis of ``e = xi_r - xi`` obeys
``e'' + k_d e' + k_p e = -gust_axis / m``. With the scenario's critically damped gains the
impulse response ``h(t) = t exp(-w t)`` (``w^2 = k_p``) is non-negative, so
``|e_axis| <= ||h||_1 max|gust_axis| / m = rho / (m k_p)`` (the loop starts on the reference).
With rho = 2 N, m = 3 kg, k_p = 1 that is 0.667 m; the test allows 2 % for the zero-order
hold at 50 Hz.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from allocation import AllocationStatus, Allocator, Outcome
from studies.errors import DivergenceError, ScenarioError
from studies.loop.closed_loop import simulate
from studies.loop.comparison import DEFAULT_ALLOCATORS
from studies.scenario import Scenario

from . import paper_reference

PAPER = Scenario.paper()
TIMING = ("alloc_time", "control_time", "dynamics_time")


@pytest.fixture(scope="module")
def paper_runs():
    """The full 62.8 s paper maneuver once per allocator (shared by the tests below)."""
    return {spec: simulate(PAPER, spec) for spec in DEFAULT_ALLOCATORS}


def _gust_bound(scenario: Scenario) -> float:
    return max(scenario.wind.amplitude) / (scenario.load.mass * scenario.load_control.kp_position)


@pytest.mark.parametrize("spec", DEFAULT_ALLOCATORS)
def test_paper_maneuver_keeps_every_allocator_inside_the_derived_bounds(paper_runs, spec):
    result = paper_runs[spec]
    ts = result.timeseries
    n = PAPER.n
    assert result.completed, result.error
    assert len(ts) == round(PAPER.simulation.duration / PAPER.simulation.dt)
    # rope forces point upward (13) at every sample, for every rope
    fz = ts[[f"F{i}_z" for i in range(1, n + 1)]].to_numpy()
    assert fz.min() >= -1e-6
    # the equality (10) holds at every sample (OSQP to its own tolerance)
    tol = 1e-4 if spec.startswith("qp:backend=osqp") else 1e-6
    assert ts.alloc_equality.max() <= tol
    assert (ts.alloc_status.isin(["optimal", "inaccurate"])).all()
    # load position error per axis within rho / (m k_p), see the module docstring
    for axis in "xyz":
        err = (ts[f"ref_{axis}"] - ts[f"load_{axis}"]).abs().max()
        assert err <= 1.02 * _gust_bound(PAPER), (axis, err)
    # adaptive weights stay bounded and finite
    weights = ts[[c for c in ts.columns if c.endswith(("_Wxi", "_Weta"))]].to_numpy()
    assert np.isfinite(weights).all() and weights.max() < 5.0


def test_bound_is_nearly_reached_so_it_is_not_vacuous(paper_runs):
    ts = paper_runs["sqp"].timeseries
    worst = max((ts[f"ref_{a}"] - ts[f"load_{a}"]).abs().max() for a in "xyz")
    assert worst > 0.5 * _gust_bound(PAPER)


def test_adaptive_element_cuts_quad_tracking_error_under_model_mismatch():
    """Controller model: 0.8 x the quad-rotors' mass, 0.7 x their inertia; gusts on; same
    seed. Switching the SHL-NN on must lower the quads' RMS tracking error by >= 30 %."""
    mismatch = PAPER.with_values({"model.quad_mass": 0.8, "model.quad_inertia": 0.7,
                                  "simulation.duration": 45.0})
    on = simulate(mismatch, "qp:backend=daqp").summary["quad_track_rms"]
    off = simulate(mismatch.with_values({"adaptive.enabled": False}),
                   "qp:backend=daqp").summary["quad_track_rms"]
    assert on <= 0.7 * off, (on, off)


def test_elastic_soft_ropes_keep_the_load_on_track_and_the_ropes_taut():
    soft = PAPER.with_values({"rope.model": "elastic", "rope.stiffness": 20.0,
                              "rope.damping": 4.4})
    result = simulate(soft, "sqp")
    s = result.summary
    assert result.completed
    assert s["load_pos_max"] <= 1.2 * _gust_bound(soft)
    assert s["load_att_max"] < 0.1
    assert s["rope_force_min"] > 5.0  # never slack
    ts = result.timeseries
    # at t = 0 the quads sit where the rope pulls the allocated force: start() places them
    # for its own solve, and the first sample re-solves warm-started from it, so the two
    # agree to the solver's tolerance (a placement 1 mm off would be 2.5e-3 here)
    first = ts.iloc[0]
    for i in range(1, soft.n + 1):
        assert first[f"T{i}"] == pytest.approx(first[f"F{i}"], rel=1e-5)


def test_same_scenario_and_seed_give_identical_results():
    short = PAPER.with_values({"simulation.duration": 4.0, "model.quad_mass": 0.9})
    a = simulate(short, "sqp").timeseries.drop(columns=list(TIMING))
    b = simulate(short, "sqp").timeseries.drop(columns=list(TIMING))
    assert a.equals(b)
    c = simulate(short.with_values({"simulation.seed": 7}), "sqp").timeseries
    assert not a.equals(c.drop(columns=list(TIMING)))  # the seed reaches the NN weights


class _FailsAt(Allocator):
    """A stub allocator: the pseudo-inverse, except that it fails on chosen samples."""

    name = "stub"
    constraint_set = "equality"

    def __init__(self, failing: set[int]):
        super().__init__()
        self.failing, self.calls = failing, 0

    def _solve(self, problem):
        self.calls += 1
        if self.calls - 1 in self.failing:
            return Outcome(None, AllocationStatus.FAILED, 0, "stub failure")
        forces = np.linalg.lstsq(problem.equality_matrix, problem.wrench, rcond=None)[0]
        return Outcome(forces.reshape(problem.n, 3), AllocationStatus.OPTIMAL, 1)


def test_a_failed_allocation_holds_the_last_good_forces_and_is_recorded():
    short = PAPER.with_values({"simulation.duration": 1.0})
    result = simulate(short, _FailsAt({10, 11, 12}))  # call 0 is the initial state's
    ts = result.timeseries
    failed = ts.index[ts.alloc_status == "failed"].tolist()
    assert failed == [9, 10, 11]
    forces = ts[[f"F{i}_{a}" for i in range(1, 5) for a in "xyz"]].to_numpy()
    for k in failed:
        np.testing.assert_array_equal(forces[k], forces[8])
    assert result.summary["alloc_failures"] == 3
    assert np.isfinite(forces).all()


class _DegradedAt(_FailsAt):
    """Answers ``degraded`` (usable forces, the closest wrench) at the given calls."""

    def _solve(self, problem):
        out = super()._solve(problem)
        if out.status is AllocationStatus.FAILED:
            forces = np.linalg.lstsq(problem.equality_matrix, problem.wrench, rcond=None)[0]
            return Outcome(forces.reshape(problem.n, 3), AllocationStatus.DEGRADED, 1, "stub")
        return out


def test_degraded_answers_are_flown_and_counted_apart_from_failures():
    short = PAPER.with_values({"simulation.duration": 1.0})
    result = simulate(short, _DegradedAt({10, 11, 12}))
    assert (result.timeseries.alloc_status == "degraded").sum() == 3
    assert result.summary["alloc_degraded"] == 3
    assert result.summary["alloc_failures"] == 0


def test_a_diverging_run_raises_and_keeps_what_it_computed():
    storm = PAPER.with_values({"wind.amplitude": (400.0, 400.0, 400.0),
                               "wind.centre": (1.0, 1.0, 1.0), "simulation.duration": 5.0})
    with pytest.raises(DivergenceError) as info:
        simulate(storm, "qp:backend=daqp")
    partial = info.value.partial
    assert partial is not None and not partial.completed
    assert 0 < len(partial.timeseries) < 250
    assert "t = " in partial.error


def test_bad_allocator_argument_raises_a_scenario_error():
    with pytest.raises(ScenarioError, match="allocator"):
        simulate(PAPER, 42)  # type: ignore[arg-type]


def _close(actual: np.ndarray, expected: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Where ``actual`` differs from ``expected`` by more than 1e-6 relative (relative to the
    value, with the column's own size as the floor near zero crossings)."""
    bound = paper_reference.RTOL * np.maximum(np.abs(expected), scale)
    return np.abs(actual - expected) > np.maximum(bound, paper_reference.SOLVER_NOISE)


@pytest.mark.parametrize("spec", DEFAULT_ALLOCATORS)
def test_paper_maneuver_reproduces_the_stored_reference(paper_runs, spec):
    metrics, series, columns = paper_reference.load()
    result = paper_runs[spec]
    got = paper_reference.pinned_metrics(result)
    assert set(got) == set(metrics[spec])
    for name, expected in metrics[spec].items():
        value = got[name]
        if isinstance(expected, float) and np.isnan(expected):
            assert np.isnan(value), name
            continue
        bound = max(paper_reference.RTOL * abs(expected), paper_reference.SOLVER_NOISE)
        assert abs(value - expected) <= bound, (name, value, expected)
    stored = series[spec]
    now = paper_reference.pinned_series(result, PAPER.n)
    assert now.shape == stored.shape and columns == paper_reference.series_columns(PAPER.n)
    scale = np.abs(stored).max(axis=0)
    bad = _close(now, stored, scale)
    rows, cols = np.nonzero(bad)
    assert not bad.any(), [(columns[j], int(i)) for i, j in zip(rows, cols, strict=True)][:10]


def test_every_stage_of_a_sample_is_timed_and_the_columns_add_up():
    from studies.loop.timer import STAGES

    result = simulate(PAPER.with_values({"simulation.duration": 0.2}), "qp:backend=daqp")
    s = result.summary
    stages = [s[f"time_{name}"] for name in STAGES]
    assert all(v > 0 for v in stages)
    assert s["time_allocation"] == pytest.approx(s["time_allocate"])
    assert s["time_control"] == pytest.approx(s["time_wrench"] + s["time_command"]
                                              + s["time_quads"])
    assert s["time_dynamics"] == pytest.approx(s["time_plant"])
    assert sum(stages) <= s["wall_time"]


_UNCOMPILED = """
import json, sys, warnings
warnings.simplefilter("ignore")
from dynamics import system_kernel
from studies.loop.closed_loop import simulate
from studies.scenario import Scenario
scenario = Scenario.paper().with_values(json.loads(sys.argv[1]))
result = simulate(scenario, "qp:backend=daqp")
print(json.dumps({"compiled": hasattr(system_kernel.rk4, "signatures"),
                  "series": result.timeseries[json.loads(sys.argv[2])].to_numpy().tolist()}))
"""


@pytest.mark.parametrize("rope", ["ideal", "elastic"])
def test_with_numba_disabled_the_same_numerics_run_as_python_and_agree(rope):
    """One implementation: NUMBA_DISABLE_JIT=1 runs the kernels as plain Python (debugging,
    coverage), and they give the compiled loop's numbers."""
    import json
    import os
    import subprocess
    import sys

    from dynamics import system_kernel

    values = {"simulation.duration": 0.1, "wind.centre": [0.05, 0.05, 0.05]}
    if rope == "elastic":
        values.update({"rope.model": "elastic", "rope.stiffness": 200.0, "rope.damping": 20.0})
    columns = paper_reference.series_columns(PAPER.n)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", _UNCOMPILED, json.dumps(values),
                          json.dumps(columns)], env=env, capture_output=True, text=True,
                         check=True)
    uncompiled = json.loads(out.stdout)
    assert uncompiled["compiled"] is False and hasattr(system_kernel.rk4, "signatures")
    compiled = simulate(PAPER.with_values(values), "qp:backend=daqp").timeseries[columns]
    np.testing.assert_allclose(np.array(uncompiled["series"]), compiled.to_numpy(),
                               rtol=1e-9, atol=1e-9)


_SPECIALISATIONS = """
import json, sys, warnings
warnings.simplefilter("ignore")
from numba.core.registry import CPUDispatcher
from studies.loop.closed_loop import simulate
from studies.loop.comparison import DEFAULT_ALLOCATORS
from studies.scenario import Scenario
paper = Scenario.paper().with_values({"simulation.duration": 0.1})
elastic = paper.with_values({"rope.model": "elastic", "rope.stiffness": 20.0,
                             "rope.damping": 5.0})
for scenario in (paper, elastic):
    for spec in DEFAULT_ALLOCATORS:
        simulate(scenario, spec)
seen, more = set(), {}
for name, module in list(sys.modules.items()):
    if name.split(".")[0] not in ("allocation", "control", "dynamics", "squadlift", "studies"):
        continue
    for obj in list(vars(module).values()):
        if isinstance(obj, CPUDispatcher) and id(obj) not in seen:
            seen.add(id(obj))
            if len(obj.signatures) > 1:
                more[obj.py_func.__module__ + "." + obj.py_func.__name__] = [
                    str(sig) for sig in obj.signatures]
print(json.dumps(more))
"""


def test_every_kernel_a_run_calls_is_compiled_for_one_type_of_arguments():
    """A kernel handed arrays of other layouts or writability on different paths is
    compiled (and cached) once per type: each costs its compile on a machine's first run.
    The loop and every default allocator, on ideal and elastic ropes, keep to one."""
    import json
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", _SPECIALISATIONS], capture_output=True,
                         text=True, check=True)
    assert json.loads(out.stdout) == {}


def test_a_run_gives_the_same_numbers_whatever_blas_threads_the_caller_allows():
    """A study's workers run with one BLAS thread; a run in the caller's process must give
    their numbers (SLSQP's BLAS calls sum in another order on more threads, and after a
    failure on elastic ropes that difference grows into another outcome)."""
    from threadpoolctl import threadpool_info, threadpool_limits

    scenario = Scenario.paper().with_values({"simulation.duration": 0.3,
                                             "rope.model": "elastic",
                                             "rope.stiffness": 100.0})
    runs = []
    for threads in (1, 4):
        with threadpool_limits(limits=threads):
            if threads > 1 and max((p["num_threads"] for p in threadpool_info()),
                                   default=1) < 2:
                pytest.skip("no BLAS here runs more than one thread")
            runs.append(simulate(scenario, "sqp").timeseries)
    numbers = [r.drop(columns=[c for c in r.columns if c.endswith("_time")]) for r in runs]
    pd.testing.assert_frame_equal(numbers[0], numbers[1], check_exact=True)
