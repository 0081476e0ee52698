"""What every ``squadlift`` subcommand shares: the option groups, the job default, the exit
codes, how a scenario is read from the command line, and the one-line error.

Each subcommand module (``studies.cli.run``, ``compare``, ``sweep``, ``failure``,
``survivability``, ``figures``, ``allocators``) has ``register(subparsers)``, which adds its
parser with the parents below and sets ``handler``; ``studies.cli.main`` runs the handler and
turns a ``ScenarioError`` or ``AllocationError`` into exit 2 with one line
``squadlift: error: <message>``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from ..scenario.assignments import parse_assignments

DEFAULT_JOBS = 2
"""Worker processes of ``sweep``, ``failure`` and ``survivability`` without ``--jobs``."""

EXIT_CODES = """exit codes: 0 done; 1 the run diverged (run) or some runs raised (sweep, failure);
2 bad input (scenario, spec, grid, allocator, file); 130 interrupted (Ctrl-C; finished runs
are kept)."""

FORMATTER = argparse.RawDescriptionHelpFormatter


def quiet_options() -> argparse.ArgumentParser:
    """``-q/--quiet``."""
    parent = argparse.ArgumentParser(add_help=False)
    parent.add_argument("-q", "--quiet", action="store_true",
                        help="no progress bars (they go to stderr, for work over a second)")
    return parent


def scenario_options() -> argparse.ArgumentParser:
    """The optional ``SCENARIO.toml`` and the repeatable ``--set KEY=VALUE``."""
    parent = argparse.ArgumentParser(add_help=False)
    parent.add_argument("scenario", nargs="?", metavar="SCENARIO.toml",
                        help="a scenario file (missing keys keep the paper's values); "
                             "default: the paper's Section 7 scenario")
    parent.add_argument("--set", action="append", metavar="KEY=VALUE", default=[],
                        help="override a dotted scenario field, value as a TOML literal "
                             "(repeatable): --set rope.model=elastic "
                             "--set wind.amplitude=[1,1,1]")
    return parent


def parallel_options() -> argparse.ArgumentParser:
    """``--dask local|ADDRESS`` and ``--jobs N``."""
    parent = argparse.ArgumentParser(add_help=False)
    parent.add_argument("--dask", default=None, metavar="local|ADDRESS",
                        help="run on dask.distributed: `local` starts a LocalCluster of --jobs "
                             "single-threaded worker processes; an address (tcp://host:8786) "
                             "connects to a running scheduler (its workers must reach --out: "
                             "the same disk, or an object store URL)")
    parent.add_argument("--jobs", type=int, default=None, metavar="N",
                        help=f"worker processes (default {DEFAULT_JOBS}; 1 = serially in this "
                             "process; ignored with a scheduler address)")
    return parent


def batch_options() -> argparse.ArgumentParser:
    """``--force`` and ``--max-runs N`` of the resumable batches (sweep, failure)."""
    parent = argparse.ArgumentParser(add_help=False)
    parent.add_argument("--force", action="store_true",
                        help="recompute every run, complete or not")
    parent.add_argument("--max-runs", type=int, default=None, metavar="N",
                        help="allow up to N runs (default: refuse more than "
                             "studies.batch.runner.MAX_RUNS)")
    return parent


def timeseries_options() -> argparse.ArgumentParser:
    """``--timeseries parquet|csv``: the format of each run's time series and weights."""
    parent = argparse.ArgumentParser(add_help=False)
    parent.add_argument("--timeseries", choices=("parquet", "csv"), default="parquet",
                        help="format of each run's timeseries and adaptive_weights tables "
                             "(default: parquet; csv writes the same columns as CSV)")
    return parent


def output_folder(text: str, option: str = "--out"):
    """``--out`` of a batch: a local ``Path``, or the text itself for an fsspec URL
    (``s3://bucket/study``, ``memory://study``)."""
    from ..location import is_url

    return text if is_url(text) else Path(text)


def jobs(args: argparse.Namespace) -> int:
    """``--jobs``, or ``DEFAULT_JOBS`` when it was not given."""
    return DEFAULT_JOBS if args.jobs is None else args.jobs


def load_scenario(path: str | None, assignments: Sequence[str] | None = None):
    """The scenario file at ``path`` (the paper's when ``None``) with ``--set`` applied."""
    from ..scenario.model import Scenario

    scenario = Scenario.paper() if path is None else Scenario.from_toml(Path(path))
    values = parse_assignments(assignments)
    return scenario.with_values(values) if values else scenario


def writable_folder(path: str | Path, option: str = "--out") -> Path:
    """``path`` as a folder this process can write into, created when missing; checked
    before any simulation so that a bad ``--out`` costs nothing.

    Raises
    ------
    ScenarioError
        naming ``option`` and the path, when the folder cannot be created or written.
    """
    import tempfile

    from ..errors import ScenarioError

    folder = Path(path)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise ScenarioError(option, str(folder), f"is not a writable folder: "
                            f"{exc.strerror or exc}") from exc
    return folder


def command_line(args: argparse.Namespace) -> list[str]:
    """The command line as the manifest records it (``["squadlift", ...]``)."""
    return ["squadlift", *getattr(args, "argv", [])]


def fail(message: str) -> int:
    """Print ``squadlift: error: <message>`` on one line to stderr; return exit code 2."""
    print(f"squadlift: error: {' '.join(str(message).split())}", file=sys.stderr)
    return 2
