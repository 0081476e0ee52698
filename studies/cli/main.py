"""The ``squadlift`` command line: run, compare, sweep, failure, survivability, figures,
animate, view, allocators.

    squadlift run [SCENARIO.toml] [--allocator SPEC] [--set KEY=VALUE ...] [--out DIR]
    squadlift compare [SCENARIO.toml] [--allocators SPEC ...] [--set ...] [--out DIR]
    squadlift sweep SPEC.toml [--out DIR] [--dask local|ADDRESS] [--jobs N] [--force]
    squadlift failure SPEC.toml [--out DIR] [--dask local|ADDRESS] [--jobs N] [--force]
    squadlift survivability [SCENARIO.toml] [--out DIR] ...
    squadlift figures RESULT_DIR
    squadlift animate RUN_FOLDER [--fps N] [--speed X] [--start S] [--end S] [--format gif|mp4]
    squadlift view RUN_FOLDER [RUN_FOLDER ...] [--out FILE]
    squadlift allocators

Without a scenario file the paper's Section 7 scenario is used; ``--set`` values are TOML
literals (``--set wind.amplitude=[1,1,1]``), or plain text when they are not one
(``--set rope.model=elastic``). Bad input (ScenarioError, AllocationError, unreadable files)
exits 2 with one line ``squadlift: error: <message>``; Ctrl-C exits 130. Progress bars go to
stderr (only for work longer than a second; ``--quiet`` hides them), tables to stdout.

Each subcommand is one module of this package with ``register(subparsers)`` (``COMMANDS``);
what they share is in ``studies.cli.options``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from allocation import AllocationError

from ..batch.manifest import package_version
from ..errors import ScenarioError
from .options import EXIT_CODES, FORMATTER, fail

COMMANDS = ("run", "compare", "sweep", "figures", "animate", "view", "allocators", "failure",
            "survivability")
"""The subcommand modules of ``studies.cli``, in the order ``--help`` lists them."""


def build_parser() -> argparse.ArgumentParser:
    """The ``squadlift`` parser with every subcommand of ``COMMANDS`` registered."""
    parser = argparse.ArgumentParser(
        prog="squadlift", formatter_class=FORMATTER, epilog=EXIT_CODES,
        description="Carry one rigid load with a squadron of quad-rotors on ropes: compare "
        "rope-force allocators in the paper's closed loop, run scenarios and sweeps.")
    parser.add_argument("--version", action="version", version=f"squadlift {package_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"{__package__}.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``squadlift ARGV``; return the exit code (see ``studies.cli.options.EXIT_CODES``)."""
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
        return fail(str(exc))
    except BrokenPipeError:  # stdout closed early (| head): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    except OSError as exc:
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        return fail(f"{where}{exc.strerror or exc}")
    except KeyboardInterrupt:
        print("squadlift: interrupted (finished runs are kept; run the same command again "
              "to resume a sweep)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
