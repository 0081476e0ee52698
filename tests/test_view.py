"""The view page (``studies.plots.viewer``): a valid, offline, self-contained HTML page that
holds the data of every run it was given, decimated under its size ceiling, and the same page
inline in Jupyter."""

from __future__ import annotations

import html.parser
import json
import re

import numpy as np
import pandas as pd
import pytest

from studies.errors import ScenarioError
from studies.loop.result import SimulationResult
from studies.plots.recording import CUT, read_run
from studies.plots.viewer import MAX_BYTES, View, view, view_html, write_view

from .saved_runs import CUT_TIME


class _Page(html.parser.HTMLParser):
    """Collects the tags (checking that every opened element is closed) and the scripts."""

    VOID = {"meta", "input", "br", "img", "link"}

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack, self.tags, self.scripts, self.decl = [], [], [], []
        self._script = None

    def handle_decl(self, decl):
        self.decl.append(decl)

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        if tag not in self.VOID:
            self.stack.append(tag)
        if tag == "script":
            self._script = (dict(attrs), [])

    def handle_endtag(self, tag):
        assert self.stack and self.stack[-1] == tag, f"</{tag}> closes {self.stack[-1:]}"
        self.stack.pop()
        if tag == "script":
            self.scripts.append((self._script[0], "".join(self._script[1])))
            self._script = None

    def handle_data(self, data):
        if self._script is not None:
            self._script[1].append(data)


def _parse(page: str) -> tuple[_Page, dict]:
    parser = _Page()
    parser.feed(page)
    parser.close()
    assert parser.stack == [], f"unclosed elements {parser.stack}"
    data = [text for attrs, text in parser.scripts if attrs.get("id") == "squadlift-data"]
    assert len(data) == 1
    return parser, json.loads(data[0])


def test_the_page_is_valid_offline_and_holds_every_run(cut_runs, tmp_path):
    path = write_view(cut_runs, tmp_path / "view.html")
    page = path.read_text(encoding="utf-8")
    parser, data = _parse(page)
    assert parser.decl == ["DOCTYPE html"]
    ids = {attrs.get("id") for _, attrs in parser.tags}
    assert {"view-scene", "view-lower", "slider", "play", "clock"} <= ids
    assert not any("src" in attrs or "href" in attrs for _, attrs in parser.tags), \
        "the page must not load anything"
    assert any("Plotly" in text and len(text) > 1_000_000 for _, text in parser.scripts), \
        "plotly.js is inlined"
    assert len(data["runs"]) == 2
    assert data["runs"][0]["ghost"] is False and data["runs"][1]["ghost"] is True
    for run, folder in zip(data["runs"], cut_runs, strict=True):
        ts = read_run(folder).timeseries
        assert run["label"].endswith(read_run(folder).allocator)
        samples = np.array(run["sample"])
        for i in range(1, 5):
            quads = np.array(run["quads"])[:, i - 1]
            expect = ts[[f"q{i}_x", f"q{i}_y", f"q{i}_z"]].to_numpy()[samples]
            np.testing.assert_allclose(quads, expect, atol=6e-4)
            np.testing.assert_allclose(run["series_tension"][i - 1], ts[f"T{i}"], atol=6e-4)
        np.testing.assert_allclose(run["pos_err"], ts.load_pos_err, atol=6e-5)
        np.testing.assert_allclose(run["frame_t"], ts.t.to_numpy()[samples], atol=6e-4)


def test_the_page_marks_the_cut_rope_cut_from_its_time(cut_runs):
    _, data = _parse(view_html([cut_runs[0]]))
    run = data["runs"][0]
    state = np.array(run["state"])
    after = np.array(run["frame_t"]) >= CUT_TIME - 1e-9
    assert np.all(state[after, 0] == CUT) and not np.any(state[~after, 0] == CUT)
    assert run["events"] == [{"time": CUT_TIME, "agent": 0, "kind": "rope_cut",
                              "text": "rope 1 cut"}]
    assert data["states"][CUT] == "cut"


def _long_result(source) -> SimulationResult:
    """A 62.8 s, 3142-sample result made by repeating a short run's rows (the view only
    reads what is saved, so this is as good as a simulated one for the page's size)."""
    short = read_run(source)
    reps = int(np.ceil(3142 / len(short.timeseries)))
    ts = pd.concat([short.timeseries] * reps, ignore_index=True).iloc[:3142].copy()
    ts["t"] = np.arange(len(ts)) * 0.02
    return SimulationResult(short.scenario, short.allocator, ts, short.summary,
                            np.zeros((len(ts), 2, 1, 3)), short.wall_time)


def test_two_paper_length_runs_stay_under_10_mb(cut_runs):
    page = view_html([_long_result(cut_runs[0]), _long_result(cut_runs[1])],
                     labels=["a", "b"])
    assert len(page.encode()) < MAX_BYTES
    _, data = _parse(page)
    assert len(data["time"]) > 1000 and len(data["runs"][1]["t"]) > 1000


def test_a_tighter_ceiling_decimates_the_frames(cut_runs):
    ceiling = 4_960_000
    page = view_html(cut_runs, max_bytes=ceiling)
    assert len(page.encode()) < ceiling
    _, data = _parse(page)
    assert 2 <= len(data["time"]) < len(read_run(cut_runs[0]).timeseries)


def test_the_same_page_shows_inline_in_jupyter(cut_runs, tmp_path):
    result = read_run(cut_runs[0])
    shown = view(result, cut_runs[1])
    assert isinstance(shown, View)
    frame = shown._repr_html_()
    assert frame.startswith("<iframe srcdoc=\"") and "&lt;!DOCTYPE html&gt;" in frame
    assert not re.search(r'srcdoc="[^"]*"[^>]*srcdoc', frame)
    _, data = _parse(shown.save(tmp_path / "v.html").read_text(encoding="utf-8"))
    assert [r["label"] for r in data["runs"]] == [
        f"cut / {result.allocator}", f"cut / {read_run(cut_runs[1]).allocator}"]


def test_bad_input_is_refused_naming_it(cut_runs, tmp_path):
    with pytest.raises(ScenarioError, match="not a run folder"):
        view_html([tmp_path])
    with pytest.raises(ScenarioError) as info:
        view_html(cut_runs, labels=["only one"])
    assert info.value.field == "labels"
    with pytest.raises(ScenarioError):
        view_html([])
