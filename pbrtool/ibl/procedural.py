"""Procedural lat-long environments (linear Rec.709 radiance), for tests, benchmarks and presets.

`sky_with_sun` is the accuracy test map of DESIGN.md: a sky near 1, a sun disk of 5e4 about
1.5 degrees across, and a ground with detail (a checkerboard and stripes). Float32 images.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pbrtool.ibl import envmap

__all__ = ["sky_with_sun", "uniform", "direction_from_angles"]


def direction_from_angles(elevation_deg: float, azimuth_deg: float) -> NDArray:
    """Unit direction at an elevation above the horizon and an azimuth from +Z towards +X."""
    e, a = np.radians(elevation_deg), np.radians(azimuth_deg)
    return np.array([np.sin(a) * np.cos(e), np.sin(e), np.cos(a) * np.cos(e)])


def uniform(width: int, height: int, radiance=(1.0, 1.0, 1.0)) -> NDArray:
    """A constant environment."""
    return np.broadcast_to(np.asarray(radiance, np.float32), (height, width, 3)).copy()


def sky_with_sun(width: int = 512, height: int | None = None, *, sun_radiance: float = 5e4,
                 sun_diameter_deg: float = 1.5, sun_elevation_deg: float = 30.0,
                 sun_azimuth_deg: float = 40.0) -> NDArray:
    """Sky (blue-ish, brighter at the horizon, about 1), sun disk, ground checkerboard."""
    height = height or width // 2
    sun = direction_from_angles(sun_elevation_deg, sun_azimuth_deg)
    cos_radius = np.cos(np.radians(0.5 * sun_diameter_deg))
    color = np.array([1.0, 0.95, 0.85])
    image = np.empty((height, width, 3), np.float32)
    step = max(1, (1 << 20) // width)  # rows at a time: an 8K map stays within memory
    for start in range(0, height, step):
        rows = slice(start, min(start + step, height))
        d = envmap.latlong_directions(width, height, rows)
        y = d[..., 1]
        sky = np.stack([0.6 + 0.5 * (1 - y), 0.8 + 0.4 * (1 - y), 1.2 + 0.1 * (1 - y)], axis=-1)
        longitude = np.arctan2(d[..., 0], d[..., 2])
        checker = (np.floor(longitude / (np.pi / 12)) + np.floor(np.arcsin(np.clip(y, -1, 1)) / (np.pi / 24))) % 2
        stripes = 0.5 + 0.5 * np.sin(40 * longitude)
        ground = np.stack([0.15 + 0.15 * checker + 0.05 * stripes, 0.12 + 0.1 * checker, 0.08 + 0.05 * checker], -1)
        block = np.where((y >= 0)[..., None], sky, ground)
        block[d @ sun >= cos_radius] = sun_radiance * color
        image[rows] = block
    if not (image[..., 0] >= sun_radiance).any():
        # a map too coarse to resolve the disk: the nearest texel carries the sun's power
        disk = 2.0 * np.pi * (1.0 - cos_radius)
        d = envmap.latlong_directions(width, height)
        y, x = np.unravel_index(np.argmax(d @ sun), d.shape[:2])
        image[y, x] = sun_radiance * disk / envmap.latlong_solid_angles(width, height)[y, x] * color
    return image
