"""An input environment as a set of texels (direction, solid angle, radiance), and area-correct
resampling of such texels onto cube maps.

Every computation on an environment goes through `texels()` (the sum over every source texel
weighted by its solid angle is what DESIGN.md calls the reference) or `lookup()` (bilinear, for
resampling onto a grid finer than the source). Radiance is float32 (as stored); geometry and
sums are float64.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from pbrtool.ibl import envmap

__all__ = ["Environment", "LightList", "split_bright", "resample_to_cube", "cube_texels", "Clamped"]

CHUNK_TEXELS = 1 << 20


@dataclass
class Environment:
    """Radiance on the sphere: a lat-long image [H, W, 3] or an internal cube [6, S, S, 3],
    turned by `rotation` degrees about +Y."""

    layout: str  # "latlong" or "cube"
    image: NDArray
    rotation: float = 0.0
    _omega: NDArray | None = field(default=None, repr=False)

    @property
    def texel_count(self) -> int:
        return int(np.prod(self.image.shape[:-1]))

    def solid_angles(self) -> NDArray:
        """Solid angle of every texel, shaped like the image without channels."""
        if self._omega is None:
            if self.layout == "latlong":
                self._omega = envmap.latlong_solid_angles(self.image.shape[1], self.image.shape[0])
            else:
                self._omega = np.broadcast_to(envmap.cube_solid_angles(self.image.shape[1]), self.image.shape[:3])
        return self._omega

    def directions(self, rows: slice) -> NDArray:
        """Unit directions of texel rows (lat-long rows, or flattened cube rows), rotated."""
        if self.layout == "latlong":
            d = envmap.latlong_directions(self.image.shape[1], self.image.shape[0], rows)
        else:
            size = self.image.shape[1]
            d = envmap.cube_directions(size).reshape(6 * size, size, 3)[rows]
            d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        return envmap.rotate_y(d, self.rotation)

    def directions_at(self, rows: NDArray, columns: NDArray) -> NDArray:
        """Unit directions [n, 3] of the texels at (row, column) of row_image(), rotated."""
        if self.layout == "latlong":
            latitude, longitude = envmap.latlong_angles(self.image.shape[1], self.image.shape[0])
            lat, lon = latitude[rows], longitude[columns]
            d = np.stack([np.sin(lon) * np.cos(lat), np.sin(lat), np.cos(lon) * np.cos(lat)], axis=-1)
        else:
            size = self.image.shape[1]
            d = envmap.cube_directions(size)[rows // size, rows % size, columns]
            d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        return envmap.rotate_y(d.reshape(-1, 3), self.rotation)

    def row_image(self) -> NDArray:
        """The image as [rows, columns, 3]."""
        if self.layout == "latlong":
            return self.image
        size = self.image.shape[1]
        return self.image.reshape(6 * size, size, self.image.shape[-1])

    def row_solid_angles(self) -> NDArray:
        omega = self.solid_angles()
        return omega if self.layout == "latlong" else omega.reshape(6 * self.image.shape[1], -1)

    def row_chunks(self, chunk: int = CHUNK_TEXELS) -> list[slice]:
        """Rows of row_image() in chunks of about `chunk` texels, whole rows each."""
        rows, columns = self.row_image().shape[:2]
        step = max(1, chunk // columns)
        return [slice(start, min(start + step, rows)) for start in range(0, rows, step)]

    def cell_chunks(self, cells: int) -> list[slice]:
        """row_chunks for summing texels into `cells` grid cells: about a texel a cell (2^18 to
        CHUNK_TEXELS texels), a few for workers to share; the same chunks whoever sums them."""
        return self.row_chunks(min(max(cells, 1 << 18), CHUNK_TEXELS))

    def texels_in(self, rows: slice) -> tuple[NDArray, NDArray, NDArray]:
        """(directions [n, 3], solid angles [n], radiance [n, 3]) of the texels of row_image() rows."""
        image = self.row_image()
        return (self.directions(rows).reshape(-1, 3), self.row_solid_angles()[rows].reshape(-1),
                image[rows].reshape(-1, image.shape[-1]))

    def texels(self, chunk: int = CHUNK_TEXELS) -> Iterator[tuple[NDArray, NDArray, NDArray]]:
        """(directions [n, 3], solid angles [n], radiance [n, 3]) in chunks of whole rows (row_chunks)."""
        for rows in self.row_chunks(chunk):
            yield self.texels_in(rows)

    def lookup(self, directions: NDArray) -> NDArray:
        """Bilinear radiance in the given (world) directions."""
        local = envmap.rotate_y(directions, -self.rotation)
        if self.layout == "latlong":
            return envmap.latlong_lookup(self.image, local)
        return envmap.cube_lookup(self.image, local)

    def with_image(self, image: NDArray) -> Environment:
        return Environment(self.layout, image, self.rotation, self._omega)


@dataclass
class Clamped:
    """Values an output got below 0 from a signed source (ringing: pbrtool.io.environments), set
    to 0 where they are written, counted over every array passed to `clamp`."""

    texels: int = 0  # texels with a negative channel
    deepest: float = 0.0  # the most negative value

    def clamp(self, array: NDArray) -> NDArray:
        """The array with its negative values set to 0 (the same array when it has none)."""
        low = float(array.min()) if array.size else 0.0
        if not low < 0.0:
            return array
        self.texels += int((array < 0).any(axis=-1).sum())
        self.deepest = min(self.deepest, low)
        return np.maximum(array, 0.0).astype(array.dtype, copy=False)

    def phrase(self, unit: str = "texels") -> str:
        """What was clamped, in a few words (`unit`: what the arrays hold, plural)."""
        if not self.texels:
            return f"no written {unit[:-1]} came out negative"
        return f"{self.texels} written {unit} came out negative and were clamped to 0 (the deepest {self.deepest:.3g})"


@dataclass
class LightList:
    """Bright texels kept apart and integrated exactly: directions [n, 3], power [n, 3] (radiance x solid angle)."""

    directions: NDArray
    power: NDArray

    @property
    def count(self) -> int:
        return len(self.directions)


def split_bright(environment: Environment, *, contrast: float = 32.0, max_lights: int = 8192
                 ) -> tuple[Environment, LightList]:
    """Texels brighter than `contrast` x the map's mean brightness (at most `max_lights` of the
    brightest) go to a light list; the returned environment has them set to zero, so the two
    parts add up to the input exactly. Brightness is the largest channel's magnitude: this is a
    choice of which texels to integrate exactly, not a color quantity, and a signed map's deep
    ringing beside a sun (pbrtool.io.environments) is as sharp a feature as the sun itself."""
    image = environment.row_image()
    omega = environment.row_solid_angles()
    y = np.maximum(image.max(axis=-1), -image.min(axis=-1)).astype(np.float64)  # (no copy of the whole map)
    mean = float(np.sum(y * omega) / np.sum(omega))
    threshold = contrast * mean
    candidates = np.flatnonzero(y.ravel() > threshold) if mean > 0 else np.empty(0, np.int64)
    if candidates.size > max_lights:
        order = np.argsort(y.ravel()[candidates])[::-1]
        candidates = np.sort(candidates[order[:max_lights]])
    rows, columns = np.unravel_index(candidates, y.shape)
    directions = environment.directions_at(rows, columns)
    power = image[rows, columns].astype(np.float64) * omega[rows, columns][:, None]
    smooth = image.copy()
    smooth[rows, columns] = 0.0
    return environment.with_image(smooth.reshape(environment.image.shape)), LightList(directions, power)


def _scatter(directions: NDArray, weights: NDArray, values: NDArray, size: int,
             accumulator: NDArray, weight_sum: NDArray) -> None:
    """Add texels to every cube cell (of any face) whose cell contains their direction; cells on
    face edges are shared by two faces (three at corners) and collect from both sides."""
    limit = 1.0 + 1.0 / max(size - 1, 1)
    scale = 0.5 * (size - 1)
    cells = 6 * size * size
    for axis in range(3):
        component = directions[:, axis]
        magnitude = np.abs(component)
        others = [k for k in range(3) if k != axis]
        safe = np.where(magnitude > 0, magnitude, 1.0)
        a = directions[:, others[0]] / safe
        b = directions[:, others[1]] / safe
        keep = (magnitude > 0) & (np.abs(a) <= limit) & (np.abs(b) <= limit)
        face = 2 * axis + (component < 0)
        i = np.clip(np.rint((a + 1.0) * scale), 0, size - 1).astype(np.int64)
        j = np.clip(np.rint((b + 1.0) * scale), 0, size - 1).astype(np.int64)
        index = (face * size + j) * size + i
        index = index[keep]
        w = weights[keep]
        weight_sum += np.bincount(index, weights=w, minlength=cells)
        for channel in range(values.shape[1]):
            accumulator[:, channel] += np.bincount(index, weights=w * values[keep, channel], minlength=cells)


def cube_texels(cube: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """(unit directions, solid angles, values) of every texel of an internal cube."""
    size = cube.shape[1]
    d = envmap.unit_cube_directions(size)
    omega = np.broadcast_to(envmap.cube_solid_angles(size), (6, size, size)).reshape(-1)
    return d, omega, cube.reshape(-1, cube.shape[-1])


def _cube_cell_directions(size: int, samples: int, face: int) -> NDArray:
    """samples^2 unit directions spread over each texel's cell of one face: [S, S, samples^2, 3]."""
    offsets = ((np.arange(samples) + 0.5) / samples - 0.5) * (2.0 / max(size - 1, 1))
    c = envmap._face_coordinates(size)
    da, db = np.meshgrid(offsets, offsets)
    a = np.clip(c[None, :, None] + da.ravel()[None, None, :], -1.0, 1.0)  # [1, S(i), s2]
    b = np.clip(c[:, None, None] + db.ravel()[None, None, :], -1.0, 1.0)  # [S(j), 1, s2]
    a, b = np.broadcast_arrays(a, b)
    one = np.ones_like(a)
    axes = [(one, a, b), (-one, a, b), (a, one, b), (a, -one, b), (a, b, one), (a, b, -one)][face]
    d = np.stack(axes, axis=-1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


FaceRunner = Callable[[Callable[[int], NDArray]], Sequence[NDArray]]


def faces_in_order(work: Callable[[int], NDArray]) -> list[NDArray]:
    """work(face) for the six faces, one after the other (the default FaceRunner: any other, such
    as two threads sharing the faces, must return the same six results in face order)."""
    return [work(face) for face in range(6)]


def resample_to_cube(environment: Environment, size: int, each_face: FaceRunner = faces_in_order) -> NDArray:
    """An internal cube [6, S, S, 3] (float32) whose texels average the environment over their
    cells: by summing source texels into cells where the source is at least twice as fine, and by
    supersampled bilinear lookups where it is not (each face alone, by `each_face`)."""
    source_texel = 4.0 * np.pi / environment.texel_count
    cube_texel = 4.0 * np.pi / (6.0 * size * size)
    channels = environment.image.shape[-1]
    if source_texel * 4.0 <= cube_texel:
        cells = 6 * size * size
        accumulator = np.zeros((cells, channels))
        weight_sum = np.zeros(cells)
        for directions, omega, radiance in environment.texels():
            _scatter(directions, omega, radiance.astype(np.float64), size, accumulator, weight_sum)
        empty = weight_sum <= 0.0
        result = accumulator / np.where(empty, 1.0, weight_sum)[:, None]
        if np.any(empty):  # only possible for tiny sources; fall back to a lookup
            centers = cube_texels(np.zeros((6, size, size, 1)))[0][empty]
            result[empty] = environment.lookup(centers)
        return result.reshape(6, size, size, channels).astype(np.float32)
    # the source is at most twice as fine: 2 x 2 to 4 x 4 bilinear samples spread over each cell
    samples = int(np.clip(np.ceil(1.5 * np.sqrt(cube_texel / source_texel)), 2, 4))

    def face_mean(face: int) -> NDArray:
        d = _cube_cell_directions(size, samples, face).reshape(-1, 3)
        return environment.lookup(d).reshape(size, size, samples * samples, channels).mean(axis=2).astype(np.float32)

    return np.stack(each_face(face_mean))

