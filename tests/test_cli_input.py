"""What the command line does with input a new user gets wrong: one line and exit 2, before
any simulation, naming the field or file; and what its output files look like."""

from __future__ import annotations

import contextlib
import io
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from studies.batch.spec import SweepSpec
from studies.cli import main
from studies.errors import ScenarioError
from studies.failure import FailureSpec
from studies.files import write_text

ROOT = Path(__file__).resolve().parent.parent
SHORT = ["--set", "simulation.duration=0.2", "--quiet"]


def run_cli(argv: list[str], capsys) -> tuple[int, str]:
    with contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    return code, capsys.readouterr().err


@pytest.mark.parametrize("command", [["run"], ["sweep"], ["failure"],
                                     ["survivability", "--grid"]])
def test_a_non_utf8_input_file_exits_2_with_one_line_naming_it(command, tmp_path, capsys):
    bad = tmp_path / "latin1.toml"
    bad.write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
    code, err = run_cli([*command, str(bad), "--out", str(tmp_path / "out")], capsys)
    assert code == 2
    assert err.count("\n") == 1 and "latin1.toml" in err and "UTF-8" in err


def test_figures_on_a_run_with_an_empty_timeseries_exits_2_naming_the_file(tmp_path, capsys):
    out = tmp_path / "run"
    assert run_cli(["run", *SHORT, "--allocator", "pinv", "--out", str(out)], capsys)[0] == 0
    (out / "timeseries.parquet").write_text("")
    code, err = run_cli(["figures", str(out)], capsys)
    assert code == 2 and err.count("\n") == 1 and "timeseries.parquet" in err


@pytest.mark.parametrize("name", ["../../escape", "", "a/b", ".hidden", "..", "x\\y"])
@pytest.mark.parametrize("spec", [SweepSpec, FailureSpec])
def test_a_spec_name_must_be_one_folder_name(spec, name):
    text = f"name = '{name}'\nallocators = ['pinv']\n"
    if spec is FailureSpec:
        text += "agents = [0]\ntimes = [0.1]\n"
    with pytest.raises(ScenarioError, match="name"):
        spec.from_toml(text)


def test_a_spec_file_stem_is_a_valid_default_name(tmp_path):
    path = tmp_path / "my sweep-2.toml"
    path.write_text('allocators = ["pinv"]\n')
    assert SweepSpec.from_toml(path).name == "my sweep-2"


def test_written_files_follow_the_umask_not_mode_0600(tmp_path):
    old = os.umask(0o002)
    try:
        path = write_text(tmp_path / "shared.txt", "x")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o664


@pytest.mark.parametrize("command", [["run", "--allocator", "pinv"],
                                     ["compare", "--allocators", "pinv"]])
def test_an_unwritable_out_folder_is_refused_before_simulating(command, tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code, err = run_cli([*command, *SHORT,
                         "--out", str(blocker / "out")], capsys)
    assert code == 2 and "--out" in err and err.count("\n") == 1


def test_the_paper_inertia_warning_is_one_line_once_per_process():
    code = ("from studies import Scenario, simulate\n"
            "s = Scenario.paper().with_values({'simulation.duration': 0.05})\n"
            "simulate(s, 'pinv'); simulate(s, 'pinv')\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, check=True)
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "UnphysicalInertiaWarning" in lines[0], done.stderr
