"""Where (16) places the tie points: at the load's measured attitude (the paper) or at the
attitude its controller aims at (``quad_control.tie_attitude``), so that elastic ropes hold
the load's attitude through their stretch."""

from __future__ import annotations

import pytest

from studies.errors import ScenarioError
from studies.loop.closed_loop import simulate
from studies.scenario import Scenario

ELASTIC_GUST = Scenario.paper().with_values({"rope.model": "elastic",
                                             "simulation.duration": 27.0})
"""The paper's scenario on 100 N/m ropes, through the first gust (25 s)."""


def test_auto_places_the_tie_points_at_the_reference_only_on_elastic_ropes():
    assert not Scenario.paper().formation_attitude()
    assert ELASTIC_GUST.formation_attitude()
    assert not ELASTIC_GUST.with_values(
        {"quad_control.tie_attitude": "measured"}).formation_attitude()


def test_a_reference_tie_attitude_on_ideal_ropes_is_refused_naming_the_field():
    with pytest.raises(ScenarioError, match="quad_control.tie_attitude") as info:
        Scenario.paper().with_values({"quad_control.tie_attitude": "reference"})
    assert "elastic" in str(info.value)
    with pytest.raises(ScenarioError, match="quad_control.tie_attitude"):
        Scenario.paper().with_values({"quad_control.tie_attitude": "upright"})


def test_the_formation_holds_an_elastic_load_level_through_a_gust():
    """Tie points at the measured attitude turn the formation with the load, and only the
    allocated torque (k_p = 1 N m per radian of the load controller) rights it; at the
    reference attitude a tilt stretches the ropes on one side, which rights it far harder."""
    tilt = {}
    for choice in ("measured", "reference"):
        result = simulate(ELASTIC_GUST.with_values({"quad_control.tie_attitude": choice}),
                          "qp:backend=daqp")
        assert result.completed
        tilt[choice] = result.summary["load_att_max"]
    assert tilt["reference"] < 0.2 * tilt["measured"], tilt
    assert tilt["measured"] > 0.03  # the gust does tilt a load the formation does not hold
