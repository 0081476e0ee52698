"""Rope models (NOTES section 6): the tension-only elastic rope and the ideal rope.

Forces are compared to 1e-9 relative (they involve one square root and one division).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dynamics import ElasticRope, IdealRope, ModelError

REST, K, C = 20.0, 500.0, 30.0
coord = st.floats(-30.0, 30.0)
vectors = st.tuples(coord, coord, coord).map(np.array)
speed = st.floats(-10.0, 10.0)
velocities = st.tuples(speed, speed, speed).map(np.array)
directions = vectors.filter(lambda v: np.linalg.norm(v) > 1e-3).map(
    lambda v: v / np.linalg.norm(v))


def _args(tie, tie_vel, quad, quad_vel):
    return tuple(np.atleast_2d(np.asarray(a, dtype=float)) for a in (tie, tie_vel, quad,
                                                                       quad_vel))


@given(vectors, directions, st.floats(0.0, REST * (1 - 1e-9)), velocities, velocities)
def test_slack_rope_transmits_nothing(tie, direction, distance, tie_vel, quad_vel):
    """Closer than the rest length (by more than rounding of tie + distance * direction):
    zero force whatever the velocities (even stretching)."""
    rope = ElasticRope(REST, K, C)
    args = _args(tie, tie_vel, tie + distance * direction, quad_vel)
    assert rope.tension(*args)[0] == 0.0
    np.testing.assert_array_equal(rope.force_on_load(*args), np.zeros((1, 3)))


def test_slack_rope_stretching_fast_still_transmits_nothing():
    """Slack by 0.1 m but lengthening at 5 m/s: k s + c s_dot = -50 + 150 > 0, yet T = 0."""
    rope = ElasticRope(REST, K, C)
    tie, quad = np.zeros((1, 3)), np.array([[0.0, 0.0, REST - 0.1]])
    args = (tie, np.zeros((1, 3)), quad, np.array([[0.0, 0.0, 5.0]]))
    assert K * -0.1 + C * 5.0 > 0.0
    assert rope.tension(*args)[0] == 0.0
    np.testing.assert_array_equal(rope.force_on_load(*args), np.zeros((1, 3)))


@given(vectors, directions, st.floats(1e-3, 10.0), velocities)
def test_taut_rope_at_rest_is_hooke_along_the_line(tie, direction, stretch, common_velocity):
    """Same velocity at both ends: F = k * stretch * (unit vector tie -> quad)."""
    rope = ElasticRope(REST, K, C)
    quad = tie + (REST + stretch) * direction
    args = _args(tie, common_velocity, quad, common_velocity)
    force = rope.force_on_load(*args)[0]
    np.testing.assert_allclose(force, K * stretch * direction, rtol=1e-9, atol=1e-9)
    assert rope.tension(*args)[0] == pytest.approx(K * stretch, rel=1e-9)


@given(vectors, vectors, velocities, velocities, st.floats(0.0, 1e3))
def test_rope_never_pushes(tie, quad, tie_vel, quad_vel, damping):
    """Tension >= 0 and the force on the load points toward the quad (or vanishes)."""
    rope = ElasticRope(REST, K, damping)
    args = _args(tie, tie_vel, quad, quad_vel)
    tension = rope.tension(*args)[0]
    force = rope.force_on_load(*args)[0]
    assert tension >= 0.0
    assert force @ (quad - tie) >= -1e-9 * (1 + np.abs(force).max())
    assert np.linalg.norm(force) == pytest.approx(tension, rel=1e-9, abs=1e-12)


@given(vectors, directions, st.floats(1e-2, 5.0), st.floats(0.0, 3.0), velocities)
def test_damping_adds_along_the_line_when_stretching(tie, direction, stretch, rate, sideways):
    """Stretch rate s_dot > 0 adds c * s_dot; velocity across the line adds nothing."""
    rope = ElasticRope(REST, K, C)
    across = sideways - (sideways @ direction) * direction
    quad = tie + (REST + stretch) * direction
    args = _args(tie, np.zeros(3), quad, rate * direction + across)
    # a sideways velocity changes the line's length only to second order: nothing at first
    assert rope.tension(*args)[0] == pytest.approx(K * stretch + C * rate, rel=1e-9)
    np.testing.assert_allclose(rope.force_on_load(*args)[0],
                               (K * stretch + C * rate) * direction, rtol=1e-9, atol=1e-9)


def test_shortening_fast_goes_to_zero_not_to_compression():
    rope = ElasticRope(REST, K, C)
    tie, quad = np.zeros((1, 3)), np.array([[0.0, 0.0, REST + 0.1]])
    slow = rope.tension(tie, np.zeros((1, 3)), quad, np.array([[0.0, 0.0, -1.0]]))
    fast = rope.tension(tie, np.zeros((1, 3)), quad, np.array([[0.0, 0.0, -10.0]]))
    assert slow[0] == pytest.approx(K * 0.1 - C * 1.0)
    assert fast[0] == 0.0


@given(st.lists(st.floats(0.0, 1e4), min_size=1, max_size=6), directions)
def test_length_for_tension_inverts_tension(tensions, direction):
    tensions = np.array(tensions)
    n = tensions.size
    stiffness = np.linspace(200.0, 800.0, n)
    rope = ElasticRope(REST, stiffness, C)
    lengths = rope.length_for_tension(tensions)
    tie = np.zeros((n, 3))
    quad = lengths[:, None] * direction
    np.testing.assert_allclose(rope.tension(tie, tie, quad, tie), tensions,
                               rtol=1e-9, atol=1e-9)


def test_length_for_tension_of_zero_is_the_rest_length():
    rope = ElasticRope([18.0, 20.0, 22.0], 500.0)
    np.testing.assert_array_equal(rope.length_for_tension(np.zeros(3)), [18.0, 20.0, 22.0])


def test_per_rope_parameters():
    rope = ElasticRope([19.0, 21.0], [100.0, 400.0], [0.0, 10.0])
    tie = np.zeros((2, 3))
    quad = np.array([[0.0, 0.0, 20.0], [0.0, 0.0, 22.0]])  # first slack, second 1 m taut
    np.testing.assert_allclose(rope.tension(tie, tie, quad, tie), [100.0 * 1.0, 400.0 * 1.0])
    assert rope.n == 2 and ElasticRope(REST, K).n is None


def test_potential_energy_gradient_is_the_rope_force():
    """dV/d(quad position) = force on the load (= minus the force on the quad)."""
    rope = ElasticRope(REST, K)
    tie = np.array([[0.5, -0.2, 0.1]])
    quad = np.array([[3.0, 4.0, 20.5]])
    force = rope.force_on_load(tie, np.zeros((1, 3)), quad, np.zeros((1, 3)))[0]
    h = 1e-6
    grad = np.array([(rope.potential_energy(tie, quad + h * e)[0]
                      - rope.potential_energy(tie, quad - h * e)[0]) / (2 * h)
                     for e in np.eye(3)])
    np.testing.assert_allclose(grad, force, rtol=1e-6)
    assert rope.potential_energy(tie, tie + [[0.0, 0.0, 5.0]])[0] == 0.0


def test_ideal_rope_transmits_the_allocated_forces_unless_cut():
    rope = IdealRope()
    forces = np.array([[1.0, 2.0, 3.0], [-1.0, 0.0, 5.0]])
    np.testing.assert_array_equal(rope.force_on_load(forces), forces)
    cut = rope.force_on_load(forces, np.array([True, False]))
    np.testing.assert_array_equal(cut, [[1.0, 2.0, 3.0], [0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(rope.length_for_tension([0.0, 50.0]), [20.0, 20.0])
    np.testing.assert_array_equal(IdealRope([15.0, 25.0]).length_for_tension([1.0, 2.0]),
                                  [15.0, 25.0])


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: ElasticRope(0.0, K), "rope.rest_length"),
        (lambda: ElasticRope(REST, -1.0), "rope.stiffness"),
        (lambda: ElasticRope(REST, K, -0.1), "rope.damping"),
        (lambda: ElasticRope(np.nan, K), "rope.rest_length"),
        (lambda: ElasticRope(np.ones((2, 2)), K), "rope.rest_length"),
        (lambda: ElasticRope(True, K), "rope.rest_length"),
        (lambda: ElasticRope([20.0, 20.0], [K, K, K]), "rope"),
        (lambda: IdealRope(-1.0), "rope.length"),
        (lambda: ElasticRope(REST, [K, K]).length_for_tension([1.0, 2.0, 3.0]),
         "rope.stiffness"),
        (lambda: ElasticRope(REST, K).length_for_tension([1.0, -2.0]), "tension"),
        (lambda: ElasticRope(REST, K).tension(np.zeros((2, 3)), np.zeros((2, 3)),
                                              np.zeros((3, 3)), np.zeros((2, 3))),
         "quad_position"),
        (lambda: ElasticRope(REST, K).force_on_load(np.zeros((2, 2)), np.zeros((2, 3)),
                                                    np.zeros((2, 3)), np.zeros((2, 3))),
         "tie_position"),
        (lambda: IdealRope().force_on_load(np.zeros((2, 3)), [1, 0]), "rope_intact"),
    ],
)
def test_bad_parameters_raise_naming_the_field(make, field):
    with pytest.raises(ModelError) as info:
        make()
    assert info.value.field == field
