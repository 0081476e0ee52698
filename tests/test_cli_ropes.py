"""``squadlift run``, ``compare`` and ``figures`` for loads with other than four ropes: the
figures draw the layout's tie points, one per quad-rotor."""

from __future__ import annotations

import contextlib
import io
import json

import pandas as pd
import pytest

from studies.cli import main
from studies.errors import ScenarioError
from studies.plots.run import maneuver_3d

SHORT = ["--set", "simulation.duration=0.3", "--quiet"]
LAYOUTS = {3: ["--set", "load.layout=ellipse", "--set", "load.count=3"],
           6: ["--set", "load.layout=rectangle", "--set", "load.count=6"]}


def run_cli(argv: list[str]) -> int:
    with contextlib.redirect_stdout(io.StringIO()):
        return main(argv)


@pytest.mark.parametrize("ropes", sorted(LAYOUTS))
def test_run_and_figures_work_for_a_load_with_other_than_four_ropes(ropes, tmp_path):
    out = tmp_path / "run"
    assert run_cli(["run", *SHORT, *LAYOUTS[ropes], "--allocator", "pinv",
                    "--out", str(out)]) == 0
    assert json.loads((out / "manifest.json").read_text())["kind"] == "run"
    assert (out / "figures" / "maneuver_3d.png").stat().st_size > 0
    (out / "figures" / "maneuver_3d.png").unlink()
    assert run_cli(["figures", str(out)]) == 0
    assert (out / "figures" / "maneuver_3d.png").is_file()


def test_compare_works_for_a_load_with_six_ropes(tmp_path):
    out = tmp_path / "cmp"
    assert run_cli(["compare", *SHORT, *LAYOUTS[6], "--allocators", "pinv",
                    "qp:backend=daqp", "--out", str(out)]) == 0
    assert len(pd.read_csv(out / "comparison.csv")) == 2
    assert (out / "manifest.json").is_file()


def test_maneuver_figure_refuses_tie_points_that_do_not_match_the_quads(tmp_path):
    out = tmp_path / "run"
    assert run_cli(["run", *SHORT, *LAYOUTS[3], "--allocator", "pinv", "--out", str(out)]) == 0
    ts = pd.read_parquet(out / "timeseries.parquet")
    paper_points = [[2, 1, 0.2], [2, -1, 0.2], [-2, -1, 0.2], [-2, 1, 0.2]]
    with pytest.raises(ScenarioError, match="tie_points"):
        maneuver_3d(ts, tie_points=paper_points)
