"""Input that is too large or not what it claims to be is refused up front, naming the field:
run sizes, polyhedral faces, tie points inside the sphere, numbers given as strings,
repeated options and repeated allocators; solver exceptions become a status."""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest

from allocation import AllocationError, AllocationProblem, AllocationStatus, make_allocator
from studies.cli import main
from studies.errors import ScenarioError
from studies.loop import compare
from studies.scenario import PAPER_TIE_POINTS, Scenario

PAPER = Scenario.paper()


def run_cli(argv: list[str], capsys) -> tuple[int, str]:
    with contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    return code, capsys.readouterr().err


@pytest.mark.parametrize(("assignment", "field"), [
    ("simulation.duration=1e12", "simulation.duration"),
    ("simulation.dt=1e-300", "simulation.dt"),
    ("adaptive.hidden=100000000", "adaptive.hidden"),
])
def test_a_run_too_large_for_memory_exits_2_naming_the_field_and_the_size(
        assignment, field, tmp_path, capsys):
    code, err = run_cli(["run", "-q", "--set", assignment, "--out", str(tmp_path)], capsys)
    assert code == 2 and err.count("\n") == 1
    assert f"{field}=" in err and "GiB" in err


def test_a_long_but_reasonable_run_is_accepted():
    assert PAPER.with_values({"simulation.duration": 3600.0}).simulation.duration == 3600.0


def test_too_many_polyhedral_faces_are_refused_naming_faces(tmp_path, capsys):
    with pytest.raises(AllocationError, match="faces"):
        make_allocator("qp:faces=100000")
    assert make_allocator("qp:faces=256").label.endswith("faces=256")
    code, err = run_cli(["run", "-q", "--allocator", "qp:faces=100000", "--out",
                         str(tmp_path)], capsys)
    assert code == 2 and "faces=100000" in err


def test_a_tie_point_inside_the_sphere_is_a_scenario_error_naming_load_tie_points(capsys):
    points = [list(p) for p in PAPER_TIE_POINTS]
    points[3] = [0.0, 0.0, 3.0]
    with pytest.raises(ScenarioError, match=r"^load\.tie_points\[3\]="):
        PAPER.with_values({"load.tie_points": points})
    code, err = run_cli(["run", "--describe", "--set", f"load.tie_points={points}"], capsys)
    assert code == 2 and "load.tie_points[3]" in err


def test_an_absurd_load_mass_is_refused_naming_load_mass():
    with pytest.raises(ScenarioError, match=r"^load\.mass="):
        PAPER.with_values({"load.mass": 1e308})


def test_numeric_strings_are_refused_for_float_fields():
    with pytest.raises(ScenarioError, match=r"^load\.mass=.*string"):
        PAPER.with_values({"load.mass": "3.5"})
    with pytest.raises(ScenarioError, match="string"):
        Scenario.from_toml('[load]\nmass = "3.5"\n')
    with pytest.raises(AllocationError, match=r"^sphere_radius=.*string"):
        AllocationProblem(np.array(PAPER_TIE_POINTS), np.eye(3), np.array([0, 0, 30.0]),
                          np.zeros(3), sphere_height=4.0, sphere_radius="3.5")


def test_a_repeated_allocator_option_is_refused():
    with pytest.raises(AllocationError, match="faces.*twice"):
        make_allocator("qp:faces=8,faces=16")


def test_compare_refuses_the_same_allocator_twice(tmp_path, capsys):
    with pytest.raises(ScenarioError, match=r"allocators\[1\]"):
        compare(PAPER, ["pinv", "pinv"])
    code, err = run_cli(["compare", "-q", "--allocators", "qp:backend=daqp",
                         "qp:backend=daqp,faces=8", "--out", str(tmp_path)], capsys)
    assert code == 2 and "--allocators[1]" in err


@pytest.mark.parametrize("spec", ["qp", "qp:backend=osqp", "qp:backend=qpsolvers.osqp"])
def test_an_osqp_exception_becomes_a_failed_status(spec):
    allocator = make_allocator(spec)
    huge = AllocationProblem(np.array(PAPER_TIE_POINTS), np.eye(3), np.array([0, 0, 1e31]),
                             np.zeros(3), sphere_height=2.0, sphere_radius=1.0)
    result = allocator.solve(huge)
    assert result.status is AllocationStatus.FAILED and np.isfinite(result.forces).all()
    fine = AllocationProblem(np.array(PAPER_TIE_POINTS), np.eye(3), np.array([0, 0, 30.0]),
                             np.zeros(3), sphere_height=2.0, sphere_radius=1.0)
    assert allocator.solve(fine).status.found
