#!/usr/bin/env python3
"""Cost of watching a run: the animation and the view page of the paper maneuver (62.8 s).

Targets: ``squadlift animate`` of a 62.8 s run at 10 fps in at most 60 s; ``view.html``
under about 10 MB (two runs here). The run is simulated once first (not timed) into a
temporary folder, or read from ``--run RUN_FOLDER``; the animation and the page then read
only the saved files. Wall and CPU (process) time are printed: the machine is shared, so the
CPU time says what the work costs and the wall time what one waited.

    python benchmarks/render_benchmark.py [--run RUN_FOLDER] [--second RUN_FOLDER]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

ANIMATE_TARGET = 60.0
VIEW_TARGET = 10_000_000


def _simulated(folder: Path, allocator: str, values: dict) -> Path:
    from studies.loop.closed_loop import simulate
    from studies.scenario import Scenario

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = simulate(Scenario.paper().with_values(values) if values else
                          Scenario.paper(), allocator)
    return Path(result.save(folder))


def _timed(call):
    wall, cpu = time.perf_counter(), time.process_time()
    out = call()
    return out, time.perf_counter() - wall, time.process_time() - cpu


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", default=None, help="a saved 62.8 s run (default: simulate)")
    parser.add_argument("--second", default=None,
                        help="a second run for the page (default: simulate rope 1 cut at 30 s)")
    args = parser.parse_args(argv)
    os.environ.setdefault("MPLBACKEND", "Agg")
    from studies.plots.animation import animate
    from studies.plots.recording import Recording
    from studies.plots.viewer import write_view

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        run = Path(args.run) if args.run else _simulated(root / "paper", "socp", {})
        second = Path(args.second) if args.second else _simulated(
            root / "cut", "sqp", {"failures": [{"agent": 0, "time": 30.0}]})
        rec = Recording.read(run)
        duration = rec.t[-1] - rec.t[0]
        print(f"run: {run.name}, {rec.samples} samples, {duration:.1f} s simulated")
        for fmt in ("gif", "mp4"):
            try:
                path, wall, cpu = _timed(lambda fmt=fmt: animate(run, root / f"a.{fmt}",
                                                                 fps=10))
            except ValueError as exc:
                print(f"animate {fmt}: {exc}")
                continue
            frames = len(rec.frame_times(10))
            print(f"animate {fmt} 10 fps: {frames} frames, {wall:.1f} s wall ({cpu:.1f} s "
                  f"CPU), {path.stat().st_size / 1e6:.1f} MB; target {ANIMATE_TARGET:.0f} s: "
                  f"wall / target = {wall / ANIMATE_TARGET:.2f}")
        path, wall, cpu = _timed(lambda: write_view([run, second], root / "view.html"))
        size = path.stat().st_size
        print(f"view.html of 2 runs: {size / 1e6:.2f} MB in {wall:.1f} s wall ({cpu:.1f} s "
              f"CPU); target {VIEW_TARGET / 1e6:.0f} MB: size / target = "
              f"{size / VIEW_TARGET:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
