"""Where the survivability map looks: its grid (``SurvivabilityGrid``), the allocation
problems it makes of a scenario (``map_points``: the helix, acceleration and attitude maps of
``studies.failure.survivability_map``) and the failure sets (``default_failure_sets``,
``check_failure_sets``, ``agents_label``), also those of the failure study."""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..batch.spec_base import check_keys, read_spec
from ..errors import ScenarioError
from ..scenario.model import Scenario


def _linspace(low: float, high: float, count: int) -> tuple[float, ...]:
    return tuple(float(v) for v in np.linspace(low, high, count))


@dataclasses.dataclass(frozen=True)
class SurvivabilityGrid:
    """Where the map looks; every tuple may be empty (that map is skipped).

    ``helix_samples`` instants over one helix turn (0: no helix map); ``horizontal`` and
    ``vertical`` acceleration components (m/s^2) for each of ``headings`` (degrees in the
    body frame); ``rolls`` x ``pitches`` (degrees) at hover. ``from_dict`` also accepts
    ``{low, high, count}`` tables for the axes.
    """

    helix_samples: int = 64
    horizontal: tuple[float, ...] = _linspace(-1.0, 1.0, 21)
    vertical: tuple[float, ...] = _linspace(-4.0, 4.0, 17)
    headings: tuple[float, ...] = (0.0, 90.0)
    rolls: tuple[float, ...] = _linspace(-30.0, 30.0, 25)
    pitches: tuple[float, ...] = _linspace(-30.0, 30.0, 25)

    def __post_init__(self) -> None:
        n = self.helix_samples
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
            raise ScenarioError("grid.helix_samples", n, "must be an integer >= 0")
        object.__setattr__(self, "helix_samples", int(n))
        for name in ("horizontal", "vertical", "headings", "rolls", "pitches"):
            values = getattr(self, name)
            if isinstance(values, str) or not isinstance(values, Sequence | np.ndarray):
                raise ScenarioError(f"grid.{name}", values, "must be a list of numbers")
            out = []
            for i, v in enumerate(values):
                if isinstance(v, bool) or not isinstance(v, int | float | np.number) \
                        or not math.isfinite(float(v)):
                    raise ScenarioError(f"grid.{name}[{i}]", v, "must be a finite number")
                out.append(float(v))
            if len(set(out)) != len(out):
                raise ScenarioError(f"grid.{name}", out, "repeats a value")
            if name in ("rolls", "pitches") and any(abs(v) >= 90.0 for v in out):
                raise ScenarioError(f"grid.{name}", out, "angles must lie in (-90, 90) degrees")
            object.__setattr__(self, name, tuple(out))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "grid") -> SurvivabilityGrid:
        """From a TOML table: the field names above; an axis is a list or ``{low, high,
        count}``. Unknown keys raise ``ScenarioError`` naming ``grid.<key>``."""
        if not isinstance(data, Mapping):
            raise ScenarioError(where, data, "must be a table")
        check_keys(where, data, [f.name for f in dataclasses.fields(cls)])
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            if key != "helix_samples" and isinstance(value, Mapping):
                value = _range(f"{where}.{key}", value)
            kwargs[key] = value
        try:
            return cls(**kwargs)
        except ScenarioError as exc:
            field = exc.field.replace("grid.", f"{where}.", 1)
            raise ScenarioError(field, exc.value, exc.reason) from exc

    @classmethod
    def from_toml(cls, source: str | os.PathLike[str], label: str = "--grid"
                  ) -> SurvivabilityGrid:
        """From a TOML file (or text): its keys at the top level or in ``[grid]``; errors
        name ``label`` for the file and ``grid.<key>`` for its values."""
        if isinstance(source, os.PathLike) or "\n" not in source:
            source = Path(source)  # a file name, whatever its ending
        data, _, _ = read_spec(source, "grid", label)
        if set(data) == {"grid"}:
            data = data["grid"]
        return cls.from_dict(data)

    def to_dict(self) -> dict[str, Any]:
        return {f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v)
                for f in dataclasses.fields(self)}

    @property
    def size(self) -> int:
        """Points per failure set and allocator."""
        return (self.helix_samples + len(self.horizontal) * len(self.vertical)
                * len(self.headings) + len(self.rolls) * len(self.pitches))


def _range(where: str, table: Mapping[str, Any]) -> tuple[float, ...]:
    unknown = sorted(set(table) - {"low", "high", "count"})
    if unknown:
        raise ScenarioError(f"{where}.{unknown[0]}", table[unknown[0]],
                            "unknown key; a range is {low, high, count}")
    for key in ("low", "high", "count"):
        if key not in table:
            raise ScenarioError(f"{where}.{key}", table, "is missing")
    count = table["count"]
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ScenarioError(f"{where}.count", count, "must be an integer >= 1")
    low, high = table["low"], table["high"]
    for key, v in (("low", low), ("high", high)):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ScenarioError(f"{where}.{key}", v, "must be a finite number")
    if high < low:
        raise ScenarioError(f"{where}.high", high, f"must be >= low ({low})")
    return _linspace(low, high, count) if count > 1 else (float(low),)


@dataclasses.dataclass(frozen=True)
class MapPoint:
    """One allocation problem of a map: its coordinates, load attitude ``(3,)`` (rad) and the
    world-frame ``force`` and ``torque`` ``(3,)`` asked of the ropes."""

    map: str
    index: int
    coords: tuple[tuple[str, float], ...]
    attitude: tuple[float, float, float]
    force: tuple[float, float, float]
    torque: tuple[float, float, float]


def map_points(scenario: Scenario, grid: SurvivabilityGrid) -> list[MapPoint]:
    """Every point of the three maps, in order (helix, acceleration per heading, attitude)."""
    from ..loop.closed_loop import ClosedLoop

    loop = ClosedLoop.build(scenario)
    mass = float(loop.load_controller.model.mass)
    gravity = float(loop.load_controller.model.gravity)
    points: list[MapPoint] = []

    def add(name: str, coords: dict[str, float], attitude, force, torque) -> None:
        index = sum(p.map == name for p in points)
        points.append(MapPoint(name, index, tuple(coords.items()),
                               tuple(float(v) for v in attitude),
                               tuple(float(v) for v in force), tuple(float(v) for v in torque)))

    period = loop.trajectory.period
    if not math.isfinite(period):
        period = scenario.simulation.duration
    for k in range(grid.helix_samples):
        t = k * period / grid.helix_samples
        ref = loop.trajectory(t)
        cmd = loop.load_controller.wrench(ref.position, ref.attitude, ref.velocity, ref.rate,
                                          ref)
        add("helix", {"t": t}, ref.attitude, cmd.force, cmd.torque)
    for heading in grid.headings:
        h = math.radians(heading)
        for a_v in grid.vertical:
            for a_h in grid.horizontal:
                force = mass * np.array([a_h * math.cos(h), a_h * math.sin(h), gravity + a_v])
                add("acceleration", {"heading_deg": heading, "a_h": a_h, "a_v": a_v},
                    (0.0, 0.0, 0.0), force, (0.0, 0.0, 0.0))
    for pitch in grid.pitches:
        for roll in grid.rolls:
            add("attitude", {"roll_deg": roll, "pitch_deg": pitch},
                (math.radians(roll), math.radians(pitch), 0.0), (0.0, 0.0, mass * gravity),
                (0.0, 0.0, 0.0))
    return points


def default_failure_sets(n: int) -> tuple[tuple[int, ...], ...]:
    """``()`` (intact), every single agent, and every pair when ``n > 4``."""
    sets: list[tuple[int, ...]] = [(), *((i,) for i in range(n))]
    if n > 4:
        sets.extend(itertools.combinations(range(n), 2))
    return tuple(sets)


def agents_label(agents: Iterable[int], offset: int = 0) -> str:
    """``(0, 2)`` -> ``"0+2"`` (``offset=1``: ``"1+3"``, the rope numbers); ``()`` -> ``"none"``."""
    agents = tuple(agents)
    return "+".join(str(a + offset) for a in agents) if agents else "none"


def check_failure_sets(sets: Any, n: int, where: str = "failures") -> tuple[tuple[int, ...], ...]:
    """Each entry an agent index or a list of them (0..n-1, distinct); ``ScenarioError``
    naming ``failures[i]`` otherwise."""
    if isinstance(sets, str) or not isinstance(sets, Sequence) or not sets:
        raise ScenarioError(where, sets, "must be a non-empty list of agents or agent lists")
    out: list[tuple[int, ...]] = []
    for i, entry in enumerate(sets):
        group = list(entry) if isinstance(entry, list | tuple) else [entry]
        for a in group:
            if isinstance(a, bool) or not isinstance(a, int | np.integer) or not 0 <= a < n:
                raise ScenarioError(f"{where}[{i}]", entry,
                                    f"agents must be integers in 0..{n - 1} (there are {n})")
        if len(set(group)) != len(group):
            raise ScenarioError(f"{where}[{i}]", entry, "names an agent twice")
        key = tuple(sorted(int(a) for a in group))
        if key in out:
            raise ScenarioError(f"{where}[{i}]", entry, "repeats a failure set")
        out.append(key)
    return tuple(out)



__all__ = ["MapPoint", "SurvivabilityGrid", "agents_label", "check_failure_sets",
           "default_failure_sets", "map_points"]
