"""The error heatmap of `preview --compare`: its colour map's stops as pbrtool.render.heatmap documents
them (black, purple, red, orange, yellow, white), written out here, and the scale's rounding."""

import numpy as np
import pytest

from pbrtool.render.heatmap import colormap, colour_bar, heatmap, nice_maximum

STOPS = np.array([[0.00, 0.00, 0.02], [0.34, 0.06, 0.43], [0.73, 0.21, 0.33], [0.98, 0.55, 0.04], [0.99, 1.00, 0.64]])


def test_the_colour_map_passes_its_stops_and_is_linear_between():
    assert np.allclose(colormap(np.array([0.0, 0.25, 0.5, 0.75, 1.0])), STOPS, atol=1e-15)
    assert np.allclose(colormap(np.array([0.125, 0.625])), [(STOPS[0] + STOPS[1]) / 2, (STOPS[2] + STOPS[3]) / 2])
    assert np.allclose(colormap(np.array([-1.0, 3.0])), [STOPS[0], STOPS[-1]])  # clipped to [0, 1]


def test_the_colour_map_is_readable_in_greyscale():
    """Its Rec.709 luma rises from 0 to 1: darker always means smaller."""
    luma = colormap(np.linspace(0, 1, 1001)) @ [0.2126, 0.7152, 0.0722]
    assert (np.diff(luma) > 0).all()


def test_heatmap_pixels_are_the_colour_map_at_value_over_vmax_in_8_bits():
    got = heatmap(np.array([[0.0, 0.5, 1.0, 2.0, 0.25]]), 1.0)
    assert got.dtype == np.uint8 and got.shape == (1, 5, 3)
    assert got[0].tolist() == np.round(255 * np.array([STOPS[0], STOPS[2], STOPS[4], STOPS[4], STOPS[1]])).tolist()
    assert heatmap(np.array([[0.02]]), 0.04)[0, 0].tolist() == np.round(255 * STOPS[2]).tolist()


def test_the_colour_bar_samples_the_map_at_its_columns_centres():
    bar = colour_bar(4, 3)
    assert bar.dtype == np.uint8 and bar.shape == (3, 4, 3)
    middles = [(STOPS[k] + STOPS[k + 1]) / 2 for k in range(4)]  # t = 1/8, 3/8, 5/8, 7/8
    assert (bar == np.round(255 * np.array(middles))).all()


@pytest.mark.parametrize("values, top", [
    (np.linspace(0, 0.37, 10001), 0.5),  # 99th percentile 0.366: up to 5 x 0.1
    (np.linspace(0, 1.5, 10001), 2.0),
    (np.append(np.linspace(0, 0.99, 999), 50.0), 1.0),  # one outlier: the 99th percentile, 0.98, not 50
    (np.append(np.zeros(1000), [0.03] * 5), 0.05),  # the 99th percentile is 0: the largest value instead
    (np.zeros(10), 1.0), (np.array([]), 1.0), (np.array([0.0, np.inf]), 1.0),
    (np.full(100, 7.0), 10.0), (np.full(100, 2e-3), 2e-3), (np.full(100, 1.0), 1.0),
    # NaN and infinity are no values: the 99th percentile of the finite ones (0.3663 of 0 .. 0.37)
    (np.append(np.linspace(0, 0.37, 100), [np.inf, np.nan]), 0.5), (np.array([np.nan, np.inf]), 1.0),
    (np.array([0.0, 0.0, 3.0, np.nan]), 5.0),
])
def test_the_scale_ends_at_a_round_number_above_the_99th_percentile(values, top):
    assert nice_maximum(values) == pytest.approx(top, rel=1e-12)
