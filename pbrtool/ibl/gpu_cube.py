"""Cube maps as GPUs sample them (OpenGL 4.6 section 8.13, "Cube Map Texture Selection"; the same
faces and orientation in Vulkan, KTX 1 and KTX 2): faces +X, -X, +Y, -Y, +Z, -Z; texel (i, j) of
an S x S face (column i, row j, row 0 first in memory) at its center s = 2 (i + 0.5)/S - 1,
t = 2 (j + 0.5)/S - 1, in the direction

    +X: (1, -t, -s)   -X: (-1, -t, s)   +Y: (s, 1, t)   -Y: (s, -1, -t)   +Z: (s, -t, 1)   -Z: (-s, -t, -1)

This differs from OpenEXR's envmap cube (pbrtool.ibl.envmap), whose samples sit on the face
edges. Engine outputs are computed at these texel centers directly.

Directions are in pbrtool's frame (OpenEXR's envmap: right-handed, +Y up). `mirror=False` flips
x, as cmgen's --no-mirror does: by default cmgen mirrors its input so that its faces hold the
environment in this frame, which is what `mirror=True` (the default) gives.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pbrtool.ibl.environment import Environment, FaceRunner, faces_in_order

__all__ = ["face_directions", "texel_index", "area_average", "area_chunks", "area_part", "sums_texels", "lookup",
           "MIRROR_X"]

MIRROR_X = np.array([-1.0, 1.0, 1.0])


def _face_vectors(face: int, s: NDArray, t: NDArray) -> NDArray:
    one = np.ones_like(s)
    axes = [(one, -t, -s), (-one, -t, s), (s, one, t), (s, -one, -t), (s, -t, one), (-s, -t, -one)][face]
    return np.stack(axes, axis=-1)


def face_directions(size: int, mirror: bool = True) -> NDArray:
    """Unit directions [6, S, S, 3] through every texel center (row j, column i)."""
    centers = 2.0 * (np.arange(size) + 0.5) / size - 1.0
    s, t = np.meshgrid(centers, centers)  # s along columns, t along rows
    d = np.stack([_face_vectors(face, s, t) for face in range(6)])
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    return d if mirror else d * MIRROR_X


# per face (+X, -X, +Y, -Y, +Z, -Z): the components and signs of s and t (the table above)
_S_AXIS, _S_SIGN = np.array([2, 2, 0, 0, 0, 0]), np.array([-1.0, 1.0, 1.0, 1.0, 1.0, -1.0])
_T_AXIS, _T_SIGN = np.array([1, 1, 2, 2, 1, 1]), np.array([-1.0, -1.0, 1.0, -1.0, -1.0, -1.0])


def _face_coordinates(directions: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Face index and (s, t) in [-1, 1] of directions (OpenGL's major-axis selection; ties go to
    x, then y)."""
    d = np.asarray(directions, np.float64)
    shape = d.shape[:-1]
    d = d.reshape(-1, 3)
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    ax, ay, az = np.abs(x), np.abs(y), np.abs(z)
    use_x = (ax >= ay) & (ax >= az)
    use_y = ~use_x & (ay >= az)
    axis = np.where(use_x, 0, np.where(use_y, 1, 2))
    rows = np.arange(len(d))
    major_value = d[rows, axis]
    face = 2 * axis + (major_value <= 0)  # +axis when positive (the even faces), -axis otherwise
    major = np.abs(major_value)
    major = np.where(major > 0.0, major, 1.0)
    sc = _S_SIGN[face] * d[rows, _S_AXIS[face]] / major
    tc = _T_SIGN[face] * d[rows, _T_AXIS[face]] / major
    return face.reshape(shape), sc.reshape(shape), tc.reshape(shape)


def texel_index(directions: NDArray, size: int, mirror: bool = True) -> NDArray:
    """Flat index (face * S + row) * S + column of the texel whose cell contains each direction."""
    d = np.asarray(directions, np.float64)
    face, s, t = _face_coordinates(d if mirror else d * MIRROR_X)
    i = np.clip(np.floor((s + 1.0) * 0.5 * size), 0, size - 1).astype(np.int64)
    j = np.clip(np.floor((t + 1.0) * 0.5 * size), 0, size - 1).astype(np.int64)
    return (face * size + j) * size + i


def sums_texels(environment: Environment, size: int) -> bool:
    """Whether area_average sums the source's texels into the cells (the source is at least twice as
    fine), rather than supersampling lookups."""
    return 4.0 * np.pi / environment.texel_count * 4.0 <= 4.0 * np.pi / (6 * size * size)


def area_chunks(environment: Environment, size: int) -> list[slice]:
    """The texel rows area_average sums at a time (Environment.cell_chunks)."""
    return environment.cell_chunks(6 * size * size)


def area_part(environment: Environment, size: int, mirror: bool, rows: slice) -> tuple[NDArray, NDArray, NDArray]:
    """(cells, solid angle, radiance x solid angle [n, C]) of the cells that texel rows `rows` fall in."""
    directions, omega, radiance = environment.texels_in(rows)
    cells = 6 * size * size
    index = texel_index(directions, size, mirror)
    weight = np.bincount(index, weights=omega, minlength=cells)
    used = np.flatnonzero(weight > 0)
    power = np.stack([np.bincount(index, weights=omega * radiance[:, c], minlength=cells)[used]
                      for c in range(radiance.shape[1])], axis=1)
    return used, weight[used], power


def area_average(environment: Environment, size: int, mirror: bool = True, samples: int | None = None,
                 parts=None, each_face: FaceRunner = faces_in_order) -> NDArray:
    """Faces [6, S, S, 3] (float32) whose texels are the environment's mean over their cells:
    source texels summed into cells, weighted by solid angle, where the source is at least twice
    as fine (sums_texels; `parts`: area_part of each of area_chunks, in order, if computed
    elsewhere); supersampled lookups elsewhere, samples^2 per texel (default: 2 x 2 to 4 x 4,
    about 1.5 lookups across each source texel, as resample_to_cube; each face alone, by
    `each_face`)."""
    channels = environment.image.shape[-1]
    cells = 6 * size * size
    if sums_texels(environment, size):
        if parts is None:
            parts = (area_part(environment, size, mirror, rows) for rows in area_chunks(environment, size))
        accumulator = np.zeros((cells, channels))
        weight = np.zeros(cells)
        for used, part_weight, part_power in parts:  # in row order: the same sums whoever made the parts
            weight[used] += part_weight
            accumulator[used] += part_power
        empty = weight <= 0.0
        out = accumulator / np.where(empty, 1.0, weight)[:, None]
        if empty.any():
            out[empty] = environment.lookup(face_directions(size, mirror).reshape(-1, 3)[empty])
        return out.reshape(6, size, size, channels).astype(np.float32)
    if samples is None:
        samples = int(np.clip(np.ceil(1.5 * np.sqrt(environment.texel_count / cells)), 2, 4))
    offsets = ((np.arange(samples) + 0.5) / samples - 0.5) * (2.0 / size)
    centers = 2.0 * (np.arange(size) + 0.5) / size - 1.0

    def face_mean(face: int) -> NDArray:
        total = np.zeros((size, size, channels))
        for ds in offsets:
            for dt in offsets:
                s, t = np.meshgrid(centers + ds, centers + dt)
                d = _face_vectors(face, s, t)
                d /= np.linalg.norm(d, axis=-1, keepdims=True)
                d = d if mirror else d * MIRROR_X
                total += environment.lookup(d.reshape(-1, 3)).reshape(size, size, channels)
        return (total / samples**2).astype(np.float32)

    return np.stack(each_face(face_mean))


def lookup(faces: NDArray, directions: NDArray, mirror: bool = True) -> NDArray:
    """Bilinear values [..., C] of GPU faces [6, S, S, C] in directions, as a sampler without
    seamless filtering reads them (texel centers, clamped at face edges)."""
    size = faces.shape[1]
    d = np.asarray(directions, np.float64)
    face, s, t = _face_coordinates(d if mirror else d * MIRROR_X)
    x = np.clip((s + 1.0) * 0.5 * size - 0.5, 0.0, size - 1.0)
    y = np.clip((t + 1.0) * 0.5 * size - 0.5, 0.0, size - 1.0)
    x0 = np.minimum(np.floor(x).astype(np.int64), size - 2) if size > 1 else np.zeros_like(x, np.int64)
    y0 = np.minimum(np.floor(y).astype(np.int64), size - 2) if size > 1 else np.zeros_like(y, np.int64)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    x1, y1 = np.minimum(x0 + 1, size - 1), np.minimum(y0 + 1, size - 1)
    return ((faces[face, y0, x0] * (1 - fx) + faces[face, y0, x1] * fx) * (1 - fy)
            + (faces[face, y1, x0] * (1 - fx) + faces[face, y1, x1] * fx) * fy)
