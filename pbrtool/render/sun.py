"""A directional sun: direction, illuminance in lux and a colour from a temperature.

The colour is a black body's: Planck's law at the temperature (colour-science's
`sd_blackbody`), integrated against the CIE 1931 2-degree observer (`sd_to_XYZ`), converted to
linear Rec.709 without chromatic adaptation and scaled to unit luminance, so that radiance from
the sun is `illuminance * color` per unit cosine (Filament.md, "Directional lights"). The
temperature must lie in KELVIN_RANGE; colour-science's warnings never reach the user.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pbrtool.colour_science import call, colour
from pbrtool.errors import UsageError

__all__ = ["Sun", "sun_color", "make_sun", "KELVIN_RANGE"]


@dataclass(frozen=True)
class Sun:
    direction: NDArray  # unit, towards the sun
    illuminance: float  # lux
    color: NDArray  # linear RGB of unit luminance


KELVIN_RANGE = (1000.0, 40000.0)


def sun_color(kelvin: float) -> NDArray:
    """Linear Rec.709 colour of a black body at `kelvin`, scaled to unit luminance (Planck's law,
    CIE 1931 2-degree observer; colour-science)."""
    low, high = KELVIN_RANGE
    if not (low <= kelvin <= high):  # also NaN
        raise UsageError(f"the sun's temperature {kelvin:g} K is outside {low:g}-{high:g} K", option="--sun-kelvin")
    return call(_black_body, float(kelvin))


def _black_body(kelvin: float) -> NDArray:
    colorimetry, models = colour().colorimetry, colour().models  # (the conversion helper's subpackages)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        xyz = colorimetry.sd_to_XYZ(colorimetry.sd_blackbody(kelvin))
        xy = models.XYZ_to_xy(xyz)
        space = models.RGB_COLOURSPACES["sRGB"]
        rgb = models.XYZ_to_RGB(models.xy_to_XYZ(xy), space, illuminant=xy, chromatic_adaptation_transform=None)
        rgb = np.maximum(np.asarray(rgb, np.float64), 0.0)
        return rgb / float(models.RGB_luminance(rgb, space.primaries, space.whitepoint))


def make_sun(direction: Sequence[float], lux: float, kelvin: float) -> Sun:
    """A Sun from a direction towards it (any length but zero), illuminance and temperature."""
    vector = np.asarray(direction, np.float64)
    length = float(np.linalg.norm(vector))
    if not np.isfinite(length) or length == 0.0:
        raise UsageError(f"the sun direction {tuple(direction)} must be finite and not zero", option="--sun")
    return Sun(vector / length, lux, sun_color(kelvin))
