"""The one spec mechanism of the studies (``studies.batch.spec_base.StudySpec``): the sweep and
the failure spec read TOML and refuse bad keys alike, with one-line errors naming the key as
written and the value; the survivability grid reads its file the same way; and the lazy
re-exports of the studies subpackages."""

from __future__ import annotations

import importlib

import pytest

from studies.batch.spec import SweepSpec
from studies.errors import ScenarioError
from studies.failure import FailureSpec, SurvivabilityGrid

SPECS = [SweepSpec, FailureSpec]


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: s.__name__)
@pytest.mark.parametrize(("text", "field", "reason"), [
    ("bogus = 1", "bogus", "unknown key; known keys: name, description, scenario"),
    ('allocators = "pinv"', "allocators", "must be a list"),
    ("overrides = 3", "overrides", "must be a table"),
    ("[overrides]\nrope.stiffness = 1.0\n'rope.stiffness' = 2.0", "overrides.rope.stiffness",
     "is given twice"),
    ("[overrides]\nrope.bogus = 1.0", "overrides.rope.bogus", ""),
    ("name = '../escape'", "name", "must be a folder name"),
    ("scenario = 3", "scenario", "must be a scenario file name or a table"),
    ("[scenario]\nrope = {stiffness = -1.0}", "scenario.rope.stiffness", "must be > 0"),
])
def test_the_study_specs_refuse_a_bad_key_alike_naming_it(spec, text, field, reason):
    with pytest.raises(ScenarioError) as info:
        spec.from_toml(text + "\n")
    exc = info.value
    assert exc.field == field and reason in exc.reason
    assert "\n" not in str(exc) and str(exc).startswith(f"{field}=")


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: s.__name__)
def test_a_spec_file_is_read_relative_to_its_folder_and_named_after_it(spec, tmp_path):
    (tmp_path / "base.toml").write_text("[rope]\nstiffness = 77.0\n")
    path = tmp_path / "my_study.toml"
    path.write_text('scenario = "base.toml"\nallocators = ["pinv"]\n')
    read = spec.from_toml(path)
    assert read.name == "my_study" and read.allocators == ("pinv",)
    assert read.base.rope.stiffness == 77.0
    assert read.source == {"scenario": "base.toml", "allocators": ["pinv"]}
    assert spec.from_toml('allocators = ["pinv"]\n').name == spec.KIND


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: s.__name__)
def test_a_spec_file_that_is_not_utf8_or_not_toml_is_one_error_naming_it(spec, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_bytes(b"name = '\xff'\n")
    with pytest.raises(ScenarioError, match="is not UTF-8 text") as info:
        spec.from_toml(path)
    assert info.value.field == "spec" and info.value.value == str(path)
    path.write_text("name = \n")
    with pytest.raises(ScenarioError, match="is not valid TOML"):
        spec.from_toml(path)


def test_the_failure_recovery_table_is_read_as_its_settings():
    spec = FailureSpec.from_toml('allocators = ["pinv"]\n[recovery]\nfactor = 3.0\n')
    assert spec.recovery.factor == 3.0 and spec.recovery.hold == 1.0
    with pytest.raises(ScenarioError, match="unknown key; known keys: factor, floor, hold"):
        FailureSpec.from_toml("[recovery]\nfactr = 3.0\n")
    with pytest.raises(ScenarioError, match="must be a table"):
        FailureSpec.from_toml("recovery = 3.0\n")


def test_a_sweep_max_runs_given_to_from_toml_replaces_the_files():
    text = "max_runs = 5\n[grid]\nrope.stiffness = [50.0, 100.0]\n"
    assert SweepSpec.from_toml(text).max_runs == 5
    assert SweepSpec.from_toml(text, max_runs=9).max_runs == 9


def test_the_survivability_grid_reads_its_file_like_a_spec(tmp_path):
    path = tmp_path / "grid"  # any file name
    path.write_text("[grid]\nhelix_samples = 4\nrolls = {low = -10, high = 10, count = 3}\n")
    grid = SurvivabilityGrid.from_toml(path)
    assert grid.helix_samples == 4 and grid.rolls == (-10.0, 0.0, 10.0)
    path.write_bytes(b"helix_samples = '\xff'\n")
    with pytest.raises(ScenarioError, match="is not UTF-8 text") as info:
        SurvivabilityGrid.from_toml(path)
    assert info.value.field == "--grid"
    with pytest.raises(ScenarioError) as info:
        SurvivabilityGrid.from_toml("helix_samples = 4\nbogus = 1\n")
    assert info.value.field == "grid.bogus"


@pytest.mark.parametrize("package", ["studies", "studies.batch", "studies.failure",
                                     "studies.loop", "studies.plots"])
def test_the_studies_packages_serve_their_exports_lazily_and_refuse_others(package):
    module = importlib.import_module(package)
    assert module.__all__ == sorted(module.__all__) and module.__all__
    for name in module.__all__:
        assert getattr(module, name) is not None
    with pytest.raises(AttributeError, match=f"module '{package}' has no attribute 'nope'"):
        module.nope  # noqa: B018
