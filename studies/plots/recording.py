"""What the animation and the view draw, read from a SAVED run (never simulated again).

``read_run(source)`` is the one place a saved run is read (through
``SimulationResult.load``, so a change of the files' format touches only that method);
``Recording.from_result`` turns the time series and the scenario into scene geometry in the
world frame:

- the load's centre ``load`` ``(k, 3)``, its box ``corners`` ``(k, 8, 3)`` (the bounding box
  of the tie points, ``R(eta) p + xi``) and its tie points ``ties`` ``(k, n, 3)``;
- the load's reference ``reference`` ``(k, 3)``, the quad-rotors ``quads`` ``(k, n, 3)``;
- each rope's applied tension ``tension`` ``(k, n)`` (N, the ``T{i}`` columns) and its state
  ``rope_state`` ``(k, n)``: ``TAUT``, ``SLACK`` (tension below ``slack_below``) or ``CUT``
  (a ``rope_cut`` failure event at or before that sample); ``motor_lost`` ``(k, n)``;
- the load's position and attitude errors, the gust pulses and the failure events.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ScenarioError
from ..loop.result import SimulationResult
from ..loop.run_files import has_timeseries

TAUT, SLACK, CUT = 0, 1, 2
"""Rope states in ``Recording.rope_state``."""
STATE_NAMES = ("taut", "slack", "cut")
SLACK_TENSION = 0.05
"""N: a rope pulling with less is drawn slack."""

RunSource = SimulationResult | str | os.PathLike[str]


def read_run(source: RunSource) -> SimulationResult:
    """A ``SimulationResult`` as given, or read from its saved run folder.

    Raises
    ------
    ScenarioError
        When ``source`` is not a run folder (no ``timeseries.parquet`` nor
        ``timeseries.csv``) or the run holds fewer than two samples.
    """
    if isinstance(source, SimulationResult):
        result = source
    else:
        folder = Path(source)
        if not has_timeseries(folder):
            raise ScenarioError("RUN_FOLDER", str(folder),
                                "is not a run folder (no timeseries.parquet or .csv)")
        result = SimulationResult.load(folder)
    if len(result.timeseries) < 2:
        raise ScenarioError("RUN_FOLDER", str(source),
                            f"holds {len(result.timeseries)} sample(s); at least 2 are needed")
    return result


@dataclasses.dataclass(frozen=True)
class Gust:
    """One gust pulse: ``axis`` (``x``, ``y``, ``z``), ``centre`` and ``width`` (s)."""

    axis: str
    centre: float
    width: float


@dataclasses.dataclass(frozen=True)
class Event:
    """A failure event: ``time`` (s), ``agent`` (from 0), ``kind`` and a ``text`` label."""

    time: float
    agent: int
    kind: str
    text: str


@dataclasses.dataclass(frozen=True, eq=False)
class Recording:
    """Scene geometry of one saved run, ``k`` samples and ``n`` ropes (module docstring)."""

    label: str
    t: np.ndarray
    load: np.ndarray
    corners: np.ndarray
    ties: np.ndarray
    reference: np.ndarray
    quads: np.ndarray
    tension: np.ndarray
    allocated: np.ndarray
    rope_state: np.ndarray
    motor_lost: np.ndarray
    pos_err: np.ndarray
    att_err: np.ndarray
    gusts: tuple[Gust, ...] = ()
    events: tuple[Event, ...] = ()
    error: str | None = None

    @property
    def n(self) -> int:
        """Number of ropes (and quad-rotors)."""
        return int(self.quads.shape[1])

    @property
    def samples(self) -> int:
        return int(self.t.shape[0])

    @classmethod
    def from_result(cls, result: SimulationResult, label: str | None = None,
                    slack_below: float = SLACK_TENSION) -> Recording:
        """The scene of ``result`` (its ``timeseries`` and ``scenario`` only).

        Parameters
        ----------
        result : SimulationResult
            A run, fresh or read by ``read_run``.
        label : str, optional
            Its name in legends (default: ``"<scenario> / <allocator>"``).
        slack_below : float
            N; a rope pulling with less is ``SLACK``.
        """
        from dynamics.rotations import rotation

        ts = result.timeseries
        n = sum(1 for c in ts.columns if c.startswith("T") and c[1:].isdigit())
        tie_body, gusts, failures = _scene_settings(result.scenario, n)
        t = ts.t.to_numpy(dtype=float)
        load = ts[["load_x", "load_y", "load_z"]].to_numpy(dtype=float)
        eta = ts[["load_phi", "load_theta", "load_psi"]].to_numpy(dtype=float)
        rot = rotation(eta)
        ties = load[:, None, :] + np.einsum("kij,nj->kni", rot, tie_body)
        corners = load[:, None, :] + np.einsum("kij,nj->kni", rot, _box(tie_body))
        quads = np.stack([ts[[f"q{i}_x", f"q{i}_y", f"q{i}_z"]].to_numpy(dtype=float)
                          for i in range(1, n + 1)], axis=1)
        tension = np.column_stack([ts[f"T{i}"].to_numpy(dtype=float) for i in range(1, n + 1)])
        allocated = np.column_stack([ts[f"F{i}"].to_numpy(dtype=float)
                                     for i in range(1, n + 1)])
        state = np.where(tension < slack_below, SLACK, TAUT).astype(np.int8)
        motor = np.zeros((len(t), n), dtype=bool)
        events = []
        for agent, time, kind in failures:
            after = t >= time - 1e-9
            if kind == "rope_cut":
                state[after, agent] = CUT
                text = f"rope {agent + 1} cut"
            else:
                motor[after, agent] = True
                text = f"quad {agent + 1} motors lost"
            events.append(Event(time, agent, kind, text))
        name = result.scenario.get("name", "")
        return cls(
            label=label or (f"{name} / {result.allocator}" if name else result.allocator),
            t=t, load=load, corners=corners, ties=ties,
            reference=ts[["ref_x", "ref_y", "ref_z"]].to_numpy(dtype=float),
            quads=quads, tension=tension, allocated=allocated, rope_state=state,
            motor_lost=motor, pos_err=ts.load_pos_err.to_numpy(dtype=float),
            att_err=ts.load_att_err.to_numpy(dtype=float), gusts=gusts,
            events=tuple(sorted(events, key=lambda e: e.time)), error=result.error)

    @classmethod
    def read(cls, source: RunSource, label: str | None = None) -> Recording:
        """``from_result(read_run(source))``."""
        return cls.from_result(read_run(source), label)

    def index_at(self, times: np.ndarray | Sequence[float] | float) -> np.ndarray:
        """The sample shown at each time: the last one at or before it, ``(m,)`` ints."""
        idx = np.searchsorted(self.t, np.atleast_1d(np.asarray(times, dtype=float)) + 1e-9,
                              side="right") - 1
        return np.clip(idx, 0, self.samples - 1)

    def frame_times(self, fps: float, speed: float = 1.0, start: float | None = None,
                    end: float | None = None) -> np.ndarray:
        """Simulated times of the frames of an animation at ``fps`` frames per second of
        video and ``speed`` simulated seconds per second of video, from ``start`` to ``end``
        (s; default: the whole run), ``(frames,)``.

        Raises
        ------
        ScenarioError
            When ``fps`` or ``speed`` is not positive or the interval is empty.
        """
        if not fps > 0:
            raise ScenarioError("fps", fps, "must be > 0")
        if not speed > 0:
            raise ScenarioError("speed", speed, "must be > 0")
        t0 = float(self.t[0]) if start is None else float(start)
        t1 = float(self.t[-1]) if end is None else min(float(end), float(self.t[-1]))
        if t0 < self.t[0] - 1e-9 or t0 > self.t[-1]:
            raise ScenarioError("start", start, f"is outside the run ({self.t[0]:g} .. "
                                                f"{self.t[-1]:g} s)")
        if t1 <= t0:
            raise ScenarioError("end", end, f"must be after start ({t0:g} s)")
        step = speed / fps
        return t0 + step * np.arange(int(np.floor((t1 - t0) / step + 1e-9)) + 1)

    def events_at(self, time: float) -> list[str]:
        """Labels of what is happening at ``time``: gusts within one width of their centre
        and failure events already past."""
        out = [f"gust {g.axis}" for g in self.gusts if abs(time - g.centre) <= g.width]
        out += [e.text for e in self.events if time >= e.time - 1e-9]
        return out


def _box(tie_body: np.ndarray) -> np.ndarray:
    """The 8 corners ``(8, 3)`` of the tie points' bounding box, at least 0.2 m thick and
    symmetric about the centre of mass in z; order: bottom face then top face."""
    lo, hi = tie_body.min(axis=0), tie_body.max(axis=0)
    half = max(abs(float(lo[2])), abs(float(hi[2])), 0.1)
    lo = np.array([lo[0], lo[1], -half])
    hi = np.array([max(hi[0], lo[0] + 0.2), max(hi[1], lo[1] + 0.2), half])
    x, y, z = (lo[0], hi[0]), (lo[1], hi[1]), (lo[2], hi[2])
    return np.array([[x[i], y[j], z[k]] for k in (0, 1)
                     for i, j in ((0, 0), (1, 0), (1, 1), (0, 1))], dtype=float)


BOX_EDGES = ((0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4),
             (0, 4), (1, 5), (2, 6), (3, 7))
"""Corner pairs of the box's 12 edges (corners as ``_box`` orders them)."""


def _scene_settings(scenario: dict[str, Any], n: int):
    """Tie points ``(n, 3)`` (body frame), gust pulses and failure events
    ``(agent, time, kind)`` from a saved scenario dict; sections that no longer read fall
    back to the defaults (the time series alone still draws)."""
    from ..scenario import FailureEvent, LoadSection, WindSection

    try:
        tie = LoadSection.from_dict(scenario.get("load", {})).tie_point_array()
    except ScenarioError:
        tie = LoadSection().tie_point_array()
    if tie.shape[0] != n:
        tie = np.zeros((n, 3))
    try:
        wind = WindSection.from_dict(scenario.get("wind", {}))
    except ScenarioError:
        wind = WindSection(enabled=False)
    gusts = tuple(Gust(axis, float(c), float(w)) for axis, c, w, a in
                  zip("xyz", wind.centre, wind.width, wind.amplitude, strict=True)
                  if wind.enabled and a != 0)
    failures = []
    for raw in scenario.get("failures", []) or []:
        try:
            event = FailureEvent.from_dict(raw)
        except ScenarioError:
            continue
        if event.agent < n:
            failures.append((event.agent, float(event.time), event.kind))
    return tie, gusts, failures


CUT_STUB = 0.2
"""Fraction of a cut rope drawn at each end (tie point and quad-rotor), the middle left out."""


def rope_points(tie: np.ndarray, quad: np.ndarray, state: int) -> np.ndarray:
    """The polyline of one rope, ``(2, 3)``, or for a ``CUT`` rope two stubs split by a NaN
    row, ``(5, 3)``: tie -> 20 % of the way, gap, 80 % -> quad-rotor."""
    if state != CUT:
        return np.vstack([tie, quad])
    d = quad - tie
    gap = np.full(3, np.nan)
    return np.vstack([tie, tie + CUT_STUB * d, gap, quad - CUT_STUB * d, quad])


def box_edges(corners: np.ndarray) -> np.ndarray:
    """The box's 12 edges as one NaN-separated polyline ``(36, 3)`` from ``(8, 3)`` corners."""
    gap = np.full(3, np.nan)
    return np.vstack([np.vstack([corners[a], corners[b], gap]) for a, b in BOX_EDGES])
