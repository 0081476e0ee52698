#!/usr/bin/env python3
"""Benchmark sweeps on dask.distributed LocalClusters, and ``squadlift compare``.

1. A 16-run sweep of short scenarios (``--duration`` s of the paper's helix with the gusts
   moved early; 4 gust amplitudes x 2 seeds x 2 allocators) on a LocalCluster of 1 and of 2
   single-threaded worker processes. Each cluster is started and its workers warmed up
   (the packages imported, one tiny simulation per allocator) BEFORE the clock starts; the
   clock covers ``run_sweep`` itself (submission, runs, files, summary.csv; no figures).
   Prints both wall times and the speed-up (target >= 1.7x on 2 free cores).
2. The wall time of ``squadlift compare`` (paper scenario, every default allocator,
   figures included), as a subprocess.

The load average is printed before and after: on a shared machine the speed-up is only as
good as the cores that were free.

``--against CHECKOUT`` compares with another checkout of the project (an earlier commit in a
git worktree, with its own ``.venv``): the sweep timing of that checkout's own copy of this
script, run by its own interpreter, alternates with this one's, ``--repeat`` rounds, and the
ratios (other / this) are printed per round and for the best times, so that both are
measured on the same machine at the same time.

    python benchmarks/sweep_benchmark.py [--duration 6] [--repeat 1] [--skip-compare]
    python benchmarks/sweep_benchmark.py --against ../base --repeat 3 --skip-compare
"""

from __future__ import annotations

import argparse
import logging
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from studies.batch.spec import SweepSpec
from studies.batch.sweep import run_sweep
from studies.scenario import Scenario

ALLOCATORS = ("socp", "qp:backend=daqp")


def benchmark_spec(duration: float) -> SweepSpec:
    """16 runs: 4 gust amplitudes x 2 seeds x 2 allocators, gusts at t = 1, 2, 3 s."""
    return SweepSpec(
        base=Scenario.paper(), allocators=ALLOCATORS, seeds=(0, 1), name="benchmark",
        overrides={"simulation.duration": duration, "wind.centre": [1.0, 2.0, 3.0],
                   "wind.width": [0.5, 0.5, 0.5]},
        grid={"wind.amplitude": [[a, a, a] for a in (0.5, 1.0, 2.0, 3.0)]})


def warm_up() -> str:
    """On a worker: import everything a run needs and fly each allocator for 0.1 s."""
    import studies.batch.worker  # noqa: F401
    from studies.loop.closed_loop import simulate
    from studies.scenario import Scenario

    tiny = Scenario.paper().with_values({"simulation.duration": 0.1})
    for spec in ALLOCATORS:
        simulate(tiny, spec)
    return "warm"


def time_sweep(workers: int, spec: SweepSpec, folder: Path) -> float:
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        client.wait_for_workers(workers)
        client.run(warm_up)
        start = time.perf_counter()
        result = run_sweep(spec, folder, dask=client, progress=False, figures=False,
                           force=True)
        wall = time.perf_counter() - start
    if result.computed != 16 or result.failed:
        raise SystemExit(f"benchmark sweep: {result.computed} computed, {result.failed} "
                         "failed (expected 16 and 0)")
    return wall


def time_compare(folder: Path) -> float:
    exe = Path(sys.executable).with_name("squadlift")
    cmd = [str(exe) if exe.exists() else sys.executable, *([] if exe.exists() else
           ["-m", "studies.cli"]), "compare", "--quiet", "--out", str(folder)]
    start = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL,
                   env=dict(os.environ, MPLBACKEND="Agg"))
    return time.perf_counter() - start


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def time_checkout(checkout: Path, duration: float) -> dict[int, float]:
    """The sweep's wall times ``{workers: s}`` measured by ``checkout``'s own copy of this
    script, run by its own ``.venv`` interpreter (or this one's when it has none)."""
    python = checkout / ".venv" / "bin" / "python"
    cmd = [str(python if python.exists() else sys.executable),
           str(checkout / "benchmarks" / "sweep_benchmark.py"), "--skip-compare",
           "--duration", f"{duration:g}"]
    done = subprocess.run(cmd, cwd=checkout, capture_output=True, text=True, check=True,
                          env=dict(os.environ, MPLBACKEND="Agg", PYTHONWARNINGS="ignore"))
    walls = {int(m.group(1)): float(m.group(2)) for m in
             re.finditer(r"^\s*(\d) workers?\s*:\s*([\d.]+) s", done.stdout, re.M)}
    if set(walls) != {1, 2}:
        raise SystemExit(f"{checkout}: no sweep timings in its output:\n{done.stdout}")
    return walls


def compare_with(checkout: Path, spec: SweepSpec, duration: float, repeat: int,
                 tmp: Path) -> None:
    """Alternate ``checkout``'s sweep timings with this checkout's; print the ratios."""
    theirs: dict[int, list[float]] = {1: [], 2: []}
    ours: dict[int, list[float]] = {1: [], 2: []}
    print(f"against {checkout}: {repeat} rounds, that checkout first in each")
    for k in range(repeat):
        for workers, wall in time_checkout(checkout, duration).items():
            theirs[workers].append(wall)
        for workers in (1, 2):
            ours[workers].append(time_sweep(workers, spec, tmp / f"a{workers}-{k}"))
        print(f"  round {k + 1}: " + "; ".join(
            f"{w} worker{'s' if w > 1 else ''} {theirs[w][-1]:.2f} s -> {ours[w][-1]:.2f} s "
            f"({theirs[w][-1] / ours[w][-1]:.2f}x)" for w in (1, 2)) + f"; load {load()}")
    for workers in (1, 2):
        best_theirs, best_ours = min(theirs[workers]), min(ours[workers])
        print(f"  best of {repeat}, {workers} worker{'s' if workers > 1 else ' '}: "
              f"{best_theirs:.2f} s -> {best_ours:.2f} s: {best_theirs / best_ours:.2f}x "
              "faster (target >= 5x)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=6.0,
                        help="simulated seconds per sweep run (default 6)")
    parser.add_argument("--repeat", type=int, default=1,
                        help="time each cluster size this many times, report the best")
    parser.add_argument("--skip-compare", action="store_true",
                        help="do not time squadlift compare")
    parser.add_argument("--against", type=Path, default=None, metavar="CHECKOUT",
                        help="also time the sweep in another checkout (its own script and "
                             ".venv), alternating with this one, and print the ratios")
    args = parser.parse_args(argv)
    spec = benchmark_spec(args.duration)
    print(f"load average (1, 5, 15 min) before: {load()}; cpus: {os.cpu_count()}")
    print(f"sweep: {len(spec.runs())} runs of {args.duration:g} s "
          f"({', '.join(ALLOCATORS)}), LocalCluster, workers warmed up")
    tmp = Path(tempfile.mkdtemp(prefix="squadlift-bench-"))
    try:
        if args.against is not None:
            compare_with(args.against.resolve(), spec, args.duration, args.repeat, tmp)
        else:
            walls: dict[int, float] = {}
            for workers in (1, 2):
                times = [time_sweep(workers, spec, tmp / f"w{workers}-{k}")
                         for k in range(args.repeat)]
                walls[workers] = min(times)
                shown = ", ".join(f"{t:.2f}" for t in times)
                print(f"  {workers} worker{'s' if workers > 1 else ' '}: "
                      f"{walls[workers]:7.2f} s"
                      + (f"  (runs: {shown})" if args.repeat > 1 else ""))
            print(f"  speed-up 2 vs 1 workers: {walls[1] / walls[2]:.2f}x (target >= 1.7x)")
        if not args.skip_compare:
            wall = time_compare(tmp / "compare")
            print(f"squadlift compare (paper scenario, 62.8 s, every default allocator, "
                  f"figures): {wall:.1f} s")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"load average (1, 5, 15 min) after: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
