"""The survivability map: the convex sets are inner approximations (what they carry the exact
program carries), where they give up what the exact program still carries, the geometry
of a lost corner, the grid's validation, the files and the command line.

Maps are kept small (tens of points per failure set); every problem is one allocation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from studies.cli import main
from studies.errors import ScenarioError
from studies.failure.survivability_map import (
    COLUMNS,
    INNER_SETS,
    SurvivabilityGrid,
    default_failure_sets,
    load_survivability,
    map_points,
    survivability,
)
from studies.scenario import Scenario

ALLOCATORS = ("sqp", "socp:cone=inscribed", "socp:cone=linearized", "qp:backend=daqp")
FIXED_SETS = ("socp:cone=inscribed", "qp:backend=daqp")
"""The inner approximations with a fixed cone; the linearised one moves its cones."""
NO_MAPS = dict(helix_samples=0, horizontal=(), vertical=(), headings=(), rolls=(), pitches=())
PAPER = Scenario.paper().with_values({"failure_response.prioritised": False})
"""The exact program's verdicts (the prioritised answers of the default failure response are
pinned in tests/test_failure_response.py)."""
THRUST = PAPER.with_values({"allocation.force_limit": "thrust"})
TOWARDS_P3 = math.degrees(math.atan2(-2.0, -1.0)) % 360.0
"""243.4 deg: the horizontal normal of the p2-p4 diagonal, pointing to p3 (body frame)."""


def _grid(**axes) -> SurvivabilityGrid:
    return SurvivabilityGrid(**{**NO_MAPS, **axes})


@pytest.mark.parametrize("scenario", [PAPER, THRUST], ids=["unbounded", "thrust-bound"])
def test_inner_approximations_never_claim_what_the_exact_program_cannot(scenario):
    grid = _grid(helix_samples=16, horizontal=(-0.6, -0.2, 0.0, 0.2, 0.6), vertical=(-2.0, 2.0),
                 headings=(0.0, 90.0), rolls=(-20.0, -10.0, 0.0, 10.0, 20.0),
                 pitches=(-10.0, 0.0, 10.0))
    result = survivability(scenario, ALLOCATORS, grid=grid, failure_sets=[(), (0,), (2,)])
    frame = result.compared()
    assert result.exact == "sqp" and result.inner == list(ALLOCATORS[1:])
    inner = frame[frame.constraint_set.isin(INNER_SETS)]
    assert len(inner) == 3 * 3 * grid.size
    assert not (inner.agreement == "inner_only").any()
    assert (inner.feasible <= inner.exact_feasible).all()
    # what an inner approximation finds satisfies the ORIGINAL (10)-(13) and bound
    assert inner.certified[inner.feasible].all()
    bound = scenario.rope_force_bound()
    if bound is not None:
        assert frame.max_force[frame.feasible & frame.certified].max() <= bound * (1 + 1e-6)
    # ... and the fixed ones give something up: the exact program carries more, once a rope
    # is out; the penalty passes of the linearised cones only what sqp carries inaccurately
    lost = inner[inner.agreement == "exact_only"]
    assert len(lost) > 0 and set(lost.agents) <= {"0", "2"}
    _linearized_refuses_only_what_sqp_carries_inaccurately(frame)
    intact = inner[inner.agents == "none"]
    assert (intact.agreement.isin(["both", "ill-posed"])).all()


def _linearized_refuses_only_what_sqp_carries_inaccurately(frame):
    """Where ``socp:cone=linearized`` refuses a point sqp carries, sqp's answer is only
    ``inaccurate``: those wrenches sit at the edge of what (10) and (13) allow at all (the
    relaxed program's certificate), where sqp's forces grow without bound."""
    keys = ["map_name", "point", "agents"]
    sqp = frame[frame.allocator == "sqp"].set_index(keys)
    lin = frame[frame.allocator == "socp:cone=linearized"].set_index(keys)
    lost = lin.index[lin.agreement == "exact_only"]
    assert (sqp.loc[lost, "status"] == "inaccurate").all()
    carried = sqp.index[sqp.status == "optimal"]
    assert lin.loc[carried, "feasible"].all()
    return len(lost)


def test_where_they_disagree_the_exact_program_carries_a_tilted_load():
    """Rope 1 out, hover force, load rolled +10 deg: sqp allocates, the fixed inner
    approximations report infeasible, the linearised cones (penalty passes) allocate as
    sqp does; rolled -10 deg all of them allocate."""
    grid = _grid(rolls=(-10.0, 10.0), pitches=(0.0,))
    frame = survivability(PAPER, ALLOCATORS, grid=grid, failure_sets=[(0,)]).compared()
    by = frame.set_index(["roll_deg", "allocator"])
    assert by.loc[(10.0, "sqp"), "status"] == "optimal"
    assert by.loc[(10.0, "sqp"), "max_force"] < 25.0
    for alloc in FIXED_SETS:
        assert by.loc[(10.0, alloc), "status"] == "infeasible"
        assert by.loc[(10.0, alloc), "agreement"] == "exact_only"
    linearized = by.loc[(10.0, "socp:cone=linearized")]
    assert linearized.status == "optimal" and linearized.agreement == "both"
    assert linearized.certified
    assert linearized.objective <= by.loc[(10.0, "sqp"), "objective"] * (1 + 1e-4)
    assert frame[frame.roll_deg == -10.0].feasible.all()


def test_a_lost_corner_leaves_only_one_side_to_push_the_load_towards():
    """With rope 1 out the centre of mass lies on the p2-p4 diagonal: the moment about it
    comes from rope 3 (up only) and the horizontal forces 0.2 m above the centre of mass,
    so F3z = 0.2 H / 1.79 with H the net horizontal force along the diagonal's normal
    towards p3. Pushed away from the cut corner (H > 0) the load can be carried; towards
    it (H < 0) by no allocator at all."""
    grid = _grid(horizontal=(0.5,), vertical=(0.0, 1.0), headings=(TOWARDS_P3, TOWARDS_P3 - 180))
    frame = survivability(PAPER, ALLOCATORS, grid=grid, failure_sets=[(0,)]).frame
    away = frame[np.isclose(frame.heading_deg, TOWARDS_P3)]
    towards = frame[~np.isclose(frame.heading_deg, TOWARDS_P3)]
    assert away.feasible.all()
    assert not towards.feasible.any() and set(towards.status) == {"infeasible"}


def test_the_helix_phase_decides_whether_a_rope_cut_can_be_redistributed():
    """The centripetal acceleration turns at 2 Omega in the load's frame: for ~10 s of every
    31.4 s not even the exact program carries the reference wrench with rope 1 out; the
    inner approximations lose ~3 s more on each side. At 30 s (the study's cut) it is fine."""
    result = survivability(PAPER, ("sqp", "socp:cone=inscribed", "socp:cone=linearized"),
                           grid=_grid(helix_samples=64), failure_sets=[(0,)])
    frame = result.compared()
    sqp = frame[frame.allocator == "sqp"].set_index("t")
    inner = frame[frame.allocator == "socp:cone=inscribed"].set_index("t")
    linearized = frame[frame.allocator == "socp:cone=linearized"].set_index("t")
    # the 12 that only sqp carries, it carries inaccurately (forces of 60 N to 175 kN):
    # (10) and (13) alone admit no forces there
    assert _linearized_refuses_only_what_sqp_carries_inaccurately(frame) == 12
    assert (linearized.feasible == inner.feasible).all()
    assert sqp.feasible.sum() == 44 and inner.feasible.sum() == 32
    assert not sqp.feasible[(sqp.index > 14.0) & (sqp.index < 22.0)].any()
    assert sqp.feasible[(sqp.index > 27.0) & (sqp.index < 41.0)].all()
    assert inner.feasible[(inner.index > 27.0) & (inner.index < 41.0)].all()
    assert (inner.agreement == "exact_only").sum() == 12
    summary = result.summary().set_index("allocator")
    assert summary.loc["socp:cone=inscribed", "exact_only"] == 12
    assert summary.loc["socp:cone=linearized", "exact_only"] == 12
    assert summary.loc["socp:cone=linearized", "exact_only_optimal"] == 0
    assert summary.loc["sqp", "feasible_fraction"] == pytest.approx(44 / 64)


def test_a_tie_point_inside_the_sphere_is_ill_posed_not_infeasible():
    frame = survivability(PAPER, ("sqp", "qp:backend=daqp"),
                          grid=_grid(rolls=(0.0, 30.0), pitches=(0.0, 30.0)),
                          failure_sets=[()]).frame
    tilted = frame[(frame.roll_deg == 30.0) & (frame.pitch_deg == 30.0)]
    assert set(tilted.status) == {"ill-posed"} and not tilted.feasible.any()
    assert frame[(frame.roll_deg == 0.0) & (frame.pitch_deg == 0.0)].feasible.all()


def test_points_follow_the_grid_and_the_controller_model():
    grid = _grid(helix_samples=4, horizontal=(0.0, 1.0), vertical=(0.0,), headings=(90.0,),
                 rolls=(5.0,), pitches=(0.0, -5.0))
    light = PAPER.with_values({"model.load_mass": 0.5})
    points = map_points(light, grid)
    assert [p.map for p in points] == ["helix"] * 4 + ["acceleration"] * 2 + ["attitude"] * 2
    acc = points[5]
    assert dict(acc.coords) == {"heading_deg": 90.0, "a_h": 1.0, "a_v": 0.0}
    np.testing.assert_allclose(acc.force, 1.5 * np.array([0.0, 1.0, 9.81]), atol=1e-12)
    assert points[7].attitude == pytest.approx((math.radians(5.0), math.radians(-5.0), 0.0))
    helix = points[1]
    assert dict(helix.coords)["t"] == pytest.approx(2 * math.pi / 0.1 / 4)
    assert helix.attitude[2] == pytest.approx(0.1 * dict(helix.coords)["t"])
    assert grid.size == len(points)


def test_pairs_fail_together_only_when_there_are_more_than_four_ropes():
    assert default_failure_sets(4) == ((), (0,), (1,), (2,), (3,))
    six = default_failure_sets(6)
    assert len(six) == 1 + 6 + 15 and (0, 5) in six
    hexagon = PAPER.with_values({"load.layout": "ellipse", "load.count": 6})
    frame = survivability(hexagon, ("sqp",), grid=_grid(rolls=(0.0,), pitches=(0.0,))).frame
    assert len(frame) == 22 and "0+5" in set(frame.agents) and "1+6" in set(frame.ropes)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"helix_samples": -1}, "grid.helix_samples"),
    ({"rolls": (0.0, 95.0)}, "grid.rolls"),
    ({"horizontal": (0.0, 0.0)}, "grid.horizontal"),
    ({"pitches": (0.0, float("nan"))}, "grid.pitches[1]"),
    ({"headings": "north"}, "grid.headings"),
])
def test_a_bad_grid_names_its_field(kwargs, field):
    with pytest.raises(ScenarioError) as info:
        SurvivabilityGrid(**kwargs)
    assert info.value.field == field


def test_grid_tables_accept_ranges_and_refuse_unknown_keys():
    grid = SurvivabilityGrid.from_dict({"rolls": {"low": -10.0, "high": 10.0, "count": 5},
                                        "helix_samples": 8})
    assert grid.rolls == (-10.0, -5.0, 0.0, 5.0, 10.0) and grid.helix_samples == 8
    for table, field in (({"rols": [0.0]}, "grid.rols"),
                         ({"rolls": {"low": 0.0, "high": 1.0}}, "grid.rolls.count"),
                         ({"rolls": {"low": 1.0, "high": 0.0, "count": 2}}, "grid.rolls.high")):
        with pytest.raises(ScenarioError) as info:
            SurvivabilityGrid.from_dict(table)
        assert info.value.field == field
    with pytest.raises(ScenarioError) as info:
        survivability(PAPER, ("sqp",), grid=_grid(), failure_sets=[(4,)])
    assert info.value.field == "failures[0]"
    with pytest.raises(ScenarioError) as info:
        survivability(PAPER, ("sqp", "nosuch"), grid=_grid())
    assert info.value.field == "allocators[1]"


def test_write_saves_the_tables_and_the_heat_maps(tmp_path):
    grid = _grid(helix_samples=8, horizontal=(-0.5, 0.5), vertical=(0.0, 1.0), headings=(0.0,),
                 rolls=(-10.0, 10.0), pitches=(0.0, 5.0))
    result = survivability(THRUST, ("sqp", "qp:backend=daqp"), grid=grid,
                           failure_sets=[(), (1,)])
    paths = result.write(tmp_path)
    names = {p.name for p in paths}
    assert {"survivability.csv", "survivability_summary.csv", "helix.png",
            "acceleration_h0.png", "attitude.png", "disagreement_acceleration_h0.png",
            "disagreement_attitude.png"} <= names
    back = load_survivability(tmp_path)
    assert list(back.columns) == list(COLUMNS) and len(back) == 2 * 2 * grid.size
    assert set(back.agents) == {"none", "1"} and set(back.ropes) == {"none", "2"}
    assert back.force_bound.iloc[0] == pytest.approx(36.3119, abs=1e-3)


def test_cli_maps_and_refuses_bad_input_with_one_line(tmp_path, capsys):
    grid = tmp_path / "grid.toml"
    grid.write_text("[grid]\nhelix_samples = 4\nhorizontal = []\nvertical = []\n"
                    "headings = []\nrolls = [0.0, 10.0]\npitches = [0.0]\n")
    out = tmp_path / "map"
    code = main(["survivability", "--grid", str(grid), "--failures", "none", "0",
                 "--allocators", "sqp", "qp:backend=daqp", "--out", str(out), "--jobs", "1",
                 "-q", "--set", "allocation.force_limit=thrust"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "rope bound 36.31 N" in printed and "exact only" in printed
    assert (out / "survivability.csv").is_file() and (out / "manifest.json").is_file()
    assert (out / "figures" / "attitude.png").is_file()
    for argv, start in ((["--failures", "7"], "squadlift: error: failures[0]"),
                        (["--failures", "x"], "squadlift: error: --failures"),
                        (["--set", "rope.stifness=1"], "squadlift: error: rope.stifness")):
        assert main(["survivability", "--grid", str(grid), "--out", str(out), *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(start), err
    grid.write_text("rols = [0.0]\n")
    assert main(["survivability", "--grid", str(grid), "--out", str(out)]) == 2
    assert capsys.readouterr().err.startswith("squadlift: error: grid.rols")
