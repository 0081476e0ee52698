"""Animations of saved runs (``studies.plots.animation``): frame count and size, frames that
change, a cut rope drawn as cut from its time, MP4 through ffmpeg or a clear error."""

from __future__ import annotations

import shutil
import sys

import numpy as np
import pytest
from PIL import Image

from studies.errors import ScenarioError
from studies.plots.animation import Animator, animate, ffmpeg_executable
from studies.plots.recording import CUT, TAUT, Recording, read_run

from .saved_runs import CUT_TIME


def _frames(path) -> list[np.ndarray]:
    with Image.open(path) as image:
        out = []
        for k in range(image.n_frames):
            image.seek(k)
            out.append(np.asarray(image.convert("RGB")))
    return out


def test_a_gif_has_one_frame_per_tenth_of_a_second_at_10_fps_and_the_asked_size(cut_runs,
                                                                                tmp_path):
    run = cut_runs[0]
    t = read_run(run).timeseries.t.to_numpy()
    path = animate(run, tmp_path / "a.gif", fps=10, size=(320, 280))
    frames = _frames(path)
    assert len(frames) == int(np.floor((t[-1] - t[0]) * 10 + 1e-9)) + 1
    assert frames[0].shape == (280, 320, 3)
    with Image.open(path) as image:
        assert image.format == "GIF"
        assert image.info["duration"] == 100


def test_speed_start_and_end_choose_the_frames(cut_runs, tmp_path):
    path = animate(cut_runs[0], tmp_path / "b.gif", fps=5, speed=2.0, start=0.4, end=1.6,
                   size=(320, 280))
    assert len(_frames(path)) == 4  # 0.4, 0.8, 1.2, 1.6 s: 0.4 s of flight per frame


def test_successive_frames_differ(cut_runs, tmp_path):
    frames = _frames(animate(cut_runs[0], tmp_path / "c.gif", fps=10, size=(320, 280)))
    changed = [np.count_nonzero(np.any(a != b, axis=2))
               for a, b in zip(frames[:-1], frames[1:], strict=True)]
    assert min(changed) > 20  # at least the clock and the cursor move every frame
    assert np.count_nonzero(np.any(frames[0] != frames[-1], axis=2)) > 500


def test_the_cut_rope_is_drawn_cut_from_its_time_and_the_others_are_not(cut_runs):
    rec = Recording.read(cut_runs[0])
    after = rec.t >= CUT_TIME - 1e-9
    assert np.all(rec.rope_state[after, 0] == CUT) and not np.any(rec.rope_state[~after, 0]
                                                                   == CUT)
    assert not np.any(rec.rope_state[:, 1:] == CUT)
    animator = Animator(rec, size=(320, 280))
    try:
        before, later = int(np.flatnonzero(~after)[-1]), int(np.flatnonzero(after)[0])
        animator.draw(before)
        rope = animator.ropes[0]
        assert rec.rope_state[before, 0] == TAUT
        assert rope.get_linestyle() == "-"
        assert not np.isnan(rope.get_data_3d()[0]).any()
        animator.draw(later)
        assert rope.get_linestyle() == ":"
        assert rope.get_color() == "#d62728"
        xs = rope.get_data_3d()[0]
        assert np.isnan(xs).sum() == 1 and len(xs) == 5  # two stubs, the middle left out
        assert animator.ropes[1].get_linestyle() in ("-", "--")
        assert "rope 1 cut" in animator.title.get_text()
    finally:
        animator.close()


def test_rendering_reads_the_saved_files_and_never_simulates(cut_runs, tmp_path, monkeypatch):
    from studies.loop import closed_loop

    def refuse(*args, **kwargs):
        raise AssertionError("rendering simulated")

    monkeypatch.setattr(closed_loop, "simulate", refuse)
    monkeypatch.setattr(closed_loop.ClosedLoop, "build", refuse)
    folder = tmp_path / "copy"
    shutil.copytree(cut_runs[1], folder)
    (folder / "adaptive_weights.parquet").unlink()
    assert animate(folder, tmp_path / "d.gif", fps=5, size=(320, 280)).stat().st_size > 0


@pytest.mark.skipif(ffmpeg_executable() is None, reason="no ffmpeg (pip install imageio-ffmpeg)")
def test_an_mp4_has_the_frames_of_the_run(cut_runs, tmp_path):
    import imageio_ffmpeg

    path = animate(cut_runs[0], tmp_path / "e.mp4", fps=10, size=(320, 280))
    assert path.read_bytes()[4:8] == b"ftyp"
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert frames == 20


def test_mp4_without_any_ffmpeg_says_so_and_how_to_get_one(cut_runs, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(ScenarioError, match="imageio-ffmpeg") as info:
        animate(cut_runs[0], tmp_path / "f.mp4", size=(320, 280))
    assert info.value.field == "format"
    assert not list(tmp_path.glob("*.mp4"))


@pytest.mark.parametrize(("options", "field"), [
    ({"fps": 0}, "fps"), ({"speed": -1.0}, "speed"), ({"format": "avi"}, "format"),
    ({"start": 1.5, "end": 1.0}, "end"), ({"start": 99.0}, "start")])
def test_a_bad_option_names_itself(cut_runs, tmp_path, options, field):
    with pytest.raises(ScenarioError) as info:
        animate(cut_runs[0], tmp_path / "g.gif", **options)
    assert info.value.field == field


def test_a_folder_that_is_not_a_run_is_refused(tmp_path):
    with pytest.raises(ScenarioError, match="not a run folder"):
        animate(tmp_path, tmp_path / "h.gif")
