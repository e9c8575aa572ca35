"""The sun's direction and colour: make_sun and sun_color against written-out expectations."""

import numpy as np
import pytest

from pbrtool.errors import UsageError
from pbrtool.render.sun import KELVIN_RANGE, make_sun, sun_color


def _luminance_row() -> np.ndarray:
    """The Y row of Rec.709's RGB-to-XYZ matrix from its primaries and D65 white (SMPTE RP 177):
    columns xyz of each primary, scaled so that RGB = 1 is the white point at Y = 1."""
    primaries = np.array([[0.64, 0.33], [0.30, 0.60], [0.15, 0.06]])
    white = np.array([0.3127, 0.3290])
    xyz = np.array([[x / y, 1.0, (1 - x - y) / y] for x, y in primaries]).T
    scale = np.linalg.solve(xyz, [white[0] / white[1], 1.0, (1 - white.sum()) / white[1]])
    return (xyz * scale)[1]


REC709_LUMINANCE = _luminance_row()  # 0.2126, 0.7152, 0.0722 to four places


@pytest.mark.parametrize("kelvin", [KELVIN_RANGE[0], 3000.0, 5778.0, 10000.0, KELVIN_RANGE[1]])
def test_the_sun_colour_has_unit_luminance_over_the_whole_range(kelvin):
    """Both ends of the range are accepted; the colour is scaled to Y = 1 (Rec.709 weights)."""
    rgb = sun_color(kelvin)
    assert rgb.shape == (3,) and np.all(rgb >= 0)
    assert rgb @ REC709_LUMINANCE == pytest.approx(1.0, rel=1e-6)


@pytest.mark.parametrize("kelvin", [KELVIN_RANGE[0] - 1, KELVIN_RANGE[1] + 1, float("nan")])
def test_a_temperature_outside_the_range_is_a_usage_error(kelvin):
    with pytest.raises(UsageError, match="outside"):
        sun_color(kelvin)


def test_the_direction_is_normalised_in_float64():
    assert np.array_equal(make_sun((0, 2, 0), 1000.0, 5778.0).direction, [0.0, 1.0, 0.0])
    tilted = make_sun(np.array([1.0, 2.0, 2.0], np.float32), 1000.0, 5778.0).direction
    assert tilted.dtype == np.float64 and np.allclose(tilted, [1 / 3, 2 / 3, 2 / 3], rtol=1e-15, atol=0)


@pytest.mark.parametrize("direction", [(0.0, 0.0, 0.0), (float("inf"), 0.0, 0.0), (float("nan"), 1.0, 0.0)])
def test_a_zero_or_infinite_direction_is_a_usage_error(direction):
    with pytest.raises(UsageError, match="finite and not zero"):
        make_sun(direction, 1000.0, 5778.0)
