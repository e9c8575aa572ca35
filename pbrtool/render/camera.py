"""The preview camera and the unit sphere it looks at (DESIGN.md "Preview camera").

Camera at +Z looking towards -Z, +Y up, +X right. Orthographic by default: pixel (i, j) of a
W x H cell is at x = -1.05 + 2.1 (i + 0.5)/W, y = 1.05 - 2.1 (j + 0.5)/H. With a field of view,
a pinhole frames the sphere as the orthographic camera does: at the distance D where the
sphere's silhouette (half-angle asin(1/D)) fills 1/1.05 of the half field of view,
tan(asin(1/D)) = tan(fov/2)/1.05, so the sphere is never cropped and has the same 5 % margin.
Float64 geometry.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pbrtool.shading import vectors

__all__ = ["SphereHits", "primary_rays", "intersect_unit_sphere", "normal_variation", "HALF_EXTENT"]

HALF_EXTENT = 1.05


def primary_rays(width: int, height: int, fov_deg: float | None = None,
                 rows: slice = slice(None), shift: tuple[float, float] = (0.0, 0.0)) -> tuple[NDArray, NDArray]:
    """Ray origins and unit directions [H, W, 3] for one cell (or its `rows`), through the pixel
    centers (moved by `shift` pixels right and down)."""
    i = (np.arange(width) + 0.5 + shift[0]) / width
    j = (np.arange(height)[rows] + 0.5 + shift[1]) / height
    x = -HALF_EXTENT + 2 * HALF_EXTENT * i[None, :]
    y = HALF_EXTENT - 2 * HALF_EXTENT * j[:, None]
    x, y = np.broadcast_arrays(x, y)
    if fov_deg is None:
        origins = np.stack([x, y, np.full_like(x, 10.0)], axis=-1)
        directions = np.broadcast_to(np.array([0.0, 0.0, -1.0]), origins.shape).copy()
        return origins, directions
    half = np.tan(np.radians(fov_deg) / 2)
    distance = 1.0 / np.sin(np.arctan(half / HALF_EXTENT))
    plane = distance * half / HALF_EXTENT  # scale of the image plane through the center
    eye = np.array([0.0, 0.0, distance])
    target = np.stack([x * plane, y * plane, np.zeros_like(x)], axis=-1)
    directions = target - eye
    directions /= vectors.norm(directions, keepdims=True)
    return np.broadcast_to(eye, directions.shape).copy(), directions


@dataclass
class SphereHits:
    mask: NDArray  # [H, W] bool
    normal: NDArray  # [n, 3] at hit pixels
    view: NDArray  # [n, 3] unit vector towards the camera
    background: NDArray  # [H, W, 3] ray directions (for the environment behind)
    variation: NDArray | None = None  # [n] normal_variation at hit pixels (the fast mode's anti-aliasing)


def intersect_unit_sphere(origins: NDArray, directions: NDArray) -> SphereHits:
    """Analytic ray / unit sphere intersection (nearest positive root)."""
    b = vectors.dot(origins, directions)
    c = vectors.dot(origins, origins) - 1.0
    disc = b * b - c
    mask = disc >= 0.0
    t = -b - np.sqrt(np.where(mask, disc, 0.0))
    mask &= t > 0.0
    points = origins[mask] + t[mask][:, None] * directions[mask]
    normal = points / vectors.norm(points, keepdims=True)
    view = -directions[mask]
    return SphereHits(mask, normal, view, directions)


def normal_variation(width: int, height: int, fov_deg: float | None, rows: slice, hits: SphereHits) -> NDArray:
    """|dn/dx|^2 + |dn/dy|^2 at the visible pixels (`hits`, of the same `rows`): how much the sphere's
    geometric normal changes to the next pixel across and down, as a GPU's dFdx and dFdy see it
    (from the previous pixel where the next one misses the sphere). Filament's geometric specular
    anti-aliasing widens the lobe by it (pbrtool.render.split_sum.filtered_roughness)."""
    mask = hits.mask
    total = np.zeros(len(hits.normal))
    for axis in ((1.0, 0.0), (0.0, 1.0)):
        step = []
        for sign in (1.0, -1.0):
            offset = (sign * axis[0], sign * axis[1])
            shifted = intersect_unit_sphere(*primary_rays(width, height, fov_deg, rows, offset))
            normal = np.zeros(mask.shape + (3,))
            normal[shifted.mask] = shifted.normal
            step.append((shifted.mask[mask], normal[mask]))
        (ahead, forward), (_, backward) = step
        neighbour = np.where(ahead[:, None], forward, backward)
        total += vectors.dot(neighbour - hits.normal, neighbour - hits.normal)
    return total
