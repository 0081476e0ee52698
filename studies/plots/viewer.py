"""The interactive view of saved runs: one self-contained, offline HTML page (plotly.js
inlined), in a browser or inline in Jupyter.

    write_view(["results/failure/runs/a", "results/failure/runs/b"], "view.html")
    view(result)                      # in a notebook: a SimulationResult or a run folder

The page: the 3-D scene (load box and tie points, ropes coloured by tension, dashed when
slack, two red stubs when cut, quad-rotors with trails, the load's path and its reference),
a time slider with play/pause and a playback speed, and under it the rope tensions and the
load's position error of every run with a cursor at the current time (a click on them moves
the time there), the gust pulses shaded and the failure events as red lines. Several runs
share the scene and the time; every run after the first is ghosted (translucent, dashed).

The runs' data sit in the page as JSON (``<script id="squadlift-data"
type="application/json">``): per run its label, the frame times ``t`` and per frame the box
corners, tie points, quad-rotors, tensions and rope states (``recording.STATE_NAMES``), and
the full-rate (decimated when needed) series of the lower plots. Frames are decimated so the
page stays under ``max_bytes`` (10 MB by default).
"""

from __future__ import annotations

import dataclasses
import html
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ScenarioError
from ..files import write_text
from .recording import STATE_NAMES, Recording, RunSource
from .viewer_page import PAGE_SCRIPT, PAGE_STYLE

MAX_BYTES = 10_000_000
"""Default ceiling of a page's size (bytes)."""
MAX_FRAMES = 1500
"""Most slider positions (frames) per page."""
_PLOTLY_BYTES = 4_900_000
_FRAME_NUMBERS = 8 * 3 + 1
_RUN_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b")


def _numbers(values: np.ndarray, digits: int = 3) -> list:
    """A JSON-ready nested list, rounded, NaN and inf as null."""
    arr = np.round(np.asarray(values, dtype=float), digits)
    bad = ~np.isfinite(arr)
    if not bad.any():
        return arr.tolist()
    obj = arr.astype(object)
    obj[bad] = None
    return obj.tolist()


def _grid(recordings: Sequence[Recording], max_bytes: int) -> np.ndarray:
    """The common frame times of the slider: every sample of the finest run up to
    ``MAX_FRAMES`` and the byte budget."""
    t0 = min(float(r.t[0]) for r in recordings)
    t1 = max(float(r.t[-1]) for r in recordings)
    dt = min(float(np.median(np.diff(r.t))) for r in recordings)
    per_frame = sum(9 * (_FRAME_NUMBERS + 8 * r.n) for r in recordings)
    budget = max(int((max_bytes - _PLOTLY_BYTES) * 0.6 / max(per_frame, 1)), 50)
    frames = int(min(MAX_FRAMES, budget, np.floor((t1 - t0) / dt + 1e-9) + 1))
    return np.linspace(t0, t1, max(frames, 2))


def _series_rows(rec: Recording, max_bytes: int, runs: int) -> np.ndarray:
    """Sample rows of the lower plots: all of them, or evenly decimated to the budget."""
    budget = max(int((max_bytes - _PLOTLY_BYTES) * 0.3 / runs / (9 * (rec.n + 2))), 200)
    if rec.samples <= budget:
        return np.arange(rec.samples)
    return np.unique(np.linspace(0, rec.samples - 1, budget).astype(int))


def view_data(recordings: Sequence[Recording], max_bytes: int = MAX_BYTES) -> dict[str, Any]:
    """The page's JSON payload (module docstring) for ``recordings``.

    Returns
    -------
    dict
        ``{"time": (F,), "runs": [...], "states": STATE_NAMES}``.
    """
    grid = _grid(recordings, max_bytes)
    runs = []
    for k, rec in enumerate(recordings):
        idx = rec.index_at(grid)
        rows = _series_rows(rec, max_bytes, len(recordings))
        runs.append({
            "label": rec.label,
            "ghost": k > 0,
            "colour": _RUN_COLOURS[k % len(_RUN_COLOURS)],
            "n": rec.n,
            "error": rec.error,
            "sample": idx.tolist(),
            "frame_t": _numbers(rec.t[idx]),
            "corners": _numbers(rec.corners[idx]),
            "ties": _numbers(rec.ties[idx]),
            "quads": _numbers(rec.quads[idx]),
            "load": _numbers(rec.load[idx]),
            "tension": _numbers(rec.tension[idx]),
            "state": rec.rope_state[idx].astype(int).tolist(),
            "motor_lost": rec.motor_lost[idx].astype(int).tolist(),
            "reference": _numbers(rec.reference[rows]),
            "t": _numbers(rec.t[rows]),
            "series_tension": _numbers(rec.tension[rows].T),
            "pos_err": _numbers(rec.pos_err[rows], 4),
            "att_err": _numbers(rec.att_err[rows], 4),
            "gusts": [{"axis": g.axis, "centre": g.centre, "width": g.width}
                      for g in rec.gusts],
            "events": [{"time": e.time, "agent": e.agent, "kind": e.kind, "text": e.text}
                       for e in rec.events],
        })
    every = np.concatenate([np.concatenate([r.load, r.reference, r.quads.reshape(-1, 3)])
                            for r in recordings])
    lo, hi = np.nanmin(every, axis=0), np.nanmax(every, axis=0)
    mid, half = (lo + hi) / 2, np.maximum((hi - lo) / 2, 1.0) * 1.05
    top = [float(np.nanquantile(r.tension, 0.995)) for r in recordings]
    return {"time": _numbers(grid), "runs": runs, "states": list(STATE_NAMES),
            "range": _numbers(np.stack([mid - half, mid + half], axis=1)),
            "tension_max": max(max(top), 1e-6)}


def view_html(sources: Sequence[RunSource | Recording], labels: Sequence[str] | None = None,
              max_bytes: int = MAX_BYTES, title: str | None = None) -> str:
    """The self-contained page for ``sources`` (run folders, ``SimulationResult`` or
    ``Recording``), as text.

    Parameters
    ----------
    sources : sequence
        One or more runs; the first is drawn solid, the others ghosted.
    labels : sequence of str, optional
        Legend names (default: ``"<scenario> / <allocator>"``, the folder name when two
        runs would share one).
    max_bytes : int
        Ceiling of the page's size; frames and series are decimated to stay under it.
    title : str, optional
        The page's title.

    Raises
    ------
    ScenarioError
        No run, a folder that is not a run, or ``labels`` of the wrong length.
    """
    from plotly.offline import get_plotlyjs

    recordings = _recordings(sources, labels)
    data = view_data(recordings, max_bytes)
    payload = json.dumps(data, allow_nan=False, separators=(",", ":")).replace("</", "<\\/")
    name = title or " vs ".join(r.label for r in recordings)
    return (
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
        f"<title>{html.escape(name)}</title>\n<style>{PAGE_STYLE}</style>\n"
        f"<script>{get_plotlyjs()}</script>\n</head>\n<body>\n"
        f"<h1>{html.escape(name)}</h1>\n"
        "<div id=\"view-scene\"></div>\n"
        "<div id=\"controls\"><button id=\"play\" type=\"button\">Play</button>\n"
        "<input id=\"slider\" type=\"range\" min=\"0\" "
        f"max=\"{len(data['time']) - 1}\" value=\"0\" step=\"1\" aria-label=\"time\">\n"
        "<label>speed <select id=\"speed\"><option>1</option><option>2</option>"
        "<option selected>5</option><option>10</option></select>x</label>\n"
        "<span id=\"clock\"></span></div>\n"
        "<div id=\"view-lower\"></div>\n"
        f"<script id=\"squadlift-data\" type=\"application/json\">{payload}</script>\n"
        f"<script>{PAGE_SCRIPT}</script>\n</body>\n</html>\n")


def _recordings(sources: Sequence[RunSource | Recording],
                labels: Sequence[str] | None) -> list[Recording]:
    if isinstance(sources, str | os.PathLike | Recording) or not isinstance(sources, Sequence):
        sources = [sources]
    if not sources:
        raise ScenarioError("RUN_FOLDER", [], "give at least one run")
    if labels is not None and len(labels) != len(sources):
        raise ScenarioError("labels", list(labels), f"needs one per run ({len(sources)})")
    out = [s if isinstance(s, Recording) else Recording.read(s) for s in sources]
    names = [r.label for r in out]
    for k, src in enumerate(sources):
        label = labels[k] if labels is not None else None
        if label is None and names.count(names[k]) > 1 and isinstance(src, str | os.PathLike):
            label = f"{Path(src).name}: {names[k]}"
        if label is not None:
            out[k] = dataclasses.replace(out[k], label=label)
    return out


def write_view(sources: Sequence[RunSource | Recording], out: str | os.PathLike[str],
               labels: Sequence[str] | None = None, max_bytes: int = MAX_BYTES) -> Path:
    """Write ``view_html(sources, labels, max_bytes)`` to ``out`` atomically; returns it."""
    return write_text(out, view_html(sources, labels, max_bytes))


class View:
    """A view page that shows itself inline in Jupyter (an ``iframe`` holding the page).

    Attributes
    ----------
    html : str
        The self-contained page.
    height : int
        Pixels of the inline frame.
    """

    def __init__(self, page: str, height: int = 900):
        self.html = page
        self.height = int(height)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the page (atomically); returns the path."""
        return write_text(path, self.html)

    def _repr_html_(self) -> str:
        return (f"<iframe srcdoc=\"{html.escape(self.html, quote=True)}\" "
                f"style=\"width: 100%; height: {self.height}px; border: 0\" "
                "sandbox=\"allow-scripts\"></iframe>")


def view(*sources: RunSource | Recording, labels: Sequence[str] | None = None,
         max_bytes: int = MAX_BYTES, height: int = 900) -> View:
    """The view of one or more runs (``SimulationResult`` or run folders), inline in
    Jupyter when it is a cell's value; ``.save(path)`` writes the page.

    Raises
    ------
    ScenarioError
        As ``view_html``.
    """
    return View(view_html(list(sources), labels, max_bytes), height)
