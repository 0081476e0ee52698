"""Rate-aware allocation in sqp, socp and qp: the change and turn bounds hold (also in a
degraded answer), the penalty pulls the answer towards the previous one, the first sample is
untouched, and bad settings raise the allocation error naming the option."""

from __future__ import annotations

import numpy as np
import pytest

from allocation import AllocationError, AllocationStatus, make_allocator
from tests.strategies import LOAD_WEIGHT, paper_problem

SPECS = ["sqp", "socp:cone=inscribed", "socp:cone=linearized", "qp:backend=osqp",
         "qp:backend=daqp"]
BEFORE = dict(max_force=40.0, tie_break=0.01)
# a new wrench: sideways force and a moment, after the first sample
AFTER = dict(force=(6.0, -3.0, LOAD_WEIGHT + 4.0), torque=(1.0, -0.8, 0.3),
             eta=(0.04, -0.02, 0.1), max_force=40.0, tie_break=0.01)


def _with(spec: str, **options) -> str:
    extra = ",".join(f"{k}={v}" for k, v in options.items())
    return spec + ("," if ":" in spec else ":") + extra


def _pair(spec: str, priority: str = "exact", **options):
    allocator = make_allocator(_with(spec, **options))
    first = allocator.solve(paper_problem(**BEFORE))
    second = allocator.solve(paper_problem(**AFTER, priority=priority))
    return first, second


def _angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cos = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.arccos(np.clip(cos, -1.0, 1.0))


@pytest.mark.parametrize("spec", SPECS)
def test_the_change_bound_holds_and_a_degraded_answer_keeps_it(spec):
    free = make_allocator(spec)
    free.solve(paper_problem(**BEFORE))
    wide = free.solve(paper_problem(**AFTER))
    first = make_allocator(spec).solve(paper_problem(**BEFORE))
    needed = float(np.linalg.norm(wide.forces - first.forces, axis=1).max())
    bound = 0.3 * needed  # too small for the new wrench in one sample
    before, after = _pair(spec, priority="force-first", max_change=bound)
    assert after.status is AllocationStatus.DEGRADED, after.message
    step = np.linalg.norm(after.forces - before.forces, axis=1)
    assert step.max() <= bound * (1 + 1e-5) + 1e-5
    assert np.linalg.norm(after.residual) > 0.0
    # without priority the same program is infeasible
    _, exact = _pair(spec, max_change=bound)
    assert not exact.usable
    # a roomy bound leaves the answer as it is
    _, roomy = _pair(spec, max_change=10 * needed)
    assert roomy.found
    np.testing.assert_allclose(roomy.forces, wide.forces, atol=1e-3)


@pytest.mark.parametrize("spec", SPECS)
def test_the_turn_bound_holds_for_each_taut_rope(spec):
    free = make_allocator(spec)
    before = free.solve(paper_problem(**BEFORE))
    wide = free.solve(paper_problem(**AFTER))
    turned = float(_angles(wide.forces, before.forces).max())
    assert turned > 0.02
    limit = 0.5 * turned
    before, after = _pair(spec, priority="force-first", max_turn=limit)
    assert after.usable, after.message
    taut = np.linalg.norm(after.forces, axis=1) > 1e-3  # a slack rope has no direction
    assert _angles(after.forces, before.forces)[taut].max() <= limit + 1e-4


@pytest.mark.parametrize("spec", SPECS)
def test_the_rate_penalty_pulls_the_answer_towards_the_previous_one(spec):
    free = make_allocator(spec)
    before = free.solve(paper_problem(**BEFORE))
    wide = free.solve(paper_problem(**AFTER))
    _, soft = _pair(spec, rate_weight=1.0)
    assert soft.found and soft.violations.equality < 1e-4
    assert np.sum((soft.forces - before.forces) ** 2) < 0.99 * np.sum(
        (wide.forces - before.forces) ** 2)


@pytest.mark.parametrize("spec", SPECS)
def test_the_first_sample_has_no_previous_answer_and_is_untouched(spec):
    plain = make_allocator(spec).solve(paper_problem(**AFTER))
    limited = make_allocator(_with(spec, max_change=0.1, max_turn=0.01, rate_weight=2.0))
    answer = limited.solve(paper_problem(**AFTER))
    np.testing.assert_array_equal(answer.forces, plain.forces)
    assert "max_change=0.1" in limited.label and "rate_weight=2.0" in limited.label
    assert "max_change" not in make_allocator(spec).label


@pytest.mark.parametrize("name", ["sqp", "socp", "qp"])
@pytest.mark.parametrize("option, value", [("rate_weight", -1.0), ("rate_weight", "a"),
                                           ("max_change", 0.0), ("max_change", np.inf),
                                           ("max_turn", 1.6), ("max_turn", True)])
def test_bad_rate_settings_raise_the_allocation_error_naming_the_option(name, option, value):
    with pytest.raises(AllocationError, match=option) as info:
        make_allocator(name, **{option: value})
    assert info.value.field == option
