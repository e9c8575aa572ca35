"""A directional sun: direction, illuminance in lux and a colour from a temperature.

The colour is the chromaticity colour-science gives for the temperature (Kang 2002 up to
25000 K, CIE daylight above), converted to linear Rec.709 without chromatic adaptation and
scaled to unit luminance, so that radiance from the sun is `illuminance * color` per unit
cosine (Filament.md, "Directional lights").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pbrtool.colour_science import colour
from pbrtool.errors import UsageError

__all__ = ["Sun", "sun_color", "make_sun"]


@dataclass(frozen=True)
class Sun:
    direction: NDArray  # unit, towards the sun
    illuminance: float  # lux
    color: NDArray  # linear RGB of unit luminance


def sun_color(kelvin: float) -> NDArray:
    """Linear Rec.709 colour of light at `kelvin`, scaled to unit luminance (colour-science)."""
    c = colour()
    xy = c.temperature.CCT_to_xy(kelvin, method="Kang 2002" if kelvin <= 25000 else "CIE Illuminant D Series")
    xyz = c.xy_to_XYZ(xy)
    rgb = c.XYZ_to_RGB(xyz, c.RGB_COLOURSPACES["sRGB"], illuminant=xy, chromatic_adaptation_transform=None)
    rgb = np.maximum(np.asarray(rgb, np.float64), 0.0)
    space = c.RGB_COLOURSPACES["sRGB"]
    return rgb / float(c.RGB_luminance(rgb, space.primaries, space.whitepoint))


def make_sun(direction: Sequence[float], lux: float, kelvin: float) -> Sun:
    """A Sun from a direction towards it (any length but zero), illuminance and temperature."""
    vector = np.asarray(direction, np.float64)
    length = float(np.linalg.norm(vector))
    if not np.isfinite(length) or length == 0.0:
        raise UsageError(f"the sun direction {tuple(direction)} must be finite and not zero", option="--sun")
    return Sun(vector / length, lux, sun_color(kelvin))
