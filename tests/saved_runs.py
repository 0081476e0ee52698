"""Short saved runs for the animation and view tests: the paper maneuver cut to 2 s of
flight, rope 1 cut at 1 s, with two allocators."""

from __future__ import annotations

from pathlib import Path

from studies.loop.closed_loop import simulate
from studies.scenario import Scenario

CUT_TIME = 1.0
DURATION = 2.0
ALLOCATORS = ("qp:backend=daqp", "pinv")


def cut_scenario() -> Scenario:
    return Scenario.paper().with_values({
        "name": "cut", "simulation.duration": DURATION,
        "failures": [{"agent": 0, "time": CUT_TIME, "kind": "rope_cut"}]})


def save_cut_runs(folder: Path) -> list[Path]:
    """Simulate the cut scenario with each of ``ALLOCATORS`` and save the runs under
    ``folder``; returns the run folders."""
    scenario = cut_scenario()
    out = []
    for k, spec in enumerate(ALLOCATORS):
        result = simulate(scenario, spec)
        out.append(Path(result.save(folder / f"{k}-{spec.split(':')[0]}")))
    return out
