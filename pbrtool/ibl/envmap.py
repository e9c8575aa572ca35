"""Environment map geometry in OpenEXR's envmap conventions (ImfEnvmap.h; DESIGN.md).

Lat-long, W x H: pixel (x, y) is at latitude pi (1/2 - y/(H-1)) and longitude
2 pi (1/2 - x/(W-1)), direction (sin lon cos lat, sin lat, cos lon cos lat): the first and last
columns both lie on longitude +-pi and the top and bottom rows on the poles (OpenEXR puts pixel
centers on the map's edges).

Cube: faces +X, -X, +Y, -Y, +Z, -Z. Internally a cube is an array [6, S, S, C] indexed
[face, j, i] by OpenEXR's "position in face" (i, j) in [0, S-1]^2, at face coordinates
a = 2 i/(S-1) - 1, b = 2 j/(S-1) - 1 and direction +X: (1, a, b), -X: (-1, a, b),
+Y: (a, 1, b), -Y: (a, -1, b), +Z: (a, b, 1), -Z: (a, b, -1). Face edges carry samples (shared
by neighbouring faces), so bilinear lookups never cross a seam. `cube_to_image` and
`image_to_cube` convert to and from the vertical-strip file layout (OpenEXR's pixelPosition).

Each pixel stands for the cell around it (half cells on edges), with its exact solid angle.
Float64 geometry throughout (solid angles of small texels lose digits in float32).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pbrtool.shading import vectors

__all__ = [
    "latlong_directions",
    "latlong_solid_angles",
    "latlong_position",
    "latlong_lookup",
    "cube_directions",
    "unit_cube_directions",
    "cube_solid_angles",
    "cube_position",
    "cube_lookup",
    "cube_to_latlong",
    "cube_to_image",
    "image_to_cube",
    "rotate_y",
    "bilinear",
    "FACES",
]

FACES = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")


def latlong_angles(width: int, height: int) -> tuple[NDArray, NDArray]:
    """Latitude of each row and longitude of each column (OpenEXR LatLongMap::latLong)."""
    y = np.arange(height, dtype=np.float64)
    x = np.arange(width, dtype=np.float64)
    latitude = -np.pi * (y / max(height - 1, 1) - 0.5) if height > 1 else np.zeros(1)
    longitude = -2.0 * np.pi * (x / max(width - 1, 1) - 0.5) if width > 1 else np.zeros(1)
    return latitude, longitude


def latlong_directions(width: int, height: int, rows: slice = slice(None)) -> NDArray:
    """Unit directions [rows, W, 3] of lat-long pixels (OpenEXR LatLongMap::direction)."""
    latitude, longitude = latlong_angles(width, height)
    lat = latitude[rows][:, None]
    lon = longitude[None, :]
    return np.stack(np.broadcast_arrays(np.sin(lon) * np.cos(lat), np.sin(lat), np.cos(lon) * np.cos(lat)), axis=-1)


def latlong_solid_angles(width: int, height: int, rows: slice = slice(None)) -> NDArray:
    """Solid angle [rows, W] of each pixel's cell; they sum to 4 pi."""
    if height < 2 or width < 2:
        return np.full((len(range(height)[rows]), width), 4.0 * np.pi / (width * height))
    latitude, _ = latlong_angles(width, height)
    half = 0.5 * np.pi / (height - 1)
    top = np.minimum(latitude + half, 0.5 * np.pi)
    bottom = np.maximum(latitude - half, -0.5 * np.pi)
    band = np.sin(top) - np.sin(bottom)
    column = np.full(width, 2.0 * np.pi / (width - 1))
    column[[0, -1]] *= 0.5
    return band[rows][:, None] * column[None, :]


def latlong_position(directions: NDArray, width: int, height: int) -> tuple[NDArray, NDArray]:
    """Continuous pixel position (x, y) of directions (OpenEXR LatLongMap::pixelPosition)."""
    d = np.asarray(directions, dtype=np.float64)
    horizontal = np.hypot(d[..., 0], d[..., 2])
    latitude = np.arctan2(d[..., 1], horizontal)
    longitude = np.arctan2(d[..., 0], d[..., 2])
    x = (longitude / (-2.0 * np.pi) + 0.5) * (width - 1)
    y = (latitude / -np.pi + 0.5) * (height - 1)
    return x, y


def bilinear(image: NDArray, x: NDArray, y: NDArray, offset: NDArray | int = 0) -> NDArray:
    """Bilinear samples of image[..., rows, cols, C] at continuous (x, y), clamped to the edges."""
    height, width = image.shape[-3], image.shape[-2]
    x = np.clip(x, 0.0, width - 1)
    y = np.clip(y, 0.0, height - 1)
    x0 = np.minimum(x.astype(np.int64), max(width - 2, 0))  # x >= 0: truncation is floor
    y0 = np.minimum(y.astype(np.int64), max(height - 2, 0))
    fx = (x - x0).astype(image.dtype)[..., None]
    fy = (y - y0).astype(image.dtype)[..., None]
    flat = image.reshape(-1, image.shape[-1])
    index = offset + y0 * width + x0
    step_x = 1 if width > 1 else 0
    step_y = width if height > 1 else 0
    top = np.take(flat, index, axis=0)  # (np.take gathers rows twice as fast as flat[index])
    top += fx * (np.take(flat, index + step_x, axis=0) - top)
    bottom = np.take(flat, index + step_y, axis=0)
    bottom += fx * (np.take(flat, index + step_y + step_x, axis=0) - bottom)
    top += fy * (bottom - top)
    return top


def latlong_lookup(image: NDArray, directions: NDArray) -> NDArray:
    """Bilinear radiance [..., C] of a lat-long image [H, W, C] in the given directions."""
    height, width = image.shape[:2]
    x, y = latlong_position(directions, width, height)
    return bilinear(image, x, y)


def _face_coordinates(size: int) -> NDArray:
    return np.linspace(-1.0, 1.0, size) if size > 1 else np.zeros(1)


def cube_directions(size: int) -> NDArray:
    """Unnormalized directions [6, S, S, 3] of cube texels, indexed [face, j, i] (OpenEXR CubeMap::direction)."""
    c = _face_coordinates(size)
    a, b = np.meshgrid(c, c)  # a varies with i (columns), b with j (rows)
    one = np.ones_like(a)
    faces = [
        (one, a, b), (-one, a, b),
        (a, one, b), (a, -one, b),
        (a, b, one), (a, b, -one),
    ]
    return np.stack([np.stack(f, axis=-1) for f in faces])


def unit_cube_directions(size: int) -> NDArray:
    """Unit directions [6 S S, 3] of cube texels (cube_directions, normalized and flattened)."""
    d = cube_directions(size).reshape(-1, 3)
    return d / vectors.norm(d, keepdims=True)


def _solid_angle_corner(x: NDArray, y: NDArray) -> NDArray:
    return np.arctan2(x * y, np.sqrt(x * x + y * y + 1.0))


def cube_solid_angles(size: int) -> NDArray:
    """Solid angle [S, S] of each texel's cell on one face (the same on all six); they sum to 4 pi / 6."""
    if size < 2:
        return np.full((1, 1), 4.0 * np.pi / 6.0)
    c = _face_coordinates(size)
    half = 1.0 / (size - 1)
    lo = np.maximum(c - half, -1.0)
    hi = np.minimum(c + half, 1.0)
    x0, y0 = np.meshgrid(lo, lo)
    x1, y1 = np.meshgrid(hi, hi)
    return (_solid_angle_corner(x1, y1) - _solid_angle_corner(x0, y1)
            - _solid_angle_corner(x1, y0) + _solid_angle_corner(x0, y0))


def cube_position(directions: NDArray, size: int) -> tuple[NDArray, NDArray, NDArray]:
    """Face index and continuous position in face (i, j) of directions (OpenEXR CubeMap::faceAndPixelPosition)."""
    d = np.asarray(directions, dtype=np.float64)
    ax, ay, az = np.abs(d[..., 0]), np.abs(d[..., 1]), np.abs(d[..., 2])
    use_x = (ax >= ay) & (ax >= az)
    use_y = ~use_x & (ay >= az)
    major = np.where(use_x, ax, np.where(use_y, ay, az))
    major = np.where(major > 0.0, major, 1.0)
    a = np.where(use_x, d[..., 1], d[..., 0]) / major
    b = np.where(use_x | use_y, d[..., 2], d[..., 1]) / major
    axis = np.where(use_x, 0, np.where(use_y, 1, 2))
    positive = np.take_along_axis(d, axis[..., None], axis=-1)[..., 0] > 0.0
    face = 2 * axis + np.where(positive, 0, 1)
    scale = 0.5 * (size - 1)
    return face, (a + 1.0) * scale, (b + 1.0) * scale


def cube_lookup(cube: NDArray, directions: NDArray) -> NDArray:
    """Bilinear radiance [..., C] of a cube [6, S, S, C] in the given directions."""
    size = cube.shape[1]
    face, i, j = cube_position(directions, size)
    return bilinear(cube, i, j, offset=face * size * size)


# Image row/column of position-in-face (i, j) for each face, in a face of size S (ImfEnvmap's
# CubeMap::pixelPosition): (column, row) as functions of (i, j, last = S - 1).
_TO_IMAGE = (
    lambda i, j, last: (j, last - i),           # +X
    lambda i, j, last: (last - j, last - i),    # -X
    lambda i, j, last: (i, last - j),           # +Y
    lambda i, j, last: (i, j),                  # -Y
    lambda i, j, last: (last - i, last - j),    # +Z
    lambda i, j, last: (i, last - j),           # -Z
)


def cube_to_image(cube: NDArray) -> NDArray:
    """The vertical-strip file image [6 S, S, C] of an internal cube [6, S, S, C]."""
    size = cube.shape[1]
    index = np.arange(size)
    i, j = np.meshgrid(index, index)
    image = np.empty((6 * size, size) + cube.shape[3:], dtype=cube.dtype)
    for face in range(6):
        column, row = _TO_IMAGE[face](i, j, size - 1)
        image[face * size + row, column] = cube[face, j, i]
    return image


def image_to_cube(image: NDArray) -> NDArray:
    """The internal cube [6, S, S, C] of a vertical-strip file image [6 S, S, C]."""
    size = image.shape[1]
    if image.shape[0] != 6 * size:
        raise ValueError(f"a cube map image is S wide and 6 S high, not {image.shape[1]} x {image.shape[0]}")
    index = np.arange(size)
    i, j = np.meshgrid(index, index)
    cube = np.empty((6, size, size) + image.shape[2:], dtype=image.dtype)
    for face in range(6):
        column, row = _TO_IMAGE[face](i, j, size - 1)
        cube[face, j, i] = image[face * size + row, column]
    return cube


def cube_to_latlong(cube: NDArray) -> NDArray:
    """A lat-long image [2 S, 4 S, C] float32 of an internal cube [6, S, S, C], bilinear."""
    size = cube.shape[1]
    d = latlong_directions(4 * size, 2 * size).reshape(-1, 3)
    return cube_lookup(cube, d).reshape(2 * size, 4 * size, -1).astype(np.float32)


def rotate_y(directions: NDArray, degrees: float) -> NDArray:
    """Directions turned by `degrees` about +Y (right-handed: +Z towards +X for positive angles)."""
    if degrees == 0:
        return directions
    angle = np.radians(degrees)
    c, s = np.cos(angle), np.sin(angle)
    d = np.asarray(directions)
    return np.stack([c * d[..., 0] + s * d[..., 2], d[..., 1], -s * d[..., 0] + c * d[..., 2]], axis=-1)
