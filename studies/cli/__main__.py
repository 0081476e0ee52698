"""``python -m studies.cli ARGS`` is ``squadlift ARGS``."""

import sys

from .main import main

sys.exit(main())
