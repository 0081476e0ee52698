"""The ``squadlift`` command line: run, compare, sweep, failure, survivability, figures,
allocators.

    squadlift run [SCENARIO.toml] [--allocator SPEC] [--set KEY=VALUE ...] [--out DIR]
    squadlift compare [SCENARIO.toml] [--allocators SPEC ...] [--set ...] [--out DIR]
    squadlift sweep SPEC.toml [--out DIR] [--dask local|ADDRESS] [--jobs N] [--force]
    squadlift failure SPEC.toml [--out DIR] [--dask local|ADDRESS] [--jobs N] [--force]
    squadlift survivability [SCENARIO.toml] [--out DIR] ...
    squadlift figures RESULT_DIR
    squadlift allocators

Without a scenario file the paper's Section 7 scenario is used; ``--set`` values are TOML
literals (``--set wind.amplitude=[1,1,1]``), or plain text when they are not one
(``--set rope.model=elastic``). Bad input (ScenarioError, AllocationError, unreadable files)
exits 2 with one line ``squadlift: error: <message>``; Ctrl-C exits 130. Progress bars go to
stderr (only for work longer than a second; ``--quiet`` hides them), tables to stdout.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from allocation import AllocationError

from .assignments import parse_assignments
from .errors import ScenarioError
from .failure_cli import add_failure_commands
from .manifest import package_version

EXAMPLE_SPECS: Mapping[str, tuple[str, ...]] = {
    "sqp": ("sqp", "sqp:tolerance=1e-6,max_iterations=100"),
    "socp": ("socp:cone=inscribed,backend=clarabel", "socp:cone=linearized,passes=2",
             "socp:backend=cvxpy"),
    "qp": ("qp:backend=osqp", "qp:backend=daqp", "qp:backend=daqp,faces=16,cap=tent",
           "qp:backend=qpsolvers.proxqp"),
    "pinv": ("pinv",),
}
"""Example allocator specs that ``squadlift allocators`` prints (each one constructs)."""

EXIT_CODES = """exit codes: 0 done; 1 the run diverged (run) or some sweep runs raised (sweep);
2 bad input (scenario, spec, allocator, file); 130 interrupted (Ctrl-C)."""

DEFAULT_JOBS = 2


# -- arguments -----------------------------------------------------------------------------
def load_scenario(path: str | None, assignments: Sequence[str] | None = None):
    """The scenario file at ``path`` (the paper's when ``None``) with ``--set`` applied."""
    from .scenario import Scenario

    scenario = Scenario.paper() if path is None else Scenario.from_toml(Path(path))
    values = parse_assignments(assignments)
    return scenario.with_values(values) if values else scenario


def build_parser() -> argparse.ArgumentParser:
    formatter = argparse.RawDescriptionHelpFormatter
    parser = argparse.ArgumentParser(
        prog="squadlift", formatter_class=formatter, epilog=EXIT_CODES,
        description="Carry one rigid load with a squadron of quad-rotors on ropes: compare "
        "rope-force allocators in the paper's closed loop, run scenarios and sweeps.")
    parser.add_argument("--version", action="version", version=f"squadlift {package_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    quiet = argparse.ArgumentParser(add_help=False)
    quiet.add_argument("-q", "--quiet", action="store_true",
                       help="no progress bars (they go to stderr, for work over a second)")
    scenario = argparse.ArgumentParser(add_help=False)
    scenario.add_argument("scenario", nargs="?", metavar="SCENARIO.toml",
                          help="a scenario file (missing keys keep the paper's values); "
                               "default: the paper's Section 7 scenario")
    scenario.add_argument("--set", action="append", metavar="KEY=VALUE", default=[],
                          help="override a dotted scenario field, value as a TOML literal "
                               "(repeatable): --set rope.model=elastic "
                               "--set wind.amplitude=[1,1,1]")

    run = sub.add_parser(
        "run", parents=[scenario, quiet], formatter_class=formatter, epilog=EXIT_CODES,
        help="simulate one scenario with one allocator",
        description="Simulate one scenario in closed loop with one allocator; write the run "
        "folder (timeseries.csv, adaptive_weights.csv, summary.json, scenario.toml), "
        "figures/ and manifest.json, and print the summary metrics.")
    run.add_argument("--allocator", default="socp", metavar="SPEC",
                     help="allocator spec, e.g. qp:backend=daqp (default: socp; see "
                          "`squadlift allocators`)")
    run.add_argument("--out", default="results/run", metavar="DIR",
                     help="output folder (default: results/run)")
    run.add_argument("--describe", action="store_true",
                     help="print the scenario's fields (field, value, why) and exit")
    run.set_defaults(handler=cmd_run)

    cmp = sub.add_parser(
        "compare", parents=[scenario, quiet], formatter_class=formatter, epilog=EXIT_CODES,
        help="every chosen allocator on one scenario, side by side",
        description="Run several allocators in the same closed loop on one scenario; print "
        "the comparison table; write comparison.csv (columns: studies.compare.COLUMNS), "
        "runs/<k>-<allocator>/, figures/ and manifest.json. With no arguments: the paper "
        "scenario and every default allocator (the README's main job).")
    cmp.add_argument("--allocators", nargs="+", metavar="SPEC", default=None,
                     help="allocator specs (default: studies.compare.DEFAULT_ALLOCATORS)")
    cmp.add_argument("--out", default="results/compare", metavar="DIR",
                     help="output folder (default: results/compare)")
    cmp.set_defaults(handler=cmd_compare)

    swp = sub.add_parser(
        "sweep", parents=[quiet], formatter_class=formatter, epilog=EXIT_CODES,
        help="many runs from a sweep spec, resumable, in parallel",
        description="Run the sweep of SPEC.toml (see studies.sweep_spec and "
        "examples/gust_sweep.toml): manifest.json, summary.csv (one row per run), "
        "runs/<run_id>/ and figures/. Running it again computes only the runs not yet "
        "complete; Ctrl-C or kill -9 keeps every finished run.")
    swp.add_argument("spec", metavar="SPEC.toml", help="the sweep spec file")
    swp.add_argument("--out", default=None, metavar="DIR",
                     help="output folder (default: results/sweeps/<spec name>)")
    swp.add_argument("--dask", default=None, metavar="local|ADDRESS",
                     help="run on dask.distributed: `local` starts a LocalCluster of --jobs "
                          "single-threaded worker processes; an address (tcp://host:8786) "
                          "connects to a running scheduler whose workers share DIR")
    swp.add_argument("--jobs", type=int, default=None, metavar="N",
                     help=f"worker processes (default {DEFAULT_JOBS}; 1 = serially in this "
                          "process; ignored with a scheduler address)")
    swp.add_argument("--force", action="store_true",
                     help="recompute every run, complete or not")
    swp.set_defaults(handler=cmd_sweep)

    fig = sub.add_parser(
        "figures", formatter_class=formatter, epilog=EXIT_CODES,
        help="redraw the figures of a saved run, compare or sweep folder",
        description="Redraw figures/ from the saved tables of a run folder, a compare folder "
        "or a sweep folder, without simulating again.")
    fig.add_argument("result_dir", metavar="RESULT_DIR", help="a folder written by squadlift")
    fig.set_defaults(handler=cmd_figures)

    alc = sub.add_parser(
        "allocators", formatter_class=formatter, epilog=EXIT_CODES,
        help="list the allocators and example specs",
        description="List the available allocators, their default labels and example specs "
        "(NAME:option=value,...).")
    alc.set_defaults(handler=cmd_allocators)

    add_failure_commands(sub)
    return parser


# -- commands ------------------------------------------------------------------------------
def cmd_run(args: argparse.Namespace) -> int:
    from allocation import make_allocator

    from .console import SampleProgress, describe_table, summary_table
    from .errors import DivergenceError
    from .manifest import build_manifest, write_manifest
    from .simulate import simulate

    scenario = load_scenario(args.scenario, args.set)
    if args.describe:
        print(describe_table(scenario.describe()))
        return 0
    allocator = make_allocator(args.allocator)
    out = Path(args.out)
    bar = SampleProgress(f"{scenario.name} / {allocator.label}", not args.quiet)
    try:
        result = simulate(scenario, allocator, progress=bar)
    except DivergenceError as exc:
        result = exc.partial
    finally:
        bar.close()
    result.to_csv(out)
    _run_figures(out / "figures", result.timeseries, result.weights, result.scenario,
                 f"{scenario.name} / {result.allocator}")
    write_manifest(out, build_manifest(
        "run", argv=_argv(args), scenario=scenario.to_dict(), allocator=args.allocator,
        allocator_label=result.allocator, error=result.error))
    print(f"{scenario.name} with {result.allocator}")
    print(summary_table(result.summary))
    print(f"wrote {out}")
    if result.error is not None:
        print(f"squadlift: diverged: {result.error}", file=sys.stderr)
        return 1
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from allocation import make_allocator

    from .compare import DEFAULT_ALLOCATORS, compare
    from .console import CompareProgress, compare_table
    from .manifest import build_manifest, write_manifest

    scenario = load_scenario(args.scenario, args.set)
    specs = list(args.allocators or DEFAULT_ALLOCATORS)
    for spec in specs:  # every spec is checked before the first simulation
        make_allocator(spec)
    out = Path(args.out)
    bar = CompareProgress(len(specs), not args.quiet)
    try:
        comparison = compare(scenario, specs, progress=bar)
    finally:
        bar.close()
    comparison.write(out)
    _compare_figures(out, {label: (r.timeseries, r.weights, r.scenario)
                           for label, r in comparison.results.items()})
    write_manifest(out, build_manifest(
        "compare", argv=_argv(args), scenario=scenario.to_dict(), allocators=specs,
        labels=list(comparison.results)))
    print(f"{scenario.name}: {len(specs)} allocators, "
          f"{scenario.simulation.duration:g} s simulated")
    print(compare_table(comparison.table))
    print(f"wrote {out}")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from .console import table
    from .sweep import run_sweep
    from .sweep_spec import SweepSpec

    spec = SweepSpec.from_toml(Path(args.spec))
    out = Path(args.out) if args.out else Path("results") / "sweeps" / spec.name
    jobs = DEFAULT_JOBS if args.jobs is None else args.jobs
    result = run_sweep(spec, out, dask=args.dask, jobs=jobs, force=args.force,
                       progress=not args.quiet)
    summary = result.summary
    print(f"{spec.name}: {len(summary)} runs ({result.computed} computed, {result.skipped} "
          f"already complete, {result.failed} of those computed not ok)")
    rows = []
    for label, group in summary.groupby("allocator", sort=False):
        ok = group[group.status == "ok"]
        rows.append([label, int((group.status == "ok").sum()),
                     int((group.status == "diverged").sum()),
                     int((group.status == "error").sum()),
                     float(ok.load_pos_rms.mean()) if len(ok) else float("nan"),
                     float(ok.solve_time_median.median() * 1e3) if len(ok) else float("nan")])
    print(table(rows, ["allocator", "ok", "diverged", "error", "mean pos rms m",
                       "solve med ms"]))
    for _, row in summary[summary.status == "error"].head(5).iterrows():
        print(f"  error in {row.run_id} ({row.allocator}): {row.error}")
    print(f"wrote {out}")
    return 1 if (summary.status == "error").any() else 0


def cmd_figures(args: argparse.Namespace) -> int:
    folder = Path(args.result_dir)
    if not folder.is_dir():
        raise ScenarioError("RESULT_DIR", str(folder), "is not a folder")
    if (folder / "comparison.csv").is_file():
        paths = _compare_folder_figures(folder)
        kind = "compare"
    elif (folder / "failure.csv").is_file():
        from .failure import load_failure_table
        from .failure_figures import write_failure_figures

        paths = write_failure_figures(folder / "figures", load_failure_table(folder),
                                      folder / "runs")
        kind = "failure"
    elif (folder / "summary.csv").is_file() and (folder / "runs").is_dir():
        from .sweep import sweep_folder_figures

        paths = sweep_folder_figures(folder)
        kind = "sweep"
    elif (folder / "timeseries.csv").is_file():
        from .result import SimulationResult

        result = SimulationResult.load(folder)
        paths = _run_figures(folder / "figures", result.timeseries, result.weights,
                             result.scenario, f"{result.scenario.get('name', '')} / "
                                              f"{result.allocator}")
        kind = "run"
    else:
        raise ScenarioError("RESULT_DIR", str(folder), "is not a run, compare or sweep folder "
                            "(no timeseries.csv, comparison.csv or summary.csv)")
    print(f"{kind} folder {folder}: wrote {len(paths)} figures in {folder / 'figures'}")
    return 0


def cmd_allocators(args: argparse.Namespace) -> int:
    import importlib

    from allocation import available_allocators, make_allocator
    from allocation.base import REGISTRY

    from .compare import DEFAULT_ALLOCATORS

    for name in available_allocators():
        module = importlib.import_module(REGISTRY[name].split(":")[0])
        doc = (module.__doc__ or "").strip().splitlines()
        line = doc[0].replace("``", "") if doc else ""
        print(f"{name}  (default: {make_allocator(name).label})")
        if line:
            print(f"    {line}")
        for spec in EXAMPLE_SPECS.get(name, ()):
            print(f"    --allocator {spec}")
    print("compare's default set: " + " ".join(DEFAULT_ALLOCATORS))
    return 0


# -- figures -------------------------------------------------------------------------------
def _run_figures(folder: Path, timeseries, weights, scenario: dict[str, Any], title: str):
    import numpy as np

    from .figures import write_run_figures
    from .scenario import Scenario

    if len(timeseries) < 2:
        return []
    s = Scenario.from_dict(scenario, "")
    gusts = tuple(s.wind.centre) if s.wind.enabled else ()
    return write_run_figures(folder, timeseries, weights, gusts, title,
                             np.array(s.load.tie_points, dtype=float))


def _compare_figures(out: Path, runs: dict[str, tuple]) -> list[Path]:
    """``figures/compare_*.png`` and ``figures/<k>-<allocator>/`` per run."""
    from .compare import run_folder_name
    from .figures import write_comparison_figures
    from .scenario import Scenario

    if not runs:
        return []
    first = Scenario.from_dict(next(iter(runs.values()))[2], "")
    gusts = tuple(first.wind.centre) if first.wind.enabled else ()
    paths = write_comparison_figures(out / "figures", {k: v[0] for k, v in runs.items()
                                                       if len(v[0])}, gusts)
    for k, (label, (ts, weights, scenario)) in enumerate(runs.items()):
        paths += _run_figures(out / "figures" / run_folder_name(k, label), ts, weights,
                              scenario, f"{first.name} / {label}")
    return paths


def _compare_folder_figures(folder: Path) -> list[Path]:
    import pandas as pd

    from .compare import run_folder_name
    from .result import SimulationResult

    table = pd.read_csv(folder / "comparison.csv")
    runs = {}
    for k, label in enumerate(table.allocator.astype(str)):
        run = folder / "runs" / run_folder_name(k, label)
        if (run / "timeseries.csv").is_file():
            result = SimulationResult.load(run)
            runs[label] = (result.timeseries, result.weights, result.scenario)
    if not runs:
        raise ScenarioError("RESULT_DIR", str(folder), "holds comparison.csv but no runs/")
    return _compare_figures(folder, runs)


# -- entry point ---------------------------------------------------------------------------
def _argv(args: argparse.Namespace) -> list[str]:
    return ["squadlift", *getattr(args, "argv", [])]


def _fail(message: str) -> int:
    print(f"squadlift: error: {' '.join(str(message).split())}", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    args.argv = argv
    try:
        return args.handler(args)
    except (ScenarioError, AllocationError) as exc:
        return _fail(str(exc))
    except BrokenPipeError:  # stdout closed early (| head): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    except OSError as exc:
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        return _fail(f"{where}{exc.strerror or exc}")
    except KeyboardInterrupt:
        print("squadlift: interrupted (finished runs are kept; run the same command again "
              "to resume a sweep)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
