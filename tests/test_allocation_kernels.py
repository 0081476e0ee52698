"""The allocators' compiled kernels are the one implementation: with ``NUMBA_DISABLE_JIT=1``
they run as plain Python and every allocator gives the compiled answers."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

from allocation import AllocationProblem, make_allocator
from allocation.qp_kernels import cone_rows

SPECS = ("sqp", "socp:cone=inscribed,backend=clarabel", "socp:cone=linearized,backend=clarabel",
         "qp:backend=osqp", "qp:backend=daqp", "qp:backend=daqp,cap=tent", "pinv")

_UNCOMPILED = """
import json, sys, warnings
warnings.simplefilter("ignore")
import numpy as np
from allocation.qp_kernels import cone_rows
from tests.test_allocation_kernels import answers
print(json.dumps({"compiled": hasattr(cone_rows, "signatures"), "answers": answers()}))
"""


def problems() -> list[AllocationProblem]:
    """A short sequence of paper-like problems: a wobbling attitude, a bound on two ropes,
    and one rope out of service in the middle."""
    tie = np.array([[2.0, 1.0, 0.0], [-2.0, 1.0, 0.0], [-2.0, -1.0, 0.0], [2.0, -1.0, 0.0]])
    out = []
    for k in range(12):
        roll, pitch, yaw = 0.05 * np.sin(0.7 * k), 0.04 * np.cos(0.5 * k), 0.1 * k
        cr, sr, cp, sp, cy, sy = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                                  np.cos(yaw), np.sin(yaw))
        rot = np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                        [-sp, cp * sr, cp * cr]])
        active = np.array([True, True, k not in (5, 6), True])
        out.append(AllocationProblem(tie, rot, [0.5 * np.sin(k), 0.3, 30.0 + k],
                                     [0.2, -0.1 * k, 0.05], 4.0, 3.5,
                                     max_force=[np.inf, 20.0, np.inf, 20.0], active=active))
    return out


def answers() -> dict[str, list]:
    """Each allocator's forces along ``problems()``, warm-started sample to sample."""
    result = {}
    for spec in SPECS:
        allocator = make_allocator(spec)
        result[spec] = [allocator.solve(p).forces.tolist() for p in problems()]
    return result


def test_with_numba_disabled_every_allocator_gives_the_compiled_answers():
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", _UNCOMPILED], env=env, capture_output=True,
                         text=True, check=True)
    uncompiled = json.loads(out.stdout)
    assert uncompiled["compiled"] is False and hasattr(cone_rows, "signatures")
    compiled = answers()
    for spec in SPECS:
        np.testing.assert_allclose(np.array(uncompiled["answers"][spec]),
                                   np.array(compiled[spec]), rtol=1e-9, atol=1e-9,
                                   err_msg=spec)
