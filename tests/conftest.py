from __future__ import annotations

import pytest
from hypothesis import settings

from .saved_runs import save_cut_runs

settings.register_profile("squadlift", deadline=None)
settings.load_profile("squadlift")
"""No per-example deadline: the first call of a compiled kernel in a process loads it from
numba's disk cache (a few hundred ms), and speed is the benchmarks' business, not a test's."""


@pytest.fixture(scope="session")
def cut_runs(tmp_path_factory):
    """Two saved 2 s runs with rope 1 cut at 1 s (``tests.saved_runs``)."""
    return save_cut_runs(tmp_path_factory.mktemp("cut_runs"))
