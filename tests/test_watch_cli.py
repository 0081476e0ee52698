"""``squadlift animate``, ``squadlift view`` and ``--animate`` of run, compare and failure,
end to end on short runs."""

from __future__ import annotations

import json

from PIL import Image

from studies.cli import main

SHORT = ["--set", "simulation.duration=0.6", "--quiet"]


def _gif_frames(path) -> int:
    with Image.open(path) as image:
        return image.n_frames


def test_animate_writes_the_gif_beside_the_figures_and_obeys_its_options(cut_runs, capsys):
    run = cut_runs[0]
    assert main(["animate", str(run), "--fps", "5"]) == 0
    default = run / "figures" / "animation.gif"
    assert f"wrote {default}" in capsys.readouterr().out
    assert _gif_frames(default) == 10  # 0 .. 1.8 s every 0.2 s of a 1.98 s run
    out = run.parent / "part.gif"
    assert main(["animate", str(run), "--fps", "10", "--speed", "2", "--start", "1.0",
                 "--end", "1.8", "--out", str(out)]) == 0
    assert _gif_frames(out) == 5


def test_animate_refuses_a_bad_folder_or_option_with_one_line(cut_runs, tmp_path, capsys):
    assert main(["animate", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a run folder" in err[0]
    assert main(["animate", str(cut_runs[0]), "--fps", "0", "--out",
                 str(tmp_path / "x.gif")]) == 2
    assert capsys.readouterr().err.startswith("squadlift: error: fps=0.0")


def test_view_writes_one_page_of_every_run(cut_runs, capsys):
    assert main(["view", *map(str, cut_runs)]) == 0
    page = cut_runs[0].parent / "view.html"
    assert f"wrote {page}" in capsys.readouterr().out
    text = page.read_text(encoding="utf-8")
    start = text.index('<script id="squadlift-data" type="application/json">')
    data = json.loads(text[text.index(">", start) + 1: text.index("</script>", start)])
    assert len(data["runs"]) == 2
    assert main(["view", str(cut_runs[0]), "--labels", "a", "b"]) == 2


def test_run_animates_only_when_asked(tmp_path):
    plain, animated = tmp_path / "plain", tmp_path / "animated"
    assert main(["run", *SHORT, "--allocator", "pinv", "--out", str(plain)]) == 0
    assert not (plain / "figures" / "animation.gif").exists()
    assert main(["run", *SHORT, "--allocator", "pinv", "--animate", "--out",
                 str(animated)]) == 0
    assert _gif_frames(animated / "figures" / "animation.gif") == 6


def test_compare_animates_each_run_beside_its_figures(tmp_path):
    out = tmp_path / "cmp"
    assert main(["compare", *SHORT, "--allocators", "pinv", "qp:backend=daqp", "--animate",
                 "--out", str(out)]) == 0
    gifs = sorted(out.glob("figures/*/animation.gif"))
    assert [g.parent.name for g in gifs] == sorted(p.name for p in (out / "runs").iterdir()
                                              if p.is_dir())
    assert main(["view", str(out)]) == 0  # a compare folder stands for its runs
    assert (out / "view.html").is_file()


def test_failure_study_animates_each_run_in_its_folder(tmp_path):
    spec = tmp_path / "tiny.toml"
    spec.write_text('allocators = ["pinv"]\ntimes = [0.2]\n[overrides]\n'
                    "simulation.duration = 0.4\n")
    out = tmp_path / "out"
    assert main(["failure", str(spec), "--out", str(out), "--jobs", "1", "-q",
                 "--no-figures", "--animate"]) == 0
    gifs = list(out.glob("runs/*/animation.gif"))
    assert len(gifs) == 1
    stamp = gifs[0].stat().st_mtime_ns
    assert main(["failure", str(spec), "--out", str(out), "--jobs", "1", "-q",
                 "--no-figures", "--animate"]) == 0
    assert gifs[0].stat().st_mtime_ns == stamp  # a resumed study keeps its animations


def test_sweep_animates_each_finished_run_in_its_folder(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text('allocators = ["pinv"]\n[overrides]\nsimulation.duration = 0.4\n'
                    "[grid]\nwind.amplitude = [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]\n")
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--jobs", "1", "--quiet", "--animate", "--out",
                 str(out)]) == 0
    runs = [p for p in (out / "runs").iterdir() if p.is_dir()]
    assert len(runs) == 2
    assert all(_gif_frames(run / "animation.gif") == 4 for run in runs)
