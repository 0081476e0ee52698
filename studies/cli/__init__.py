"""The ``squadlift`` command line, one module per subcommand.

================================ ============================================================
``studies.cli.main``              the parser and the entry point (``main``)
``studies.cli.options``           shared options, the job default, exit codes, the error line
``studies.cli.console``           tables on stdout, progress bars on stderr
``studies.cli.run``               ``squadlift run``
``studies.cli.compare``           ``squadlift compare``
``studies.cli.sweep``             ``squadlift sweep``
``studies.cli.failure``           ``squadlift failure``
``studies.cli.survivability``     ``squadlift survivability``
``studies.cli.figures``           ``squadlift figures`` (and the figures of run and compare)
``studies.cli.animate``           ``squadlift animate`` (and ``--animate`` of the others)
``studies.cli.view``              ``squadlift view``
``studies.cli.allocators``        ``squadlift allocators``
================================ ============================================================
"""

from .main import build_parser, main

__all__ = ["build_parser", "main"]
