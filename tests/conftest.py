from __future__ import annotations

import pytest

from .saved_runs import save_cut_runs


@pytest.fixture(scope="session")
def cut_runs(tmp_path_factory):
    """Two saved 2 s runs with rope 1 cut at 1 s (``tests.saved_runs``)."""
    return save_cut_runs(tmp_path_factory.mktemp("cut_runs"))
