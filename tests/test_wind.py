"""Wind models (paper (49) with the sign of NOTES 6)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dynamics import GaussianGust, ModelError, NoWind, SteadyWind, SumOfWinds, Wind

CENTRES = (25.0, 35.0, 40.0)


def test_paper_gust_peaks_at_2_newtons_at_its_centres():
    gust = GaussianGust.paper()
    for axis, centre in enumerate(CENTRES):
        assert gust.force(centre)[axis] == pytest.approx(2.0, abs=1e-12)
        times = np.linspace(centre - 5.0, centre + 5.0, 1001)  # 0.01 s grid through the peak
        values = np.array([gust.force(t)[axis] for t in times])
        assert times[np.argmax(values)] == pytest.approx(centre, abs=1e-9)


def test_paper_gust_is_negligible_ten_seconds_from_each_centre():
    """< 1e-9 N at t_c +- 10 s (2 exp(-25) ~ 3e-11 N), on every axis separately."""
    gust = GaussianGust.paper()
    for axis, centre in enumerate(CENTRES):
        for t in (centre - 10.0, centre + 10.0):
            assert abs(gust.force(t)[axis]) < 1e-9


def test_gust_decays_instead_of_growing():
    """The printed (49) lacks the minus sign; the corrected pulse never exceeds rho."""
    gust = GaussianGust.paper()
    for t in np.linspace(0.0, 70.0, 141):
        force = gust.force(t)
        assert np.all(force <= 2.0 + 1e-12) and np.all(force >= 0.0)


@given(st.floats(-5.0, 5.0), st.floats(-50.0, 50.0), st.floats(0.1, 10.0))
def test_gust_width_is_the_one_over_e_half_width(amplitude, centre, width):
    gust = GaussianGust([amplitude, 0.0, 0.0], [centre, 0.0, 0.0], [width, 1.0, 1.0])
    for t in (centre - width, centre + width):
        assert gust.force(t)[0] == pytest.approx(amplitude / np.e, rel=1e-9, abs=1e-15)


def test_steady_no_and_sum_of_winds():
    steady = SteadyWind([1.0, -2.0, 0.5])
    gust = GaussianGust.paper()
    total = SumOfWinds(steady, gust, NoWind())
    for t in (0.0, 25.0, 36.0):
        np.testing.assert_allclose(total.force(t), steady.force(t) + gust.force(t), atol=1e-15)
    np.testing.assert_array_equal(NoWind().force(3.0), np.zeros(3))
    np.testing.assert_array_equal(SumOfWinds().force(3.0), np.zeros(3))
    nested = SumOfWinds(total, steady)
    np.testing.assert_allclose(nested.force(25.0), total.force(25.0) + steady.force(25.0))


def test_every_model_is_a_wind():
    for model in (NoWind(), SteadyWind(np.zeros(3)), GaussianGust.paper(), SumOfWinds()):
        assert isinstance(model, Wind)
        assert model.force(1.0).shape == (3,)


def test_steady_wind_returns_a_fresh_array():
    steady = SteadyWind([1.0, 2.0, 3.0])
    steady.force(0.0)[0] = 99.0
    assert steady.force(0.0)[0] == 1.0


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: GaussianGust([2.0, 2.0, 2.0], CENTRES, [2.0, 0.0, 2.0]), "gust.width"),
        (lambda: GaussianGust([2.0, 2.0, 2.0], CENTRES, [2.0, -1.0, 2.0]), "gust.width"),
        (lambda: GaussianGust([2.0, np.nan, 2.0], CENTRES, [2.0] * 3), "gust.amplitude"),
        (lambda: GaussianGust([2.0, 2.0], CENTRES, [2.0] * 3), "gust.amplitude"),
        (lambda: GaussianGust([2.0] * 3, [25.0, np.inf, 40.0], [2.0] * 3), "gust.centre"),
        (lambda: SteadyWind([1.0, 2.0]), "wind.value"),
        (lambda: SteadyWind("abc"), "wind.value"),
        (lambda: SumOfWinds(NoWind(), object()), "winds[1]"),
        (lambda: GaussianGust.paper().force(float("nan")), "t"),
        (lambda: NoWind().force(None), "t"),
    ],
)
def test_bad_parameters_raise_naming_the_field(make, field):
    with pytest.raises(ModelError) as info:
        make()
    assert info.value.field == field
