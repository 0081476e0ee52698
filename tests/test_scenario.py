"""The scenario tree: the paper's values, TOML round trip, and errors that name the field."""

from __future__ import annotations

import math

import pytest

from studies.errors import ScenarioError
from studies.scenario import Scenario


def test_paper_scenario_holds_the_section_7_values_with_a_reason_for_every_field():
    s = Scenario.paper()
    assert (s.load.mass, s.load.inertia, s.quad.mass, s.quad.inertia) == (
        3.0, (1.0, 2.0, 4.0), 2.0, (0.5, 0.5, 0.2))
    assert (s.allocation.sphere_radius, s.allocation.sphere_height, s.rope.length) == (
        3.5, 4.0, 20.0)
    assert (s.trajectory.angular_rate, s.trajectory.climb_rate) == (0.1, 0.1)
    assert (s.quad_control.kp_position, s.quad_control.kd_position,
            s.quad_control.kp_attitude, s.quad_control.kd_attitude) == (16.0, 4.0, 120.0, 12.0)
    assert (s.adaptive.gamma_w, s.adaptive.gamma_v, s.adaptive.kappa) == (2.0, 2.0, 4.0)
    assert s.wind.centre == (25.0, 35.0, 40.0) and s.wind.amplitude == (2.0, 2.0, 2.0)
    assert s.simulation.duration == pytest.approx(2 * math.pi / 0.1)
    rows = s.describe()
    assert all(why for field, _, why in rows if field != "failures"), \
        [field for field, _, why in rows if not why]


def test_toml_round_trip_is_exact():
    s = Scenario.paper().with_values({"rope.model": "elastic", "rope.stiffness": 55.0,
                                      "wind.amplitude": (1.0, 0.0, 3.0)})
    again = Scenario.from_toml(s.to_toml())
    assert again.to_dict() == s.to_dict() and again.fingerprint() == s.fingerprint()


def test_save_and_load_a_file(tmp_path):
    path = tmp_path / "s.toml"
    Scenario.paper().with_values({"simulation.seed": 3}).save(path)
    assert Scenario.from_toml(path).simulation.seed == 3


@pytest.mark.parametrize("text, field", [
    ("[rope]\nstifness = 3.0\n", "rope.stifness"),
    ("[rope]\nstiffness = -3.0\n", "rope.stiffness"),
    ("[rope]\nmodel = 'rubber'\n", "rope.model"),
    ("[simulation]\ndt = 'fast'\n", "simulation.dt"),
    ("[simulation]\ndt = 0.5\n", "simulation.dt"),
    ("[load]\ninertia = [1.0, 2.0]\n", "load.inertia"),
    ("[[failures]]\nagent = 9\n", "failures[0].agent"),
    ("[[failures]]\nkind = 'explosion'\n", "failures.kind"),
    ("colour = 'red'\n", "colour"),
    ("[adaptive]\nhidden = 2.5\n", "adaptive.hidden"),
    ("[wind]\nenabled = 1\n", "wind.enabled"),
])
def test_an_unknown_key_or_bad_value_raises_naming_it(text, field):
    with pytest.raises(ScenarioError) as info:
        Scenario.from_toml(text)
    assert info.value.field == field
    assert isinstance(info.value, ValueError)


def test_invalid_toml_and_unreadable_files_raise_scenario_errors(tmp_path):
    with pytest.raises(ScenarioError, match="TOML"):
        Scenario.from_toml("[rope\n")
    with pytest.raises(ScenarioError, match="cannot be read"):
        Scenario.from_toml(tmp_path / "missing.toml")


def test_with_values_refuses_an_unknown_section():
    with pytest.raises(ScenarioError, match="unknown section"):
        Scenario.paper().with_values({"ropes.stiffness": 1.0})


def test_layouts_and_the_thrust_margin_bound():
    s = Scenario.paper().with_values({"load.layout": "ellipse", "load.count": 6,
                                      "allocation.force_limit": "thrust"})
    assert s.n == 6 and s.load.tie_point_array().shape == (6, 3)
    # (1 - 0.3) x 4 B w^2 - m g
    expected = 0.7 * 4 * 3e-5 * 816.0**2 - 2.0 * 9.81
    assert s.rope_force_bound() == pytest.approx(expected)
    with pytest.raises(ScenarioError, match="thrust_reserve"):
        s.with_values({"allocation.thrust_reserve": 0.8}).rope_force_bound()
