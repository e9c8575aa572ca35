"""Procedural lat-long environments (linear Rec.709 radiance), for tests, benchmarks and presets.

`sky_with_sun` is the accuracy test map of DESIGN.md: a sky near 1, a sun disk of 5e4 about
1.5 degrees across, and a ground with detail (a checkerboard and stripes). Float32 images.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pbrtool.ibl import envmap
from pbrtool.ibl.presets import PRESET_NAMES

__all__ = ["sky_with_sun", "uniform", "studio", "direction_from_angles", "PRESETS"]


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


def _softbox(d: NDArray, center: NDArray, half_width_deg: float, half_height_deg: float) -> NDArray:
    """Mask of directions inside a rectangular light seen from the origin, facing it."""
    center = center / np.linalg.norm(center)
    right = np.cross(np.array([0.0, 1.0, 0.0]), center)
    right /= np.linalg.norm(right)
    up = np.cross(center, right)
    forward = d @ center
    safe = np.where(forward > 0, forward, 1.0)
    x = (d @ right) / safe
    y = (d @ up) / safe
    return (
        (forward > 0)
        & (np.abs(x) <= np.tan(np.radians(half_width_deg)))
        & (np.abs(y) <= np.tan(np.radians(half_height_deg)))
    )


def studio(width: int = 1024, height: int | None = None) -> NDArray:
    """A photo studio: a large soft key box (front left, above), a fill box (right), a small hot
    key light, a rim strip behind, a grey cyclorama and a floor. Radiance in nits, about 1 around."""
    height = height or width // 2
    image = np.empty((height, width, 3), np.float32)
    step = max(1, (1 << 20) // width)
    key = direction_from_angles(35.0, -40.0)
    fill = direction_from_angles(15.0, 70.0)
    hot = direction_from_angles(50.0, 10.0)
    rim = direction_from_angles(20.0, 180.0)
    for start in range(0, height, step):
        rows = slice(start, min(start + step, height))
        d = envmap.latlong_directions(width, height, rows)
        y = d[..., 1]
        wall = 0.18 + 0.1 * np.clip(y, 0, 1)
        block = np.stack([wall, wall, wall * 1.02], axis=-1)
        floor = y < -0.05
        block[floor] = np.array([0.25, 0.24, 0.22])
        block[_softbox(d, key, 22.0, 16.0)] = np.array([12.0, 12.0, 11.5])
        block[_softbox(d, fill, 14.0, 20.0)] = np.array([4.0, 4.1, 4.3])
        block[_softbox(d, rim, 30.0, 3.0)] = np.array([8.0, 8.0, 8.0])
        block[d @ hot >= np.cos(np.radians(2.0))] = np.array([400.0, 390.0, 370.0])
        image[rows] = block
    return image


PRESETS = {
    "studio": lambda width: studio(width),
    "sky": lambda width: sky_with_sun(width),
    "white": lambda width: uniform(width, width // 2),
}
assert tuple(PRESETS) == PRESET_NAMES, "pbrtool.ibl.presets names every preset"
