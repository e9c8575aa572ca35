"""Exposure and display transform for PNG previews (EXR output stays linear, scene-referred).

Exposure (Filament.md "Physically based camera"): EV100 = log2(N^2 / t * 100 / S),
exposure = 1 / (1.2 * 2^EV100). Tone curve: the ACES filmic fit of Narkowicz 2015,
f(x) = x (2.51 x + 0.03) / (x (2.43 x + 0.59) + 0.14), clipped to [0, 1], then the sRGB
transfer function (colour-science). Float32 is enough here.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pbrtool.material.color import linear_to_srgb

__all__ = ["ev100_from_camera", "exposure_from_ev100", "metered_ev100", "aces_filmic", "to_srgb8",
           "INCIDENT_CALIBRATION", "HIGHLIGHT"]


def ev100_from_camera(aperture: float, shutter: float, iso: float) -> float:
    """EV100 = log2(N^2 / t * 100 / S) (Filament.md "Physically based camera")."""
    return float(np.log2(aperture * aperture / shutter * 100.0 / iso))


def exposure_from_ev100(ev100: float) -> float:
    """Photometric exposure 1 / (1.2 * 2^EV100) (Filament.md "Exposure", saturation-based, S = 100)."""
    return 1.0 / (1.2 * 2.0**ev100)


INCIDENT_CALIBRATION = 250.0  # C of an incident-light meter, ISO 2720 (flat diffuser)
HIGHLIGHT = 4.0  # exposed luminance of a white Lambertian's brightest point at most this (ACES: 0.93)


def _disk_normals(count: int = 48) -> NDArray:
    """Normals of a unit sphere's visible pixels seen from +Z (a count x count grid over its disk)."""
    c = (np.arange(count) + 0.5) / count * 2.0 - 1.0
    x, y = np.meshgrid(c, c)
    inside = x * x + y * y < 1.0
    return np.stack([x[inside], y[inside], np.sqrt(1.0 - x[inside] ** 2 - y[inside] ** 2)], axis=-1)


def metered_ev100(white_luminance, highlight: float = HIGHLIGHT) -> float:
    """EV100 from the light alone, so that every material under it gets the same exposure.

    A white Lambertian sphere seen from +Z has luminance W(n) = Y(E(n))/pi at its normals n
    (`white_luminance`, normals [n, 3] -> [n]); the light it averages, E = pi mean W, is metered as
    an incident-light meter does (ISO 2720): EV100 = log2(E S / C), S = 100, C = 250. Where that
    would expose the sphere's brightest point above `highlight`, the exposure is lowered so that
    exposure * max W = highlight. exposure = 1 / (1.2 * 2^EV100) (Filament.md "Exposure")."""
    w = np.asarray(white_luminance(_disk_normals()), np.float64)
    w = w[np.isfinite(w)]
    if w.size == 0 or w.max() <= 0:
        return 0.0
    incident = np.log2(np.pi * float(w.mean()) * 100.0 / INCIDENT_CALIBRATION)
    highlight_limit = np.log2(float(w.max()) / (1.2 * highlight))  # exposure * max W = highlight
    return float(max(incident, highlight_limit))


def aces_filmic(x: NDArray) -> NDArray:
    """ACES filmic tone curve fit (Narkowicz 2015), clipped to [0, 1]."""
    x = np.maximum(np.asarray(x, np.float32), 0.0)
    return np.clip(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0)


def to_srgb8(linear: NDArray, exposure: float, alpha: NDArray | None = None, block_pixels: int = 1 << 18) -> NDArray:
    """Exposed, tone-mapped, sRGB-encoded 8-bit RGB [H, W, 3] (or RGBA with `alpha`), by blocks of
    rows (colour-science computes in float64)."""
    height, width = linear.shape[:2]
    out = np.empty((height, width, 3 if alpha is None else 4), np.uint8)
    step = max(1, block_pixels // max(width, 1))
    for top in range(0, height, step):
        rows = slice(top, min(top + step, height))
        mapped = aces_filmic(np.asarray(linear[rows], np.float32) * np.float32(exposure))
        encoded = linear_to_srgb(mapped)
        out[rows, :, :3] = np.round(np.clip(encoded, 0.0, 1.0) * 255.0)
        if alpha is not None:
            out[rows, :, 3] = np.round(np.clip(alpha[rows], 0, 1) * 255)
    return out
