"""``squadlift.compiled.callee``: a kernel compiled for compiled callers still answers Python."""

import numpy as np
from numba import njit

from squadlift.compiled import callee


@callee
def _scaled_sum(values, scale):
    total = 0.0
    for v in values:
        total += v
    return scale * total


@njit
def _caller(values):
    return _scaled_sum(values, 2.0) + 1.0


def test_a_callee_answers_compiled_callers_and_python_alike():
    values = np.array([0.5, 1.25, -3.0])
    assert _caller(values) == 2.0 * values.sum() + 1.0
    assert _scaled_sum(values, 2.0) == 2.0 * values.sum()
    assert _caller(values) == _scaled_sum(values, 2.0) + 1.0
