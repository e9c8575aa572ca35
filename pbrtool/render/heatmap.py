"""Pictures of data: a false-colour heatmap of an error image with a colour bar, for
`pbrtool preview --compare`. The colour map runs black, purple, red, orange, yellow, white
(perceptually ordered, readable in greyscale); values are clipped to [0, vmax]. NumPy only: the
legend's text is drawn by the image writer.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["colormap", "heatmap", "colour_bar", "nice_maximum"]

# control points of the colour map (position, sRGB-encoded 0-1), an inferno-like ramp
_STOPS = np.array([
    [0.00, 0.00, 0.00, 0.02],
    [0.25, 0.34, 0.06, 0.43],
    [0.50, 0.73, 0.21, 0.33],
    [0.75, 0.98, 0.55, 0.04],
    [1.00, 0.99, 1.00, 0.64],
])


def colormap(t: NDArray) -> NDArray:
    """sRGB-encoded colours [..., 3] in [0, 1] for t in [0, 1] (clipped), piecewise linear."""
    t = np.clip(np.asarray(t, np.float64), 0.0, 1.0)
    return np.stack([np.interp(t, _STOPS[:, 0], _STOPS[:, c]) for c in (1, 2, 3)], axis=-1)


def nice_maximum(values: NDArray) -> float:
    """A round upper end for the scale: the 99th percentile of the values, rounded up to 1, 2 or
    5 times a power of ten (at least the smallest positive float); NaN and infinities are left
    out, and where the percentile is 0 the largest value stands for it (1 where that is 0 too)."""
    values = np.asarray(values, np.float64)
    values = values[np.isfinite(values)]
    top = float(np.percentile(values, 99)) if values.size else 0.0
    if top <= 0:
        top = float(values.max()) if values.size and values.max() > 0 else 1.0
    power = 10.0 ** np.floor(np.log10(top))
    return float(next(m * power for m in (1, 2, 5, 10) if m * power >= top))


def heatmap(values: NDArray, vmax: float) -> NDArray:
    """uint8 sRGB picture [H, W, 3] of values [H, W] on [0, vmax]."""
    return np.round(colormap(np.asarray(values, np.float64) / vmax) * 255.0).astype(np.uint8)


def colour_bar(width: int, height: int) -> NDArray:
    """uint8 [height, width, 3]: the colour map from left (0) to right (vmax)."""
    ramp = colormap((np.arange(width) + 0.5) / width)
    return np.round(np.broadcast_to(ramp, (height, width, 3)) * 255.0).astype(np.uint8)
