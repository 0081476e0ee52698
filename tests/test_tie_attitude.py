"""Where (16) places the tie points: at the load's measured attitude (the paper) or at the
attitude its controller aims at (``quad_control.tie_attitude``), so that elastic ropes hold
the load's attitude through their stretch."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from allocation import make_allocator
from control.tension import realised_tensions
from dynamics.rotations import rotation
from studies.errors import ScenarioError
from studies.loop.closed_loop import ClosedLoop, simulate
from studies.scenario import Scenario

ELASTIC_GUST = Scenario.paper().with_values({"rope.model": "elastic",
                                             "simulation.duration": 27.0})
"""The paper's scenario on 100 N/m ropes, through the first gust (25 s)."""


def test_auto_aims_the_formations_tilt_only_on_elastic_ropes():
    assert Scenario.paper().tie_attitude() == "measured"
    assert not Scenario.paper().formation_attitude()
    assert ELASTIC_GUST.tie_attitude() == "tilt"
    assert ELASTIC_GUST.formation_attitude()
    measured = ELASTIC_GUST.with_values({"quad_control.tie_attitude": "measured"})
    assert not measured.formation_attitude()
    assert ELASTIC_GUST.with_values(
        {"quad_control.tie_attitude": "reference"}).tie_attitude() == "reference"


@pytest.mark.parametrize("choice", ["reference", "tilt"])
def test_an_aimed_tie_attitude_on_ideal_ropes_is_refused_naming_the_field(choice):
    with pytest.raises(ScenarioError, match="quad_control.tie_attitude") as info:
        Scenario.paper().with_values({"quad_control.tie_attitude": choice})
    assert "elastic" in str(info.value) and choice in str(info.value)
    with pytest.raises(ScenarioError, match="quad_control.tie_attitude"):
        Scenario.paper().with_values({"quad_control.tie_attitude": "upright"})


def _points_with_the_load_yawed(choice: str, yaw: float) -> np.ndarray:
    """The raw (16) points of the first sample with the load turned ``yaw`` rad off its
    reference (roll and pitch on it), for ``tie_attitude = choice``."""
    loop = ClosedLoop.build(ELASTIC_GUST.with_values({"quad_control.tie_attitude": choice}),
                            make_allocator("sqp"))
    x = loop.start().copy()
    x[5] += yaw
    cmd = loop.wrench(0.0, x)
    forces = np.tile([0.0, 0.0, 7.5], (loop.scenario.n, 1))
    _, points = loop.command(x, rotation(x[3:6]), cmd, forces)
    return points.copy()


def test_tilt_aims_roll_and_pitch_but_follows_the_measured_yaw():
    """A load turned 0.2 rad in yaw: 'reference' keeps the formation at the aimed yaw (the
    ropes would spring the load back), 'tilt' turns it with the load as 'measured' does."""
    measured = _points_with_the_load_yawed("measured", 0.2)
    tilt = _points_with_the_load_yawed("tilt", 0.2)
    reference = _points_with_the_load_yawed("reference", 0.2)
    assert np.allclose(tilt, measured, atol=1e-9)
    assert np.abs(reference - measured).max() > 0.2  # the tie points are >= 1 m out
    level = _points_with_the_load_yawed("reference", 0.0)
    assert np.allclose(reference, level, atol=1e-9)


def test_the_formation_holds_an_elastic_load_level_through_a_gust():
    """Tie points at the measured attitude turn the formation with the load, and only the
    allocated torque (k_p = 1 N m per radian of the load controller) rights it; at the
    reference attitude a tilt stretches the ropes on one side, which rights it far harder."""
    tilt = {}
    for choice in ("measured", "tilt"):
        result = simulate(ELASTIC_GUST.with_values({"quad_control.tie_attitude": choice}),
                          "qp:backend=daqp")
        assert result.completed
        tilt[choice] = result.summary["load_att_max"]
    assert tilt["tilt"] < 0.2 * tilt["measured"], tilt
    assert tilt["measured"] > 0.03  # the gust does tilt a load the formation does not hold


# -- the tensions realised along the measured ropes ------------------------------------------
def _ropes(directions):
    arms = np.array([[2.0, 1.0, 0.2], [2.0, -1.0, 0.2], [-2.0, -1.0, 0.2], [-2.0, 1.0, 0.2]])
    anchors = arms + np.array([0.0, 0.0, 10.0])
    return arms, anchors, anchors + 20.0 * directions


def test_ropes_lying_as_allocated_keep_the_allocations_sizes():
    directions = np.tile([0.0, 0.0, 1.0], (4, 1))
    arms, anchors, quads = _ropes(directions)
    sizes = np.array([7.0, 8.0, 7.5, 6.9])
    forces = sizes[:, None] * directions
    force, torque = forces.sum(axis=0), np.cross(arms, forces).sum(axis=0)
    out = realised_tensions(arms, quads, anchors, force, torque, sizes, np.ones(4, bool),
                            0.1, None)
    assert np.allclose(out, sizes, atol=1e-9)


def _outward(arms):
    d = arms * [0.3, 0.3, 0.0] + [0.0, 0.0, 1.0]
    return d / np.linalg.norm(d, axis=1)[:, None]


def test_a_rope_turned_off_its_direction_is_made_up_for_by_the_sizes():
    """Rope 1 lies 0.1 rad off the direction it was allocated: the allocation's sizes give
    the load a wrench off by ~0.7 N; the realised sizes are the regularised least squares
    (scipy's bounded solver on the same objective), lower that residual, and give nothing to a
    rope not counted on."""
    arms = _ropes(np.zeros((4, 3)))[0]
    allocated = _outward(arms)
    lying = allocated.copy()
    turn = np.array([[np.cos(0.1), 0.0, np.sin(0.1)], [0.0, 1.0, 0.0],
                     [-np.sin(0.1), 0.0, np.cos(0.1)]])
    lying[0] = turn @ allocated[0]
    _, anchors, quads = _ropes(lying)
    sizes = np.array([7.3, 7.9, 7.1, 7.6])
    forces = sizes[:, None] * allocated
    force, torque = forces.sum(axis=0), np.cross(arms, forces).sum(axis=0)
    matrix = np.vstack([lying.T, np.cross(arms, lying).T])
    wrench = np.concatenate([force, torque])

    def residual(t):
        return np.linalg.norm(matrix @ t - wrench)

    out = realised_tensions(arms, quads, anchors, force, torque, sizes, np.ones(4, bool),
                            0.1, 30.0)
    reference = lsq_linear(np.vstack([matrix, np.sqrt(0.1) * np.eye(4)]),
                           np.concatenate([wrench, np.sqrt(0.1) * sizes]), bounds=(0, 30.0))
    assert np.allclose(out, reference.x, atol=1e-6)
    assert residual(sizes) > 0.7
    assert residual(out) < residual(sizes)  # what 4 sizes can do for 6 components
    counted = np.array([False, True, True, True])
    out = realised_tensions(arms, quads, anchors, force, torque, sizes, counted, 0.1, 30.0)
    assert out[0] == 0.0 and np.all(out[1:] > 0.0)


def test_the_realised_tensions_are_used_only_after_a_detection_on_elastic_ropes():
    cut = ELASTIC_GUST.with_values({"failures": [{"agent": 0, "time": 1.0}],
                                    "simulation.duration": 3.0})
    assert cut.failure_response.uses("realise")
    runs = {}
    for on in (True, False):
        ts = simulate(cut.with_values({"failure_response.realise": on}), "sqp").timeseries
        runs[on] = ts.drop(columns=[c for c in ts.columns if c.endswith("_time")])
    before = runs[True].t < 1.0
    assert runs[True][before].equals(runs[False][before])
    after = ~before
    assert not np.allclose(runs[True].q2_ref_x[after], runs[False].q2_ref_x[after])
