"""The figure scripts of saved runs (``benchmarks/*_figure.py``) draw a PNG a reader can open
from the runs a user saved, and print their table."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

BENCHMARKS = Path(__file__).parents[1] / "benchmarks"
SCRIPTS = ["follow_figure", "elastic_tension_figure", "carrier_tilt_figure"]


@pytest.fixture(scope="module")
def scripts():
    sys.path.insert(0, str(BENCHMARKS))
    try:
        yield {name: importlib.import_module(name) for name in SCRIPTS}
    finally:
        sys.path.remove(str(BENCHMARKS))


@pytest.mark.parametrize("name", SCRIPTS)
def test_a_figure_script_draws_the_saved_runs(scripts, name, cut_runs, tmp_path, capsys):
    out = tmp_path / f"{name}.png"
    assert scripts[name].main([*map(str, cut_runs), "--out", str(out)]) == 0
    pixels = np.asarray(Image.open(out).convert("L"))
    assert pixels.shape[0] > 300 and pixels.std() > 5.0  # not a blank page
    assert f"wrote {out}" in capsys.readouterr().out


def test_the_follow_figure_measures_each_survivors_angle_to_its_rope(scripts, cut_runs):
    """The angle is in [0, pi] wherever a rope is allocated at least ``TAUT``, NaN where it
    is not (the cut rope after the cut), and 0 where the quad-rotor sits along its force
    (the first sample: the start places the quad-rotors along the allocation)."""
    from saved_runs import read_run

    figure = scripts["follow_figure"]
    ts, scenario = read_run(cut_runs[0])
    angles = figure.lie_angles(ts, scenario)
    assert angles.shape == (len(ts), scenario.n)
    sizes = np.stack([np.linalg.norm(ts[[f"F{i}_{a}" for a in "xyz"]].to_numpy(), axis=1)
                      for i in range(1, scenario.n + 1)], axis=1)
    taut = sizes >= figure.TAUT
    assert not taut[ts.t.to_numpy() > 1.1, 0].any()
    np.testing.assert_array_equal(np.isfinite(angles), taut)
    assert (angles[taut] >= 0.0).all() and (angles[taut] <= np.pi).all()
    np.testing.assert_allclose(angles[0], 0.0, atol=1e-6)
