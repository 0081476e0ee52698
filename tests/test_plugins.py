"""Allocators from anywhere: entry points of ``squadlift.allocators``, ``module:Class`` specs,
and one-line errors (exit 2) for every way a plug-in can be broken, never hiding the
built-in allocators. The entry points are installed as a real distribution's metadata in a
temporary folder on ``sys.path`` (``importlib.metadata`` reads it as it reads site-packages);
``test_plugin_package`` installs the example package with pip."""

from __future__ import annotations

import pytest

from allocation import AllocationError, available_allocators, make_allocator, parse_spec
from allocation.plugins import PluginError, builtin_sources, plugin_sources
from studies.cli import main
from studies.loop.allocators import check_allocators
from tests.plugin_classes import MinimumForce

ENTRY_POINTS = """\
[squadlift.allocators]
minforce = tests.plugin_classes:MinimumForce
refuses = tests.plugin_classes:Refuses
missing-module = no_such_module_for_squadlift:Thing
missing-class = tests.plugin_classes:NoSuchClass
not-an-allocator = tests.plugin_classes:NotAnAllocator
not-a-path = this is not a path
sqp = tests.plugin_classes:MinimumForce
"""


@pytest.fixture
def plugins(tmp_path, monkeypatch):
    """A distribution ``squadlift-test-plugins 1.0`` registering good and broken entry points."""
    info = tmp_path / "squadlift_test_plugins-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: squadlift-test-plugins\n"
                                   "Version: 1.0\n")
    (info / "entry_points.txt").write_text(ENTRY_POINTS)
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


def cli(argv, capsys) -> tuple[int, str, str]:
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


# -- specs --------------------------------------------------------------------------------
def test_a_spec_may_name_a_class_with_options():
    assert parse_spec("tests.plugin_classes:MinimumForce") == (
        "tests.plugin_classes:MinimumForce", {})
    assert parse_spec("tests.plugin_classes:MinimumForce:solver=scs,equality_tolerance=1e-5") \
        == ("tests.plugin_classes:MinimumForce", {"solver": "scs", "equality_tolerance": 1e-5})
    assert parse_spec("qp:backend=daqp") == ("qp", {"backend": "daqp"})
    with pytest.raises(AllocationError, match="not key=value"):
        parse_spec("qp:faces")  # a built-in's name is never read as a module
    alloc = make_allocator("tests.plugin_classes:MinimumForce:solver=scs")
    assert isinstance(alloc, MinimumForce)
    assert alloc.label == "tests.plugin_classes:MinimumForce:solver=scs"
    assert make_allocator(alloc.label).label == alloc.label  # a label is a spec again


def test_a_class_path_spec_is_accepted_by_the_study_checks():
    specs = ("socp", "tests.plugin_classes:MinimumForce")
    assert check_allocators(specs) == specs


# -- entry points -------------------------------------------------------------------------
def test_entry_points_are_found_with_their_distribution(plugins):
    sources = {s.name: s for s in plugin_sources()}
    assert sources["minforce"].origin == "plug-in squadlift-test-plugins 1.0"
    assert sources["minforce"].problem is None
    assert "built-in" in sources["sqp"].problem  # a built-in's name is reserved
    assert "not module:Class" in sources["not-a-path"].problem
    alloc = make_allocator("minforce:solver=scs")
    assert isinstance(alloc, MinimumForce) and alloc.label == "minforce:solver=scs"
    assert type(make_allocator("sqp")).__name__ == "SQPAllocator"
    assert "minforce" in available_allocators(plugins=True)
    assert available_allocators() == [s.name for s in builtin_sources()]


@pytest.mark.parametrize(("spec", "reason"), [
    ("missing-module", "module 'no_such_module_for_squadlift' does not import: "
                       "ModuleNotFoundError"),
    ("missing-class", "has no 'NoSuchClass'"),
    ("not-an-allocator", "is not a subclass of allocation.Allocator"),
    ("not-a-path", "is not module:Class"),
    ("refuses:level=1", "refused its options {'level': 1}: RuntimeError: level must be 0 "
                        "really"),
    ("minforce:weight=1", "unexpected keyword argument 'weight'"),
    ("no-such-plugin", "unknown allocator; available: pinv, qp, socp, sqp; plug-ins: "),
    ("no_such_module_for_squadlift.x:Allocator", "does not import"),
])
def test_a_broken_plugin_is_one_error_naming_it(plugins, spec, reason):
    with pytest.raises(AllocationError) as info:
        make_allocator(spec)
    assert reason in str(info.value)
    assert "\n" not in str(info.value)
    assert spec.split(":")[0] in str(info.value)


@pytest.mark.parametrize("spec", ["missing-module", "not-an-allocator", "refuses:level=1",
                                  "minforce:weight=1", "no-such-plugin",
                                  "tests.plugin_classes:WrongShapeX"])
def test_the_cli_exits_2_with_one_line_for_a_broken_plugin(plugins, capsys, spec):
    code, out, err = cli(["run", "--quiet", "--allocator", spec, "--set",
                          "simulation.duration=0.1"], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("squadlift: error: ")
    assert spec.split(":")[0] in lines[0]


def test_plugin_errors_are_plugin_errors(plugins):
    with pytest.raises(PluginError):
        make_allocator("not-an-allocator")
    with pytest.raises(PluginError):
        make_allocator("tests.plugin_classes:NotAnAllocator")


def test_listing_shows_builtins_plugins_origins_options_and_broken_ones(plugins, capsys):
    code, out, err = cli(["allocators"], capsys)
    assert code == 0
    for name in ("pinv", "qp", "socp", "sqp"):
        assert f"\n{name}  (default: " in "\n" + out  # never hidden by a broken plug-in
    assert ("minforce  (default: minforce; plug-in squadlift-test-plugins 1.0, "
            "tests.plugin_classes:MinimumForce)") in out
    assert "options: solver=CLARABEL, solver_options=none, equality_tolerance=1e-06" in out
    assert "socp:cone=linearized" in out and "--allocator minforce" in out
    broken = [line for line in out.splitlines() if line.startswith(
        ("missing-module", "missing-class", "not-an-allocator", "not-a-path", "sqp  (plug-in"))]
    assert len(broken) == 5
    assert any("does not import: ModuleNotFoundError" in line for line in broken)
    assert any("is a built-in allocator's name" in line for line in broken)


def test_listing_without_plugins_says_so(capsys):
    code, out, _ = cli(["allocators"], capsys)
    assert code == 0
    assert "plug-in allocators (entry-point group squadlift.allocators):" in out


def test_a_plugin_flies_in_the_closed_loop_from_the_cli(plugins, capsys, tmp_path):
    out = tmp_path / "cmp"
    code, text, err = cli(["compare", "--quiet", "--set", "simulation.duration=0.4",
                           "--allocators", "socp", "minforce", "--out", str(out)], capsys)
    assert code == 0, err
    table = (out / "comparison.csv").read_text()
    assert "minforce" in table and "minforce" in text


def test_the_example_sweep_names_the_installed_example_plugin_both_ways():
    """``tasks.py`` installs ``examples/smooth-allocator``; its sweep resolves both names."""
    from pathlib import Path

    from studies.batch.spec import SweepSpec

    spec = SweepSpec.from_toml(Path(__file__).resolve().parent.parent / "examples"
                               / "smooth_sweep.toml")
    labels = {task.allocator_label for task in spec.runs()}
    assert labels == {"socp:cone=linearized,backend=clarabel", "smooth",
                      "squadlift_smooth:SmoothAllocator:weight=0.5"}
