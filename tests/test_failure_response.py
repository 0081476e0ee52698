"""The failure response: the thrust envelope, minimum-jerk failure transitions, the scenario
section that switches them, and a short failure run that the response recovers and the loop
without it does not."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from allocation import make_allocator
from control.adaptive import AdaptiveParams
from control.command import FilteredCommand, FilterSpec
from control.envelope import limit_position_error, limit_thrust, slew_limit, tilt_of
from control.load_frame import LoadFrameCommandGenerator
from control.quad import QuadController, QuadGains, ThrustEnvelope
from control.transition import PEAK_ACCELERATION, blend, min_jerk, transition_durations
from studies.errors import DivergenceError, ScenarioError
from studies.failure import FailureSpec, SurvivabilityGrid, failure_metrics, survivability
from studies.loop import simulate
from studies.loop.closed_loop import ClosedLoop
from studies.loop.plant import failure_masks
from studies.loop.timer import StageTimer
from studies.scenario import Scenario
from tests.quad_plant import paper_quad

TIE = np.array([[2.0, 1.0, 0.2], [2.0, -1.0, 0.2], [-2.0, -1.0, 0.2], [-2.0, 1.0, 0.2]])
finite = st.floats(-200.0, 200.0, allow_nan=False)


# -- the envelope -----------------------------------------------------------------------------
@settings(max_examples=300, deadline=None)
@given(arrays(float, (6, 3), elements=finite), st.floats(0.05, 1.5), st.floats(1.0, 10.0),
       st.floats(20.0, 120.0))
def test_the_envelope_is_never_exceeded(thrust, max_tilt, min_lift, max_thrust):
    out = thrust.copy()
    active = limit_thrust(out, min_lift, math.tan(max_tilt), max_thrust)
    assert np.all(tilt_of(out) <= max_tilt + 1e-9)
    assert np.all(np.linalg.norm(out, axis=1) <= max_thrust * (1 + 1e-12))
    assert np.all(out[:, 2] >= min_lift - 1e-12)
    untouched = ~active
    assert np.array_equal(out[untouched], thrust[untouched])
    # vertical before horizontal: the vertical part is only clipped into its range, and
    # the horizontal part keeps its direction
    assert np.allclose(out[:, 2], np.clip(thrust[:, 2], min_lift, max_thrust))
    cross = out[:, 0] * thrust[:, 1] - out[:, 1] * thrust[:, 0]
    assert np.allclose(cross, 0.0, atol=1e-9)
    assert np.all(out[:, 0] * thrust[:, 0] + out[:, 1] * thrust[:, 1] >= -1e-12)


def test_a_vector_inside_the_envelope_is_left_alone_and_unbounded_thrust_only_tilts():
    inside = np.array([[1.0, 2.0, 30.0]])
    assert not limit_thrust(inside, 2.0, math.tan(0.6), 80.0).any()
    assert np.array_equal(inside, [[1.0, 2.0, 30.0]])
    tipped = np.array([[300.0, 0.0, 30.0]])
    assert limit_thrust(tipped, 2.0, math.tan(0.6), math.inf).all()
    assert tilt_of(tipped)[0] == pytest.approx(0.6) and tipped[0, 2] == 30.0


def test_the_command_slew_limit_bounds_every_step():
    previous = np.zeros((3, 3))
    command = np.array([[0.5, -0.5, 1.0], [0.01, 0.0, 0.0], [-0.03, 0.02, 2.0]])
    active = slew_limit(command, previous, 0.02)
    assert active.tolist() == [True, False, True]
    assert np.all(np.abs(command[:, :2]) <= 0.02 + 1e-15)
    assert command[:, 2].tolist() == [1.0, 0.0, 2.0]  # the yaw is not the envelope's


def test_the_slew_limit_gives_each_row_its_multiple_of_the_step():
    previous = np.zeros((3, 3))
    command = np.full((3, 3), 0.5)
    active = slew_limit(command, previous, 0.02, scale=np.array([1.0, 2.0, 100.0]))
    assert active.tolist() == [True, True, False]
    assert command[:, :2].tolist() == [[0.02, 0.02], [0.04, 0.04], [0.5, 0.5]]


def test_a_carrier_pulling_a_rope_turns_its_command_faster_than_one_at_hover():
    """With the limits engaged, the roll/pitch command of each vehicle moves at most
    max_tilt_rate dt times its thrust over its weight: a survivor whose rope lifts 20 N
    (thrust about twice its weight) gets about twice the step of one with a slack rope."""
    model = paper_quad()
    rate, dt = 1.0, 0.02
    at, rest = np.zeros((2, 3)), np.zeros((2, 3))
    reference = FilteredCommand(np.array([[5.0, 0.0, 0.0], [5.0, 0.0, 0.0]]), rest, rest)
    rope = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 20.0]])  # on the load: the second lifts it
    ctl = QuadController(model, QuadGains(), 2, dt,
                         adaptive_params=(AdaptiveParams(enabled=False),
                                          AdaptiveParams(enabled=False)),
                         envelope=ThrustEnvelope(max_tilt=0.55, max_tilt_rate=rate))
    ctl.reset(at, rest, rest, rest)
    ctl.limit_tilt_rate()
    cmd = ctl.update(at, rest, rest, rest, reference, rope, 0.0)
    weight = model.mass * model.gravity
    steps = np.abs(cmd.attitude_command[:, 1])  # the pitch toward +x, from level
    assert steps == pytest.approx(rate * dt * cmd.thrust / weight)
    assert steps[1] > 1.8 * steps[0]


@settings(max_examples=200, deadline=None)
@given(arrays(float, (5, 3), elements=finite), arrays(float, (5, 3), elements=finite),
       st.floats(0.05, 5.0))
def test_the_position_error_limit_caps_the_horizontal_proportional_term(v_hat, errors,
                                                                         max_error):
    kp = np.array([16.0, 12.0, 20.0])
    out = v_hat.copy()
    limited = limit_position_error(out, errors, kp, max_error)
    norm = np.hypot(errors[:, 0], errors[:, 1])
    assert np.array_equal(limited, norm > max_error)
    # what the proportional term now sees: the error's horizontal part, at most max_error
    # long, in its own direction; the vertical and the rest of v_hat untouched
    seen = errors[:, :2] - (v_hat[:, :2] - out[:, :2]) / kp[:2]
    assert np.all(np.hypot(seen[:, 0], seen[:, 1]) <= max_error * (1 + 1e-9) + 1e-12)
    assert np.allclose(seen[:, 0] * errors[:, 1] - seen[:, 1] * errors[:, 0], 0.0, atol=1e-6)
    assert np.all(seen[:, 0] * errors[:, 0] + seen[:, 1] * errors[:, 1] >= 0.0)
    assert np.array_equal(out[:, 2], v_hat[:, 2])
    assert np.array_equal(out[~limited], v_hat[~limited])


def test_the_engaged_limits_keep_a_far_survivor_from_winding_up():
    """A quad-rotor 30 m from its reference: free, the position loop asks k_p 30 m of
    acceleration and its adaptive element learns from the clipped samples; with the limits
    engaged (as a failure response does at detection) the proportional term sees 0.4 m and
    the translation weights stay where they were while the envelope clips."""
    model = paper_quad()
    at, rest = np.zeros((1, 3)), np.zeros((1, 3))
    reference = FilteredCommand(np.array([[30.0, 0.0, 0.0]]), rest, rest)
    rope = np.array([[0.0, 0.0, -5.0]])
    asked = {}
    for engaged in (False, True):
        ctl = QuadController(model, QuadGains(), 1, 0.02,
                             adaptive_params=(AdaptiveParams(hidden=4), AdaptiveParams(
                                 enabled=False)),
                             envelope=ThrustEnvelope(max_tilt=0.55, max_position_error=0.4))
        ctl.reset(at, rest, rest, rest)
        ctl.limit_tilt_rate(engaged)
        before = ctl.adaptive_position.W.copy()
        cmd = ctl.update(at, rest, rest, rest, reference, rope, 0.0)
        assert cmd.envelope_clamped.all()
        learnt = not np.array_equal(ctl.adaptive_position.W, before)
        asked[engaged] = (cmd.v_position[0, 0] + cmd.adaptive_output[0, 0], learnt)
        assert cmd.position_error[0, 0] == 30.0  # the error itself is reported as it is
    assert asked[False] == (pytest.approx(16.0 * 30.0), True)
    assert asked[True] == (pytest.approx(16.0 * 0.4), False)


# -- the transition -------------------------------------------------------------------------
def test_the_minimum_jerk_profile_goes_rest_to_rest_and_peaks_where_it_says():
    s, ds, dds = min_jerk(np.array([-1.0, 0.0, 0.5, 1.0, 2.0]))
    assert s.tolist() == [0.0, 0.0, 0.5, 1.0, 1.0]
    assert ds[[0, 1, 3, 4]].tolist() == [0.0] * 4 and ds[2] == pytest.approx(1.875)
    tau = np.linspace(0.0, 1.0, 100_001)
    assert np.abs(min_jerk(tau)[2]).max() == pytest.approx(PEAK_ACCELERATION, rel=1e-6)


@settings(max_examples=60, deadline=None)
@given(arrays(float, (4, 3), elements=st.floats(-10, 10)),
       arrays(float, (4, 3), elements=st.floats(-10, 10)), st.floats(0.2, 8.0))
def test_the_transition_reference_acceleration_stays_within_its_budget(start, anchor, budget):
    gap = np.linalg.norm(anchor - start, axis=1)
    durations = transition_durations(gap, budget, 0.0)
    zero = np.zeros((4, 3))
    peak = np.zeros(4)
    for t in np.arange(0.0, durations.max() + 0.1, 0.005):
        value, rate, accel = blend(start, anchor, zero, zero, t, durations)
        peak = np.maximum(peak, np.linalg.norm(accel, axis=1))
    assert np.all(peak <= budget * (1 + 1e-9))
    # it starts where it is, at rest, and ends on the anchor at rest
    value, rate, _ = blend(start, anchor, zero, zero, 0.0, durations)
    assert np.allclose(value, start) and np.allclose(rate, 0.0)
    value, rate, _ = blend(start, anchor, zero, zero, durations.max(), durations)
    assert np.allclose(value, anchor) and np.allclose(rate, 0.0)


def test_the_command_generator_flies_a_redistribution_within_its_budget():
    """A stationary load whose allocation swings every rope by ~10 degrees at once: without a
    transition the filtered reference asks ~w^2 D of the quad-rotors; with one, the peak
    stays within the budget and the reference never jumps."""
    dt, budget = 0.02, 2.0
    before = np.tile([0.0, 0.0, 8.0], (4, 1))
    after = before + np.array([[1.4, 0.0, 0.0], [0.0, 1.4, 0.0], [-1.4, 0.0, 0.0],
                               [0.0, -1.4, 0.0]])
    lengths = np.full(4, 20.0)
    peaks = {}
    for flown in (False, True):
        gen = LoadFrameCommandGenerator(TIE, FilterSpec(8.0, 1.0), dt)
        gen.reset(0.0, before, lengths)
        zero = np.zeros(3)
        previous = None
        peak, jump = 0.0, 0.0
        for k in range(400):
            forces = before if k < 5 else after
            if flown and k == 5:
                gen.begin_transition(np.full(4, budget), 0.0)
            ref, _ = gen.update(zero, zero, np.eye(3), 0.0, zero, zero, 0.0, zero, forces,
                                lengths)
            peak = max(peak, float(np.linalg.norm(ref.acceleration, axis=1).max()))
            if previous is not None:
                jump = max(jump, float(np.abs(ref.value - previous).max()))
            previous = ref.value
        peaks[flown] = (peak, jump)
    assert peaks[True][0] <= budget * 1.01
    assert peaks[False][0] > 20 * budget
    assert peaks[True][1] < budget * 0.1  # m per sample: no jump


# -- the scenario section ---------------------------------------------------------------------
def test_the_flyable_response_is_every_scenarios_default():
    paper = Scenario.paper()
    assert paper.failure_response.strategy == "flyable"
    assert paper.quad_control.max_tilt == 0.6
    assert paper.failure_response.uses("envelope") and paper.failure_response.uses("transition")
    none = paper.with_values({"failure_response.strategy": "none"})
    assert not any(none.failure_response.uses(p) for p in ("envelope", "transition", "hang"))
    ablated = paper.with_values({"failure_response.envelope": False})
    assert not ablated.failure_response.uses("envelope")
    assert ablated.failure_response.uses("transition")
    assert Scenario.from_toml(paper.to_toml()) == paper


@pytest.mark.parametrize(("values", "field"), [
    ({"failure_response.strategy": "pray"}, "failure_response.strategy"),
    ({"failure_response.transition_budget": 0.0}, "failure_response.transition_budget"),
    ({"failure_response.transition_budget": 1.5}, "failure_response.transition_budget"),
    ({"failure_response.trim_time": 0.0}, "failure_response.trim_time"),
    ({"failure_response.trim_limit": -1.0}, "failure_response.trim_limit"),
    ({"failure_response.transition_min_duration": -1.0},
     "failure_response.transition_min_duration"),
    ({"failure_response.envelope": "yes"}, "failure_response.envelope"),
    ({"failure_response.tilt_margin": -0.1}, "failure_response.tilt_margin"),
    ({"failure_response.colour": 1}, "failure_response.colour"),
    ({"quad_control.max_tilt": 1.6}, "quad_control.max_tilt"),
    ({"quad_control.max_tilt_rate": 0.0}, "quad_control.max_tilt_rate"),
    ({"quad_control.max_position_error": -1.0}, "quad_control.max_position_error"),
])
def test_bad_response_settings_name_their_field(values, field):
    with pytest.raises(ScenarioError) as info:
        Scenario.paper().with_values(values)
    assert info.value.field == field


def test_the_failure_study_takes_the_response_as_an_axis():
    spec = FailureSpec.from_toml('allocators = ["sqp"]\n'
                                 'responses = ["none", "flyable", {transition = false}]\n')
    runs = spec.runs()
    assert [dict(r.params)["response"] for r in runs] == [
        "none", "flyable", "flyable(transition=false)"]
    strategies = [r.scenario["failure_response"]["strategy"] for r in runs]
    assert strategies == ["none", "flyable", "flyable"]
    assert runs[2].scenario["failure_response"]["transition"] is False
    assert len({r.run_id for r in runs}) == 3
    with pytest.raises(ScenarioError) as info:
        FailureSpec.from_toml('responses = [{transiton = false}]\n')
    assert info.value.field == "responses[0]"
    with pytest.raises(ScenarioError) as info:
        FailureSpec.from_toml('responses = ["hope"]\n')
    assert info.value.field == "responses[0]"


# -- a short failure run ----------------------------------------------------------------------
SHORT_CUT = Scenario.paper().with_values({
    "simulation.duration": 10.0, "allocation.force_limit": "thrust",
    "failures": [{"agent": 0, "time": 4.0, "detection_delay": 0.1}]})
"""Rope 1 cut at 4 s of the paper maneuver, detected 0.1 s late (the load tilts meanwhile and
the survivors' rope directions swing), sqp with the thrust bound, 6 s flown after it."""


def _outcome(scenario: Scenario) -> dict:
    try:
        result, diverged = simulate(scenario, "sqp"), False
    except DivergenceError as exc:
        result, diverged = exc.partial, True
    metrics = failure_metrics(result.timeseries, scenario.failures, scenario.n,
                              diverged=diverged, scenario=scenario)
    return {**metrics, "summary": result.summary}


@pytest.mark.slow
def test_a_short_cut_is_recovered_with_the_response_and_lost_without_it():
    flown = _outcome(SHORT_CUT)
    assert flown["outcome"] == "recovered", flown
    assert flown["completed"] and flown["survivor_tilt_max"] <= 0.6
    assert flown["separation_min_all"] >= 1.0
    assert flown["summary"]["envelope_active_samples"] > 0
    assert flown["summary"]["transition_samples"] > 0
    bare = _outcome(SHORT_CUT.with_values({"failure_response.strategy": "none"}))
    assert bare["outcome"] != "recovered"
    assert bare["survivor_tilt_max"] > 0.6
    assert bare["summary"]["transition_samples"] == 0


@pytest.mark.slow
def test_an_elastic_rectangle_cut_is_flown_through_at_thrust_scaled_tilt_rates():
    """The 6-rope rectangle on elastic ropes (100 N/m), rope 5 cut at 20 s, qp on DAQP: each
    survivor's roll/pitch command moves at up to 1 rad/s times its thrust over its weight.
    With the same 1 rad/s for every vehicle the survivors sat at that bound after the cut,
    their ropes' stretch (1 N per cm) went with their lag, and the load swung 2.2 m."""
    cut = Scenario.paper().with_values({
        "load.layout": "rectangle", "load.count": 6, "simulation.duration": 30.0,
        "rope.model": "elastic", "rope.stiffness": 100.0, "allocation.force_limit": "thrust",
        "failures": [{"agent": 4, "time": 20.0, "detection_delay": 0.0}]})
    result = simulate(cut, "qp:backend=daqp")
    metrics = failure_metrics(result.timeseries, cut.failures, cut.n, scenario=cut)
    assert metrics["outcome"] == "recovered", metrics
    assert metrics["pos_err_peak"] < 1.0
    assert metrics["survivor_tilt_max"] <= cut.quad_control.max_tilt


def test_a_survivors_small_move_at_a_cut_takes_the_time_its_budget_needs():
    """Rope 1 cut on elastic ropes: the survivors' new anchors differ from their old ones by
    the stretch of their new tensions (centimetres) and by the turn of their directions;
    each transition lasts what its acceleration budget needs, down to 0.2 s, not a second."""
    cut = Scenario.paper().with_values({
        "rope.model": "elastic", "rope.stiffness": 100.0, "allocation.force_limit": "thrust",
        "simulation.duration": 1.0,
        "failures": [{"agent": 0, "time": 0.5, "detection_delay": 0.0}]})
    loop = ClosedLoop.build(cut, make_allocator("sqp"))
    x, timer = loop.start(), StageTimer(50)
    for k in range(30):  # to 0.6 s, past the detection
        _, x = loop.sample(k, x, timer)
    durations = loop.generator.transition_durations[1:]
    assert loop.generator.transition_active
    assert durations.min() < 0.6
    assert np.all(durations >= cut.failure_response.transition_min_duration)


@pytest.mark.slow
def test_the_tension_trim_brings_the_survivors_pull_toward_their_allocation():
    """failure_response.trim on elastic ropes: the runs agree until the detection; after it,
    each survivor's rope length follows the integral of its tension error, and the measured
    tensions are closer to the allocated sizes than without it. (Without ``follow``: with the
    survivors allocated along their ropes the gap is already a few tenths of a newton.)"""
    cut = Scenario.paper().with_values({
        "rope.model": "elastic", "rope.stiffness": 100.0, "allocation.force_limit": "thrust",
        "simulation.duration": 8.0, "failure_response.follow": False,
        "failures": [{"agent": 0, "time": 4.0, "detection_delay": 0.0}]})
    runs = {trim: simulate(cut.with_values({"failure_response.trim": trim}), "sqp").timeseries
            for trim in (False, True)}
    clocks = ["alloc_time", "control_time", "dynamics_time"]  # wall-clock timings
    before = [ts[ts.t < 4.0].drop(columns=clocks) for ts in runs.values()]
    assert before[0].equals(before[1])
    gap = {trim: np.mean([np.abs(ts[f"T{i}"] - ts[f"F{i}"])[ts.t >= 4.5].mean()
                          for i in (2, 3, 4)]) for trim, ts in runs.items()}
    assert gap[True] < 0.95 * gap[False]


def test_a_released_motor_loss_lets_go_of_its_rope_at_the_detection():
    """failure_response.release: a carrier whose motors stopped keeps its rope until its
    failure is detected, then its rope transmits nothing (a release hook); off, it stays
    tied; a cut rope is cut from the event on either way."""
    base = Scenario.paper().with_values({"failures": [
        {"agent": 0, "time": 1.0, "kind": "motor_loss", "detection_delay": 0.5},
        {"agent": 2, "time": 1.0, "kind": "rope_cut", "detection_delay": 0.5}]})
    for release in (False, True):
        s = base.with_values({"failure_response.release": release})
        for t, rope_0 in ((0.9, True), (1.2, True), (1.6, not release)):
            intact, motor, active = failure_masks(s, t)
            assert intact.tolist() == [rope_0, True, t < 1.0, True], (release, t)
            assert motor.tolist() == [t < 1.0, True, True, True]
            assert active.tolist() == [t < 1.5, True, t < 1.5, True]


@pytest.mark.slow
def test_a_released_carrier_falls_clear_and_the_elastic_rectangle_is_flown_through():
    """The 6-rope rectangle on elastic ropes, rope 1's carrier loses its motors at 20 s, qp
    on DAQP: tied, it falls past the load and its rope catches it below (tens of newtons, the
    load swings metres); released at the detection, the survivors fly a rope cut."""
    def run(release: bool) -> dict:
        s = Scenario.paper().with_values({
            "load.layout": "rectangle", "load.count": 6, "simulation.duration": 28.0,
            "rope.model": "elastic", "rope.stiffness": 100.0,
            "allocation.force_limit": "thrust", "failure_response.release": release,
            "failures": [{"agent": 0, "time": 20.0, "kind": "motor_loss",
                          "detection_delay": 0.0}]})
        try:
            result, diverged = simulate(s, "qp:backend=daqp"), False
        except DivergenceError as exc:
            result, diverged = exc.partial, True
        return failure_metrics(result.timeseries, s.failures, s.n, scenario=s,
                               diverged=diverged)
    tied, released = run(False), run(True)
    assert tied["outcome"] != "recovered" and tied["pos_err_peak"] > 5.0
    assert released["outcome"] == "recovered", released
    assert released["pos_err_peak"] < 1.0
    assert released["survivor_tension_peak"] < tied["survivor_tension_peak"] / 3


def test_the_survivability_map_shows_how_much_of_the_wrench_the_prioritised_answer_gives():
    """Rope 1 out and a 12 N bound: the helix wrench is out of reach; the default response's
    prioritised allocation still answers (degraded) and the map says how much it delivers;
    without it the same points have no answer at all."""
    base = Scenario.paper().with_values({"allocation.max_force": 12.0})
    grid = SurvivabilityGrid(helix_samples=8, horizontal=(), vertical=(), headings=(),
                             rolls=(), pitches=())
    flown = survivability(base, ["sqp"], grid=grid, failure_sets=[(0,)]).frame
    bare = survivability(base.with_values({"failure_response.strategy": "none"}), ["sqp"],
                         grid=grid, failure_sets=[(0,)]).frame
    degraded = flown.status == "degraded"
    assert degraded.sum() >= 4
    assert (flown.force_achieved[degraded] <= 1.0).all()
    assert (flown.torque_achieved[degraded] < 1.0).all()
    assert (flown.force_residual[degraded] >= 0.0).all()
    assert bare.force_achieved[~bare.feasible].isna().all()
    assert (bare.status[degraded] == "infeasible").all()


def test_a_rope_taut_again_in_another_direction_restarts_the_transition_at_the_swing_speed():
    """After a failure transition with a swing speed, a slack rope that comes back taut in
    another direction (its anchor steps ~20 m) is flown on a new minimum-jerk path within the
    budget; without the swing speed the filter alone takes the step."""
    dt, budget = 0.02, 2.0
    lengths = np.full(4, 20.0)
    taut = np.tile([0.0, 0.0, 8.0], (4, 1))
    slack = taut.copy()
    slack[2] = [0.0, 0.0, 1e-4]  # rope 3 goes slack (keeps its direction) ...
    swung = taut.copy()
    swung[2] = [8.0, 0.0, 1.0]  # ... and comes back pulling nearly horizontally
    peaks = {}
    for speed in (None, 5.0):
        gen = LoadFrameCommandGenerator(TIE, FilterSpec(8.0, 1.0), dt)
        gen.reset(0.0, taut, lengths)
        zero = np.zeros(3)
        previous, peak, jump = None, 0.0, 0.0
        for k in range(600):
            forces = taut if k < 5 else (slack if k < 100 else swung)
            if k == 5:
                gen.begin_transition(np.full(4, budget), 0.0, speed)
            ref, _ = gen.update(zero, zero, np.eye(3), 0.0, zero, zero, 0.0, zero, forces,
                                lengths)
            if k >= 100:
                peak = max(peak, float(np.linalg.norm(ref.acceleration, axis=1).max()))
                if previous is not None:
                    jump = max(jump, float(np.abs(ref.value - previous).max()))
            previous = ref.value
        peaks[speed] = (peak, jump)
    assert peaks[5.0][0] <= budget * 1.05
    assert peaks[None][0] > 20 * budget  # the filter alone: ~w^2 D
    assert peaks[5.0][1] < peaks[None][1]


def test_turn_toward_moves_a_direction_by_at_most_its_limit_on_the_great_circle():
    from control.transition import turn_toward

    previous = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    target = np.array([[1.0, 0.0, 0.0], [0.0, 0.01, 1.0], [0.0, 1.0, 0.0]])
    target /= np.linalg.norm(target, axis=1)[:, None]
    out = turn_toward(previous, target, np.array([0.1, 0.1, 2.0]))
    angles = np.arccos(np.clip(np.einsum("ij,ij->i", out, previous), -1, 1))
    np.testing.assert_allclose(angles, [0.1, np.arctan(0.01), np.pi / 2], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-12)
    assert out[0, 1] == 0.0 and out[0, 0] > 0  # in the plane of previous and target


def test_after_detection_a_wandering_near_slack_rope_moves_its_anchor_at_most_anchor_speed():
    """A near-slack rope whose small force swings from side to side every second: without
    the cap its anchor wanders at many m/s; with anchor_speed it never beats the cap."""
    dt, lengths = 0.02, np.full(4, 20.0)
    taut = np.tile([0.0, 0.0, 8.0], (4, 1))
    speeds = {}
    for cap in (None, 1.0):
        gen = LoadFrameCommandGenerator(TIE, FilterSpec(8.0, 1.0), dt)
        gen.reset(0.0, taut, lengths)
        zero = np.zeros(3)
        gen.begin_transition(np.full(4, 2.0), 0.0, None, cap)
        previous, fastest = None, 0.0
        for k in range(400):
            forces = taut.copy()
            forces[2] = [1.2 * (-1) ** (k // 50), 0.0, 0.6]  # 1.3 N, swinging
            _, raw = gen.update(zero, zero, np.eye(3), 0.0, zero, zero, 0.0, zero, forces,
                                lengths)
            if previous is not None and k > 60:
                fastest = max(fastest, float(np.linalg.norm(raw[2] - previous[2])) / dt)
            previous = raw
        speeds[cap] = fastest
    assert speeds[1.0] <= 1.0 + 1e-9
    assert speeds[None] > 10.0


def test_steady_slows_the_survivors_rope_directions_after_detection_on_elastic_ropes():
    """Rope 1 of the elastic rectangle cut at 1 s: the runs agree to the sample before the
    cut; after it, with ``steady`` (directions blended with 30 N) every survivor's reference
    moves slower than with the 1 N blend (its peak speed in the 3 s after the cut)."""

    base = Scenario.paper().with_values({
        "rope.model": "elastic", "load.layout": "rectangle", "load.count": 6,
        "failures": [{"agent": 0, "time": 1.0}], "simulation.duration": 4.0})
    assert base.failure_response.uses("steady")
    runs, peaks = {}, {}
    for on in (True, False):
        ts = simulate(base.with_values({"failure_response.steady": on}), "sqp").timeseries
        runs[on] = ts.drop(columns=[c for c in ts.columns if c.endswith("_time")])
        after = ts.t.to_numpy()[1:] > 1.0
        peaks[on] = [float((np.linalg.norm(np.diff(ts[[f"q{i}_ref_{a}" for a in "xyz"]]
                                                   .to_numpy(), axis=0), axis=1)
                            / 0.02)[after].max()) for i in range(2, 7)]
    before = runs[True].t < 1.0
    assert runs[True][before].equals(runs[False][before])
    assert all(on < off for on, off in zip(peaks[True], peaks[False], strict=True)), peaks


@pytest.mark.parametrize("value", [0.0, -5.0])
def test_a_bad_steady_force_is_refused_naming_the_field(value):
    with pytest.raises(ScenarioError, match="failure_response.steady_force"):
        Scenario.paper().with_values({"failure_response.steady_force": value})
