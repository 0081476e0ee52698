"""The failure study: redistribution in the closed loop, the failure metrics on a constructed
time series, the spec's validation, resuming, the command line, and what happens when rope 1
is cut at 30 s in the paper's maneuver.

Closed-loop checks fly 1 s (failure at 0.5 s); the paper-maneuver pins fly 34 s (the cut at
30 s needs the 30 s before it), four runs and one intact reference, once for the module.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from allocation.sqp import INACCURATE_TOLERANCE
from studies.cli import main
from studies.errors import ScenarioError
from studies.failure import (
    CSV,
    FAILURE_COLUMNS,
    METRICS_FILE,
    FailureSpec,
    RecoverySettings,
    failure_metrics,
    gust_error_bound,
    load_failure_table,
    run_failure_study,
)
from studies.failure.survivability_map import SurvivabilityGrid, survivability
from studies.loop.closed_loop import simulate
from studies.scenario import FailureEvent, Scenario

FOUND = ("optimal", "inaccurate")


def _cut(scenario: Scenario, time: float, delay: float, agent: int = 0, **values) -> Scenario:
    events = [{"agent": agent, "time": time, "kind": "rope_cut", "detection_delay": delay}]
    return scenario.with_values({**values, "failures": events})


SHORT = Scenario.paper().with_values({"simulation.duration": 1.0})

TUMBLING = pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning",
                                     "ignore:invalid value encountered:RuntimeWarning")
"""A quad-rotor that flips overflows numpy before the loop stops the run: expected here."""


# -- redistribution in the loop --------------------------------------------------------------
@TUMBLING
@pytest.mark.parametrize("allocator", ["sqp", "qp:backend=daqp"])
def test_after_detection_the_failed_rope_gets_exactly_zero_and_10_holds_among_survivors(
        allocator):
    # the exact program's redistribution: without the survivors' carrier cones, which make
    # some of these wrenches out of reach (degraded) on purpose
    ts = simulate(_cut(SHORT, 0.5, 0.1, **{"failure_response.carrier": False}),
                  allocator).timeseries
    dt = float(ts.t[1] - ts.t[0])
    cut = ts.t >= 0.5 - 1e-9
    detected = ts.t >= 0.6 + dt / 2
    during = cut & (ts.t < 0.6 - dt / 2)
    # the plant loses the rope at once ...
    np.testing.assert_array_equal(ts.loc[cut, ["T1_x", "T1_y", "T1_z"]].to_numpy(), 0.0)
    # ... the allocator still counts on it during the delay, not after
    assert ts.loc[during, "F1"].min() > 1.0
    assert ts.loc[during, "active1"].all()
    assert not ts.loc[detected, "active1"].any()
    np.testing.assert_array_equal(ts.loc[detected, ["F1_x", "F1_y", "F1_z"]].to_numpy(), 0.0)
    found = detected & ts.alloc_status.isin(FOUND)
    assert found.sum() >= 0.9 * detected.sum()
    assert ts.loc[found, "alloc_equality"].max() < 1e-6  # (10) with the survivors alone
    assert ts.loc[detected, ["F2", "F3", "F4"]].sum(axis=1).min() > 29.0  # they carry m g


@TUMBLING
@pytest.mark.parametrize("allocator", ["sqp", "socp:cone=linearized", "qp:backend=daqp"])
def test_after_detection_every_survivor_force_lies_in_its_carrier_cone(allocator):
    """The default response's carrier cone: from detection on, the static tilt each survivor
    needs to hold its allocated force, atan(|F_h| / (m_q g + F_z)), stays within
    failure_response.carrier_tilt; the failed agent's reference parks further out."""
    scenario = _cut(SHORT, 0.5, 0.0)
    ts = simulate(scenario, allocator).timeseries
    lift = scenario.quad.mass * 9.81
    detected = ts.t >= 0.5 - 1e-9
    tilts = []
    for i in (2, 3, 4):
        f = ts.loc[detected, [f"F{i}_x", f"F{i}_y", f"F{i}_z"]].to_numpy()
        tilts.append(np.arctan2(np.hypot(f[:, 0], f[:, 1]), lift + f[:, 2]))
    assert np.max(tilts) <= scenario.failure_response.carrier_tilt + 1e-6


def test_after_detection_a_cut_agent_parks_beyond_its_rope_length_and_none_keeps_it():
    """failure_response.park: the cut agent's reference moves park_distance further out on a
    smooth path (it leaves the space the survivors' ropes sweep); with park off it stays."""
    base = _cut(Scenario.paper().with_values({"simulation.duration": 4.0}), 0.5, 0.0)

    def reach(scenario: Scenario) -> np.ndarray:
        ts = simulate(scenario, "sqp").timeseries
        ref = ts[["q1_ref_x", "q1_ref_y", "q1_ref_z"]].to_numpy()
        load = ts[["load_x", "load_y", "load_z"]].to_numpy()
        return np.linalg.norm(ref - load, axis=1)

    parked, kept = reach(base), reach(base.with_values({"failure_response.park": False}))
    assert parked[-1] > kept[-1] + 2.0
    assert np.abs(np.diff(parked)).max() < 0.2  # no jump: at most 10 m/s at 50 Hz


def test_an_infeasible_redistribution_is_a_status_and_the_loop_flies_on_its_best_forces():
    """12 N per rope: the three survivors cannot hold 3 kg (the centre of mass lies on the
    p2-p4 diagonal, so rope 3 carries ~0 and ropes 2 and 4 would need 14.7 N each). With the
    exact priority (no prioritised wrench) the loop holds the last good forces."""
    result = simulate(_cut(SHORT, 0.5, 0.0, **{"allocation.max_force": 12.0,
                                               "failure_response.prioritised": False}), "sqp")
    assert result.completed  # no exception: the run flew to the end
    ts = result.timeseries
    assert ts.t.iloc[-1] == pytest.approx(0.98)
    cut = ts.t >= 0.5 - 1e-9
    status = ts.alloc_status[cut]
    assert status.iloc[0] == "infeasible"
    assert set(status) <= {"infeasible", "ill-posed"}
    last_good = ts[~cut].iloc[-1]
    held = [f"F{i}_{a}" for i in (2, 3, 4) for a in "xyz"]
    np.testing.assert_array_equal(ts.loc[cut, held].to_numpy(),
                                  np.tile(last_good[held].to_numpy(dtype=float),
                                          (int(cut.sum()), 1)))
    np.testing.assert_array_equal(ts.loc[cut, ["F1_x", "F1_y", "F1_z"]].to_numpy(), 0.0)
    metrics = failure_metrics(ts, _cut(SHORT, 0.5, 0.0).failures, 4)
    assert metrics["alloc_infeasible"] == (status == "infeasible").sum() > 0
    assert metrics["first_unallocated"] == 0.0
    assert metrics["outcome"] == "not recovered"


# -- metrics on a constructed time series ----------------------------------------------------
def _series() -> pd.DataFrame:
    """10 s at 0.1 s, 3 agents; agent 0 fails at t = 4 (detected at 4.5)."""
    t = np.round(np.arange(0.0, 10.0, 0.1), 10)
    k = len(t)
    err = np.full(k, 0.1)
    err[t == 2.0] = 0.25                        # the pre-failure peak: threshold 0.5
    err[(t >= 4.0) & (t <= 6.0)] = 0.3
    err[t == 5.0] = 1.5                         # the post-failure peak
    err[t == 6.0] = 0.8                         # the last sample above the threshold
    att = np.where(t >= 4.0, 0.2, 0.01)
    att[t == 4.3] = 0.7
    status = np.array(["optimal"] * k, dtype=object)
    status[t == 3.0] = "infeasible"             # before the failure: not counted
    status[t == 4.2] = "infeasible"
    status[t == 4.4] = "failed"
    status[(t >= 4.6) & (t <= 4.7)] = "ill-posed"
    status[t == 4.8] = "inaccurate"
    data = {"t": t, "load_pos_err": err, "load_att_err": att, "alloc_status": status,
            "alloc_equality": np.where(np.isin(status, FOUND), 1e-9, 5.0)}
    data["alloc_equality"][t == 5.5] = 3e-7
    for i in (1, 2, 3):
        data[f"F{i}"] = np.full(k, 10.0)
        data[f"T{i}"] = np.full(k, 10.0)
        data[f"q{i}_err"] = np.full(k, 0.1)
        data[f"q{i}_phi"] = np.zeros(k)
        data[f"q{i}_theta"] = np.zeros(k)
        data[f"q{i}_sat"] = np.zeros(k, dtype=int)
        data[f"q{i}_x"] = np.full(k, 10.0 * i)
        data[f"q{i}_y"] = np.zeros(k)
        data[f"q{i}_z"] = np.zeros(k)
    data["F1"] = np.where(t >= 4.5, 0.0, 10.0)
    data["T1"] = np.where(t >= 4.0, 0.0, 500.0)   # the failed rope: never a survivor's peak
    data["T2"][t == 7.0] = 42.0
    data["F3"][t == 3.0] = 99.0                   # before the failure: not counted
    data["F3"][t == 8.0] = 37.0
    data["q2_err"][t == 6.5] = 12.0
    data["q3_phi"][t == 7.5] = 1.2
    data["q3_theta"][t == 7.5] = 0.9
    data["q2_sat"][(t >= 5.0) & (t < 5.3)] = 2
    data["q3_sat"][(t >= 5.2) & (t < 5.4)] = 1
    data["q1_x"][t == 4.5] = 19.0                 # 1 m from agent 1 (the failed quad)
    data["q3_x"][t == 9.0] = 23.0                 # 3 m from agent 1 (two survivors)
    data["q3_x"][t == 1.0] = 20.5                 # before the failure: not counted
    return pd.DataFrame(data)


EVENT = (FailureEvent(agent=0, time=4.0, kind="rope_cut", detection_delay=0.5),)


def test_failure_metrics_of_a_constructed_series():
    m = failure_metrics(_series(), EVENT, 3, RecoverySettings(factor=2.0, floor=0.1, hold=1.0))
    assert m["pre_failure_pos_max"] == 0.25
    assert m["recovery_threshold"] == 0.5
    assert m["recovery_time"] == pytest.approx(2.1)    # last above at 6.0, below from 6.1
    # the load recovers and nobody flips, but survivor 3 tilts past max_tilt (0.6 rad)
    assert m["recovered"] and m["survivors_upright"] and not m["survivors_in_envelope"]
    assert m["completed"] and m["outcome"] == "load only"
    assert m["pos_err_peak"] == 1.5
    post = _series().load_pos_err[_series().t >= 4.0]
    assert m["pos_err_rms"] == pytest.approx(float(np.sqrt(np.mean(post**2))))
    assert m["att_err_peak"] == 0.7
    assert m["survivor_tension_peak"] == 42.0
    assert m["survivor_allocated_peak"] == 37.0
    assert m["separation_min"] == pytest.approx(3.0)
    assert m["separation_min_all"] == pytest.approx(1.0)
    assert (m["alloc_infeasible"], m["alloc_failed"], m["alloc_ill_posed"]) == (1, 1, 2)
    assert m["first_unallocated"] == pytest.approx(0.2)
    assert m["first_ill_posed"] == pytest.approx(0.6)
    assert m["survivor_track_max"] == 12.0
    assert m["survivor_tilt_max"] == pytest.approx(math.acos(math.cos(1.2) * math.cos(0.9)))
    assert m["survivor_saturated"] == 4              # 5.0, 5.1, 5.2, 5.3: any survivor
    assert m["failed_force_after_detection"] == 0.0
    assert m["equality_after_detection"] == pytest.approx(3e-7)  # found samples only
    assert not m["diverged"] and math.isnan(m["diverged_at"])
    assert m["simulated_time"] == pytest.approx(10.0)


def test_the_default_floor_is_what_the_gusts_can_do_to_the_intact_load():
    paper = Scenario.paper()
    assert gust_error_bound(paper) == pytest.approx(math.sqrt(3) * 2.0 / (3.0 * 1.0))
    assert RecoverySettings().floor_for(paper) == pytest.approx(1.1547, abs=1e-4)
    assert RecoverySettings().floor_for(paper.with_values({"wind.enabled": False})) == 0.1
    assert RecoverySettings(floor=0.3).floor_for(paper) == 0.3
    # an underdamped loop overshoots: its L1 gain exceeds 1 / k_p
    soft = paper.with_values({"load_control.kd_position": 0.5})
    assert gust_error_bound(soft) > 2.0 * gust_error_bound(paper)
    thin = failure_metrics(_series(), EVENT, 3, scenario=paper)
    assert thin["recovery_threshold"] == pytest.approx(1.1547, abs=1e-4)


def test_recovery_needs_the_hold_a_complete_run_and_survivors_in_their_envelope_apart():
    series = _series()
    late = series.copy()
    late.loc[late.t == 9.2, "load_pos_err"] = 0.9    # below only for the last 0.7 s
    m = failure_metrics(late, EVENT, 3)
    assert not m["recovered"] and math.isnan(m["recovery_time"])
    assert m["outcome"] == "not recovered"
    m = failure_metrics(series, EVENT, 3, diverged=True)
    assert not m["recovered"] and m["outcome"] == "diverged"
    assert m["diverged_at"] == pytest.approx(9.9)
    flipped = series.copy()
    flipped.loc[flipped.t == 8.0, "q2_theta"] = 2.0
    m = failure_metrics(flipped, EVENT, 3)
    assert m["recovered"] and not m["survivors_upright"] and m["outcome"] == "load only"
    level = series.copy()
    level.loc[level.t == 7.5, ["q3_phi", "q3_theta"]] = (0.3, 0.4)  # tilt 0.49 <= 0.6
    m = failure_metrics(level, EVENT, 3)
    assert m["survivors_in_envelope"] and m["outcome"] == "recovered"
    close = level.copy()
    close.loc[close.t == 9.0, "q3_x"] = 20.5        # two survivors 0.5 m apart
    assert failure_metrics(close, EVENT, 3)["outcome"] == "load only"
    short = failure_metrics(level, EVENT, 3, scenario=Scenario.paper().with_values(
        {"simulation.duration": 12.0}))             # stopped 2 s short of its duration
    assert not short["completed"] and short["outcome"] == "load only"
    quiet = series.copy()
    quiet["load_pos_err"] = 0.1
    m = failure_metrics(quiet, EVENT, 3, RecoverySettings(floor=0.2))
    assert m["recovery_threshold"] == 0.2 and m["recovery_time"] == 0.0
    early = failure_metrics(series[series.t < 4.0], EVENT, 3)  # ended before the failure
    assert math.isnan(early["pos_err_peak"]) and not early["recovered"]


# -- the spec ----------------------------------------------------------------------------------
@pytest.mark.parametrize(("text", "field"), [
    ('colour = "red"', "colour"),
    ('allocators = ["nosuch"]', "allocators[0]"),
    ('allocators = ["sqp", "sqp"]', "allocators[1]"),
    ("agents = [4]", "agents[0]"),
    ("agents = [0, [1, 1]]", "agents[1]"),
    ("agents = 0", "agents"),
    ("times = [30.0, 70.0]", "times[1]"),
    ("times = [-1.0]", "times[0]"),
    ("delays = [0.0, -0.1]", "delays[1]"),
    ("delays = [0.1, 0.1]", "delays"),
    ('kinds = ["rope_cut", "explosion"]', "kinds[1]"),
    ('ropes = ["rubber"]', "ropes[0]"),
    ('ropes = [{model = "elastic", stifness = 10.0}]', "ropes[0].stifness"),
    ('ropes = [{model = "elastic", stiffness = -10.0}]', "ropes[0]"),
    ('force_limits = ["none", "lots"]', "force_limits[1]"),
    ("force_limits = [-5.0]", "force_limits[0]"),
    ("force_limits = [{thrust_reserve = 0.99}]", "force_limits[0]"),
    ("[overrides]\nrope.stifness = 1.0", "overrides.rope.stifness"),
    ("[overrides]\nfailures = []", "overrides.failures"),
    ("[recovery]\nfactr = 2.0", "recovery.factr"),
    ("[recovery]\nfloor = -0.1", "recovery.floor"),
    ("[scenario]\nrope.stifness = 1.0", "scenario.rope.stifness"),
    ("seeds = [0, -1]", "seeds[1]"),
    ("seeds = [2, 2]", "seeds"),
    ('seeds = ["one"]', "seeds[0]"),
    ("seeds = []", "seeds"),
])
def test_a_bad_spec_names_its_key(text, field):
    with pytest.raises(ScenarioError) as info:
        FailureSpec.from_toml(text + "\n")
    assert info.value.field == field


def test_runs_cross_every_setting_with_distinct_ids_and_scenarios():
    spec = FailureSpec.from_toml("""
allocators = ["sqp", "qp:backend=daqp"]
agents = [0, [1, 3]]
times = [1.0]
delays = [0.0, 0.2]
kinds = ["rope_cut", "motor_loss"]
ropes = ["ideal", {model = "elastic", stiffness = 150.0}]
force_limits = ["none", "thrust", 20.0]
[overrides]
simulation.duration = 2.0
""")
    tasks = spec.runs()
    assert len(tasks) == 2 * 1 * 2 * 2 * 2 * 3 * 2  # agents, times, ... allocators
    assert len({t.run_id for t in tasks}) == len(tasks)
    assert [t.allocator for t in tasks[:2]] == ["sqp", "qp:backend=daqp"]  # innermost
    params = dict(tasks[-1].params)
    assert params["agents"] == "1+3" and params["ropes"] == "2+4"
    scenario = Scenario.from_dict(tasks[-1].scenario, "")
    assert [(e.agent, e.time, e.kind, e.detection_delay) for e in scenario.failures] == \
        [(1, 1.0, "motor_loss", 0.2), (3, 1.0, "motor_loss", 0.2)]
    assert scenario.rope.model == "elastic" and scenario.rope.stiffness == 150.0
    assert scenario.rope_force_bound() == 20.0 and params["force_limit"] == "max_force"
    assert {t.seed for t in tasks} == {Scenario.paper().simulation.seed}
    thrust = Scenario.from_dict(tasks[2].scenario, "")
    assert dict(tasks[2].params)["force_limit"] == "thrust"
    assert thrust.rope_force_bound() == pytest.approx(36.3119, abs=1e-3)
    assert Scenario.from_dict(tasks[0].scenario, "").rope_force_bound() is None


def test_seeds_repeat_every_condition_and_leave_the_run_ids_of_the_base_seed_alone():
    text = """allocators = ["sqp", "pinv"]
times = [1.0]
delays = [0.0, 0.1]
[overrides]
simulation.duration = 2.0
"""
    plain = FailureSpec.from_toml(text)
    seeded = FailureSpec.from_toml("seeds = [0, 3, 7]\n" + text)
    assert seeded.count() == 3 * plain.count() == len(seeded.runs())
    tasks = seeded.runs()
    assert len({t.run_id for t in tasks}) == len(tasks)
    assert [t.seed for t in tasks[:6]] == [0, 0, 3, 3, 7, 7]  # allocators innermost
    for task in tasks:
        assert Scenario.from_dict(task.scenario, "").simulation.seed == task.seed
        assert task.row()["seed"] == task.seed
    # the base's seed (0) gives the runs a spec without seeds gives, ids included
    assert [t.run_id for t in tasks if t.seed == 0] == [t.run_id for t in plain.runs()]
    assert seeded.to_dict()["seeds"] == [0, 3, 7] and plain.seeds == (0,)


@TUMBLING
def test_a_study_writes_its_table_and_resumes_without_simulating(tmp_path):
    spec = FailureSpec.from_toml("""
allocators = ["pinv"]
times = [0.2]
delays = [0.0, 0.1]
[overrides]
simulation.duration = 0.4
""")
    out = tmp_path / "study"
    first = run_failure_study(spec, out, progress=False, figures=True)
    assert (first.computed, first.skipped, first.failed) == (2, 0, 0)
    table = load_failure_table(out)
    assert list(table.columns) == list(FAILURE_COLUMNS)
    assert list(table.detection_delay) == [0.0, 0.1]
    assert (out / "manifest.json").is_file() and (out / "figures" / "outcomes.png").is_file()
    assert len(list((out / "figures" / "transients").glob("*.png"))) == 2
    assert len(list((out / "figures" / "forces").glob("*.png"))) == 2
    for rid in table.run_id:
        assert (out / "runs" / rid / "timeseries.parquet").is_file()
        saved = json.loads((out / "runs" / rid / METRICS_FILE).read_text())
        assert saved["settings"] == {"factor": 2.0, "floor": None, "hold": 1.0}
    again = run_failure_study(spec, out, progress=False, figures=False)
    assert (again.computed, again.skipped) == (0, 2)
    pd.testing.assert_frame_equal(again.table.drop(columns="run_id"),
                                  first.table.drop(columns="run_id"))
    # other recovery settings: new metrics from the saved series, no new simulation
    stricter = FailureSpec(**{**spec.__dict__, "recovery": RecoverySettings(floor=0.5)})
    third = run_failure_study(stricter, out, progress=False, figures=False)
    assert (third.computed, third.skipped) == (0, 2)
    assert set(third.table.recovery_threshold) == {0.5}


@TUMBLING
def test_runs_that_differ_only_in_response_or_seed_get_their_own_figures_and_rows(tmp_path,
                                                                                   capsys):
    spec = tmp_path / "two.toml"
    spec.write_text('allocators = ["pinv"]\ntimes = [0.1]\nresponses = ["none", "flyable"]\n'
                    "seeds = [0, 1]\n[overrides]\nsimulation.duration = 0.2\n")
    out = tmp_path / "out"
    assert main(["failure", str(spec), "--out", str(out), "--jobs", "1", "-q"]) == 0
    printed = capsys.readouterr().out
    table = load_failure_table(out)
    assert sorted(zip(table.response, table.seed, strict=True)) == [
        ("flyable", 0), ("flyable", 1), ("none", 0), ("none", 1)]
    # one transient figure per condition (not one for all four runs), the console table
    # tells them apart
    assert len(list((out / "figures" / "transients").glob("*.png"))) == 4
    assert "response" in printed and "seed" in printed
    assert sum(line.count("flyable") for line in printed.splitlines()) == 2
    count = int((table.outcome == "recovered").sum())
    assert f"recovered: pinv {count} of 4; in all {count} of 4" in printed


def test_cli_runs_a_study_and_refuses_a_bad_spec_with_one_line(tmp_path, capsys):
    spec = tmp_path / "tiny.toml"
    spec.write_text('allocators = ["pinv"]\ntimes = [0.1]\n[overrides]\n'
                    "simulation.duration = 0.2\n")
    out = tmp_path / "out"
    assert main(["failure", str(spec), "--out", str(out), "--jobs", "1", "-q",
                 "--no-figures"]) == 0
    printed = capsys.readouterr().out
    assert "outcome" in printed and f"wrote {out}" in printed
    assert (out / CSV).is_file() and not (out / "figures").exists()
    spec.write_text("delays = [-1.0]\n")
    assert main(["failure", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("squadlift: error: delays[0]=-1.0")
    assert main(["failure", str(tmp_path / "missing.toml")]) == 2
    assert "cannot be read" in capsys.readouterr().err


# -- the paper maneuver: rope 1 cut at 30 s ---------------------------------------------------
PAPER_34 = Scenario.paper().with_values({"simulation.duration": 34.0,
                                         "allocation.force_limit": "thrust",
                                         "failure_response.strategy": "none"})
"""The loop WITHOUT a failure response (what the tests below pin; the default response is
pinned in tests/test_failure_response.py)."""


@pytest.fixture(scope="module")
def paper_cut(tmp_path_factory):
    """sqp, thrust bound 36.3 N, rope 1 cut at 30 s: delays 0 and 0.1 s x ideal and elastic
    ropes (4 s after the cut), and the intact run for reference."""
    spec = FailureSpec(base=PAPER_34, allocators=("sqp",), agents=(0,), times=(30.0,),
                       delays=(0.0, 0.1), ropes=("ideal", "elastic"),
                       force_limits=("thrust",))
    out = tmp_path_factory.mktemp("paper_cut")
    result = run_failure_study(spec, out, progress=False, figures=False)
    table = result.table.set_index(["detection_delay", "rope_model"])
    intact = simulate(PAPER_34, "sqp").timeseries
    return table, out, intact


@pytest.mark.slow
@TUMBLING
def test_paper_cut_without_delay_ideal_ropes_is_invisible_to_the_load(paper_cut):
    """Ideal ropes and no delay: whenever the survivors' allocation is found the load receives
    exactly the wrench it asks, so its error is the intact loop's. Bound: 1 mm from the
    intact run (what a held sample may add), so never above the recovery threshold, the
    derived gust bound 1.15 m (which the intact run obeys). The survivors pay for it:
    quad-rotor 3 must hold a ~0 N rope whose (16) point swings around the tie point, it
    saturates and flips (tilt past pi/2)."""
    table, out, intact = paper_cut
    row = table.loc[(0.0, "ideal")]
    ts = pd.read_parquet(out / "runs" / row.run_id / "timeseries.parquet")
    post = ts.t >= 30.0 - 1e-9
    assert np.abs(ts.load_pos_err - intact.load_pos_err)[post].max() < 1e-3
    assert row.recovered and row.recovery_time == 0.0
    assert row.recovery_threshold == pytest.approx(gust_error_bound(PAPER_34))
    assert row.pos_err_peak < 0.51 < 2 * row.pre_failure_pos_max < row.recovery_threshold
    assert intact.load_pos_err.max() < gust_error_bound(PAPER_34)
    assert row.survivor_tension_peak <= row.force_bound + 1e-6
    assert row.failed_force_after_detection == 0.0
    # (10) among the survivors, to sqp's "inaccurate" level: 1e-3 of the ~30 N wrench
    assert row.equality_after_detection <= INACCURATE_TOLERANCE * 35.0
    assert row.survivor_tilt_max > math.pi / 2 and row.outcome == "load only"
    assert ts.F3[post].iloc[:25].max() < 0.1  # rope 3 goes (nearly) slack


@pytest.mark.slow
@TUMBLING
def test_paper_cut_with_a_tenth_of_a_second_delay_is_lost_by_the_quadrotors(paper_cut):
    """Detected 0.1 s late the load, short of rope 1, tilts (0.38 rad); every later allocation
    is found, the load stays within 0.15 m, but the survivors' references jump, their rotors
    saturate, one flips and the loop leaves the model's domain within 2 s."""
    table, _, _ = paper_cut
    row = table.loc[(0.1, "ideal")]
    assert row.outcome == "diverged" and row.diverged_at < 32.0
    assert row.alloc_infeasible == row.alloc_failed == row.alloc_ill_posed == 0
    assert row.pos_err_peak < 0.15 and row.att_err_peak > 0.3
    assert row.survivor_tilt_max > math.pi / 2 and row.survivor_saturated > 10


@pytest.mark.slow
@TUMBLING
def test_paper_cut_on_elastic_ropes_tilts_the_load_until_the_problem_is_ill_posed(paper_cut):
    """Elastic ropes: the load gets what the quad-rotors' positions produce. Rope 3's quad
    cannot follow its jumping reference, the load rolls until a tie point enters the sphere
    (ill-posed samples within ~2 s: the formation that holds the load's attitude,
    ``quad_control.tie_attitude``, slows the roll but cannot stop it) and the load falls
    away, although the survivability map
    says a perfect controller on the reference at 30 s still has a feasible allocation."""
    table, _, _ = paper_cut
    for delay in (0.0, 0.1):
        row = table.loc[(delay, "elastic")]
        assert row.alloc_ill_posed > 0 and row.first_ill_posed < 2.5
        assert not row.recovered and row.pos_err_peak > 5.0
    helix_only = SurvivabilityGrid(helix_samples=64, horizontal=(), vertical=(),
                                   headings=(), rolls=(), pitches=())
    frame = survivability(PAPER_34, ["sqp"], grid=helix_only, failure_sets=[(0,)]).frame
    around = frame[(frame.t > 27.0) & (frame.t < 41.0)]  # 30 s and the 4 s flown after it
    assert len(around) == 14 and around.feasible.all() and around.max_force.max() < 20.0
