"""The GGX prefilter as a spherical convolution, summed texel by texel at several resolutions.

With n = v = d the prefilter is P(d) = int L(l) K(d . l) dl / int K dl (DESIGN.md "Prefiltered
environment"), a zonal kernel K(gamma) = D(cos(gamma/2)) <cos gamma>. In the squared chord
u = |d - l|^2 = 2 (1 - cos gamma), where cos^2 theta_h = 1 - u/4, the GGX NDF (Walter et al. 2007,
eq. 33) makes it a rational function, with no square root or arc cosine per texel pair:

    K(u) = (alpha^2 / pi) (1 - u/2) / (alpha^2 + (1 - alpha^2) u/4)^2,   0 <= u <= 2 (0 beyond).

Texels are merged into clusters on cube grids (face F, F/2, ... 4): a cluster has the summed
power (radiance x solid angle) of its texels, placed at their brightness-weighted centroid, so
it has the same first moment as its parts and replacing them by it is an error of second order
in the cluster's size (the monopole of a Barnes-Hut sum).

The kernel is split by distance with a smooth partition of unity, phi_R(u) = 1 for chords up to
R/2, a cubic smoothstep in u down to 0 at chord R:
    K = K phi_R0 + K (phi_R1 - phi_R0) + K (phi_R2 - phi_R1) + ...,   R_s = 2^s R_0.
Band s is summed over clusters a fraction (1 / ratio) of its kernel's scale wide (half its inner
radius; the lobe's width for the first band): every band is summed to about the same relative
accuracy, and coarse bands carry a small share of the lobe (GGX's mass beyond tan theta_h = T is
alpha^2 / (alpha^2 + T^2)). A band's result is as smooth as its kernel, so bands whose inner
radius spans many output texels are evaluated on a coarser cube and read bilinearly.

Every band sums clusters near each direction only: clusters are sorted into cube-grid buckets,
directions into tiles, and each tile gathers the buckets within reach and sums them with one
matrix product. The denominator, int K dl, is summed the same way over the clusters' solid angles.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pbrtool.ibl import envmap
from pbrtool.ibl.environment import Environment, resample_to_cube
from pbrtool.ibl.quadrature import gauss_legendre
from pbrtool.workers import share_work, shared, shared_zeros

__all__ = ["ConvolutionQuality", "ClusterPyramid", "LazyPyramid", "Band", "plan_bands", "lobe_quadrature", "band_mass",
           "band_sum", "convolve", "convolve_many", "prepare_many", "kernel_weights"]

MIN_TEXELS = 6 * 16 * 16  # smaller sources are resampled (area-correctly) to a 16-face cube first
# texel pairs per matrix product: its three float32 scratch arrays are 2 MB each, so that two
# processes' stay in a shared 32 MB L3 cache (with 8 MB ones, --jobs 2 ran 10 % slower)
PAIRS_PER_CHUNK = 1 << 19


@dataclass(frozen=True)
class ConvolutionQuality:
    core: float = 4.0  # the first band reaches core x alpha (chord), or 4 of the finest clusters
    ratio: float = 2.0  # clusters at most 1/ratio of the kernel's scale in their band
    oversample: float = 2.0  # evaluation points across a band's inner taper (half its inner radius)
    tile_factor: float = 0.5  # tile width / band reach
    pair_budget: float = 2e7  # a band uses finer clusters than it needs while it sums fewer pairs than this


# A cluster's error is of second order in its width over the kernel's scale, and a band's error
# counts in proportion to its share of the lobe: bands with less than SHARE of it may use clusters
# coarser by sqrt(SHARE / share), at most COARSER times.
SHARE = 0.1
COARSER = 4.0


# The kernel's kink at the horizon (<cos gamma>) is a scale of its own for the band that holds it.
HORIZON_SCALE = 0.25


def _coarsening(mass: float) -> float:
    return float(np.clip(np.sqrt(SHARE / max(mass, 1e-12)), 1.0, COARSER))


def _cells(directions: NDArray, grid: int) -> NDArray:
    """Cube-grid cell (face, row, column; flattened) of each direction, grid x grid cells a face."""
    face, i, j = envmap.cube_position(directions, grid + 1)  # positions in [0, grid]
    column = np.minimum(i.astype(np.int64), grid - 1)
    row = np.minimum(j.astype(np.int64), grid - 1)
    return (face * grid + row) * grid + column


@functools.cache
def _cell_centers(grid: int) -> NDArray:
    """Unit directions through the centers of a cube grid's cells [6 grid^2, 3] (read-only: cached)."""
    c = (np.arange(grid) + 0.5) / grid * 2.0 - 1.0
    a, b = np.meshgrid(c, c)
    one = np.ones_like(a)
    faces = [(one, a, b), (-one, a, b), (a, one, b), (a, -one, b), (a, b, one), (a, b, -one)]
    d = np.stack([np.stack(f, axis=-1) for f in faces]).reshape(-1, 3)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    d.flags.writeable = False
    return d


@functools.cache
def _cell_centers32(grid: int) -> NDArray:
    d = _cell_centers(grid).astype(np.float32)
    d.flags.writeable = False
    return d


def _cell_radius(grid: int) -> float:
    """An upper bound of the angle from a cell's center to its corners (largest at face centers)."""
    return float(np.arctan(np.sqrt(2.0) / grid) * 1.02)


def _chord_angle(chord: float) -> float:
    return 2.0 * float(np.arcsin(min(chord, 2.0) / 2.0))


@dataclass
class ClusterLevel:
    """The clusters of one cube grid, sorted by bucket: directions [n, 3] and power [n, 4]
    (radiance x solid angle, and solid angle; float32), a bucket grid and each bucket's first index."""

    face: int
    directions: NDArray
    power: NDArray
    bucket_grid: int
    starts: NDArray  # [6 bucket_grid^2 + 1]

    @property
    def width(self) -> float:
        """A cluster's width (chord) at a face center."""
        return 2.0 / self.face


def _merge(cell: NDArray, moment: NDArray, power: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Rows with the same cell summed: (cells, first moments [n, 3], (power, solid angle) [n, 4]),
    for the non-empty cells only (memory in proportion to the texels, not to the grid)."""
    cells, inverse = np.unique(cell, return_inverse=True)
    m = np.stack([np.bincount(inverse, weights=moment[:, k], minlength=len(cells)) for k in range(3)], 1)
    p = np.stack([np.bincount(inverse, weights=power[:, k], minlength=len(cells)) for k in range(power.shape[1])], 1)
    return cells, m, p


DENSE_CELLS = 1 << 23  # grids up to this many cells are summed densely (no sorting), ~450 MB at most


def _texel_weights(environment: Environment, face: int, rows: slice) -> tuple[NDArray, Iterator[NDArray]]:
    """The cell of grid `face` that each texel of rows `rows` falls in, and the texels' weights in
    the seven sums a cell keeps, one array at a time: the first moment (x, y, z: direction x
    brightness), the power (r, g, b: radiance x solid angle) and the solid angle."""
    directions, omega, radiance = environment.texels_in(rows)
    channels = radiance.T.astype(np.float64)  # [3, n]: contiguous channels, for bincount's weights
    peak = np.maximum(np.maximum(channels[0], channels[1]), channels[2])
    brightness = np.maximum(peak, 0.0) * omega + 1e-30 * omega

    def weights() -> Iterator[NDArray]:
        for k in range(3):
            yield directions[:, k] * brightness
        for channel in channels:
            yield channel * omega
        yield omega

    return _cells(directions, face), weights()


def _finest_part(environment: Environment, face: int, rows: slice) -> tuple[NDArray, NDArray, NDArray]:
    """(cells, first moments, (power, solid angle)) of the cells of grid `face` that texel rows
    `rows` of the environment fall in (every texel has a solid angle > 0, so these are the
    non-empty ones)."""
    cell, weights = _texel_weights(environment, face, rows)
    grid_cells = 6 * face * face
    if grid_cells > DENSE_CELLS:
        sums = np.stack(list(weights), axis=1)
        return _merge(cell, sums[:, :3], sums[:, 3:])
    dense = [np.bincount(cell, weights=w, minlength=grid_cells) for w in weights]
    used = np.flatnonzero(dense[6] > 0)
    return used, np.stack([s[used] for s in dense[:3]], axis=1), np.stack([s[used] for s in dense[3:]], axis=1)


def _finest_task(arguments: tuple[int, slice]) -> tuple[NDArray, NDArray, NDArray]:
    face, rows = arguments
    return _finest_part(shared(), face, rows)


def _chunk_sums(environment: Environment, face: int, pool=None):
    """_finest_part of each chunk of texel rows, in row order (summed by `pool`'s workers, forked
    by sharing_pool with this environment, if given)."""
    chunks = environment.cell_chunks(6 * face * face)
    if pool is None:
        return (_finest_part(environment, face, rows) for rows in chunks)
    return pool.imap(_finest_task, [(face, rows) for rows in chunks])


def _finest_clusters(environment: Environment, face: int, pool=None) -> tuple[NDArray, NDArray, NDArray]:
    """(cells, first moments, (power, solid angle)) of the non-empty cells of the finest grid:
    each chunk of texel rows summed alone (in `pool`'s workers, if given), then the chunks' sums
    added in row order, so that the result is the same to the byte whoever sums which chunk."""
    if 6 * face * face > DENSE_CELLS:
        parts = list(_chunk_sums(environment, face, pool))
        cells, moment, power = (np.concatenate(column) for column in zip(*parts, strict=True))
        return _merge(cells, moment, power) if len(parts) > 1 else (cells, moment, power)
    return _nonempty_cells(_dense_finest(environment, face, pool))


def _nonempty_cells(sums: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """(cells, first moments [n, 3], (power, solid angle) [n, 4]) of the cells of dense sums
    ([7, cells], _dense_finest's) that any texel falls in."""
    used = np.flatnonzero(sums[6] > 0)
    return used, sums[:3, used].T, sums[3:, used].T


def _dense_finest(environment: Environment, face: int, pool=None) -> NDArray:
    """_finest_clusters' sums for every cell of the grid, in cell order (zeros where no texel
    falls), channel by channel [7, cells]: the first moment (x, y, z), the power (r, g, b) and the
    solid angle. Each chunk's sums are added to every cell, from 0 (a cell no texel of the chunk
    falls in adds 0): the same bits as adding only each chunk's non-empty cells, which is what the
    workers' chunks give (`pool`)."""
    grid_cells = 6 * face * face
    sums = np.zeros((7, grid_cells))
    if pool is None:
        for rows in environment.cell_chunks(grid_cells):  # memory: one chunk's weights at a time
            cell, weights = _texel_weights(environment, face, rows)
            for total, w in zip(sums, weights, strict=True):
                total += np.bincount(cell, weights=w, minlength=grid_cells)
    else:
        for cells, part_moment, part_power in _chunk_sums(environment, face, pool):
            sums[:3, cells] += part_moment.T
            sums[3:, cells] += part_power.T
    return sums


def _halve(sums: NDArray, face: int) -> NDArray:
    """Dense sums [k, cells] of grid face / 2 from those of grid `face` (an even face): each cell's
    four children added in cell order, from 0, as _merge adds them (the same bits)."""
    half, k = face // 2, sums.shape[0]
    child = sums.reshape(k, 6, half, 2, half, 2)
    return (child[..., 0, :, 0] + child[..., 0, :, 1] + child[..., 1, :, 0] + child[..., 1, :, 1]).reshape(k, -1)


def _dense_level(face: int, sums: NDArray, bucket_ratio: float) -> ClusterLevel:
    """_level of a grid's dense sums ([7, cells] in cell order, as _dense_finest's; the empty cells
    dropped). Where the bucket grid divides the face, each bucket is a block of whole cells and a
    cell's centroid lies in the cell, so the clusters are put in bucket order by moving blocks, with
    no sort: the order _level's stable sort gives (bucket, then cell)."""
    grid = max(1, int(round(face / bucket_ratio)))
    if face % grid:
        return _level(face, *_nonempty_cells(sums)[1:], bucket_ratio)
    side = face // grid
    sums = sums.reshape(7, 6, grid, side, grid, side).transpose(0, 1, 2, 4, 3, 5).reshape(7, -1)  # by bucket
    norm = np.sqrt(sums[0] * sums[0] + sums[1] * sums[1] + sums[2] * sums[2])  # (as np.linalg.norm)
    nonempty = norm > 0
    used = np.flatnonzero(nonempty)
    starts = np.concatenate([[0], np.cumsum(nonempty.reshape(6 * grid * grid, side * side).sum(axis=1))])
    directions = np.empty((len(used), 3), np.float32)
    power = np.empty((len(used), 4), np.float32)
    norm = norm[used]
    scale = _power_scale(float(sums[3:6].max()))  # (empty cells add 0s, which leave the choice alone)
    for k in range(3):  # column by column: the same bits as the division and cast of whole arrays
        np.divide(sums[k, used], norm, out=directions[:, k])
    for k in range(4):
        power[:, k] = sums[3 + k, used] * scale if scale != 1.0 else sums[3 + k, used]
    return ClusterLevel(face, directions, power, grid, starts)


def source_face(environment: Environment) -> int:
    """The power-of-two face whose cube cells are no larger than the environment's texels."""
    face = 4
    while 6 * face * face < environment.texel_count:
        face *= 2
    return face


def _parent_cells(cells: NDArray, face: int) -> NDArray:
    """The cell of grid face/2 that holds each of the given cells of grid `face`."""
    f, rest = np.divmod(cells, face * face)
    row, column = np.divmod(rest, face)
    half = face // 2
    return (f * half + row // 2) * half + column // 2


@dataclass
class ClusterPyramid:
    """Cluster levels, finest first (see the module docstring)."""

    levels: list[ClusterLevel]

    @classmethod
    def build(cls, environment: Environment, finest: int | None = None, bucket_ratio: float = 4.0) -> ClusterPyramid:
        """Clusters of the environment's texels on cube grids of face `finest` (default: the power of
        two whose cells are no larger than the source's texels) down to 4: the finest binned from
        the texels, each coarser one merged from the one finer."""
        lazy = LazyPyramid(environment, finest, bucket_ratio)
        lazy.level(lazy.faces[0])
        return cls([lazy.built[face] for face in lazy.faces])

    @property
    def faces(self) -> list[int]:
        return [level.face for level in self.levels]

    @property
    def finest_width(self) -> float:
        return self.levels[0].width

    def level(self, face: int) -> ClusterLevel:
        return self.levels[self.faces.index(face)]

    def level_for(self, width: float) -> ClusterLevel:
        """The coarsest level whose clusters are at most `width` wide (the finest if none is)."""
        return self.level(_face_for(self.faces, width))


def _face_for(faces: list[int], width: float) -> int:
    """The coarsest of `faces` (finest first) whose clusters (2 / face wide) are at most `width` wide."""
    choice = faces[0]
    for face in faces:
        if 2.0 / face <= width * 1.0001:
            choice = face
    return choice


class LazyPyramid:
    """The levels of ClusterPyramid.build(environment, finest), each built when first asked for: a
    prefilter whose lobes never use the finest clusters does not sum them. A level asked for is
    binned from the texels, and the coarser levels not yet built are merged from it; a finer level
    asked for later is binned from the texels too. The same requests give the same levels."""

    def __init__(self, environment: Environment, finest: int | None = None, bucket_ratio: float = 4.0):
        if environment.texel_count < MIN_TEXELS:  # a texel is a point only when it is small
            environment = Environment("cube", resample_to_cube(environment, 16))
            self.resampled = True
        else:
            self.resampled = False
        self.environment = environment
        self.bucket_ratio = bucket_ratio
        face = finest or source_face(environment)
        self.faces = [face]
        while face > 4:
            face //= 2
            self.faces.append(face)
        self.built: dict[int, ClusterLevel] = {}
        self.pool = None  # a sharing_pool's workers forked with the environment, while set

    @property
    def finest_width(self) -> float:
        return 2.0 / self.faces[0]

    def level(self, face: int) -> ClusterLevel:
        if face not in self.built:
            pool = None if self.resampled else self.pool  # the workers hold the original, not the cube
            if 6 * face * face <= DENSE_CELLS and face & (face - 1) == 0:  # every cell, halved down to 4
                self._build_dense(face, _dense_finest(self.environment, face, pool))
            else:
                self._build_sparse(face, *_finest_clusters(self.environment, face, pool))
        return self.built[face]

    def _build_dense(self, face: int, sums: NDArray) -> None:
        """Level `face` and the coarser ones not built yet, from every cell's sums (_dense_finest's;
        no sorting)."""
        grid = face
        while True:
            self.built.setdefault(grid, _dense_level(grid, sums, self.bucket_ratio))
            if grid <= 4 or grid // 2 in self.built:
                return
            sums = _halve(sums, grid)
            grid //= 2

    def _build_sparse(self, face: int, cells: NDArray, moment: NDArray, power: NDArray) -> None:
        """The same from the non-empty cells' sums: grids too large to hold whole, or not halving to 4."""
        grid = face
        while True:
            self.built.setdefault(grid, _level(grid, moment, power, self.bucket_ratio))
            if grid <= 4 or grid // 2 in self.built:
                return
            cells, moment, power = _merge(_parent_cells(cells, grid), moment, power)
            grid //= 2

    def level_for(self, width: float) -> ClusterLevel:
        return self.level(_face_for(self.faces, width))

    @property
    def finest_built(self) -> ClusterLevel | None:
        return self.built[max(self.built)] if self.built else None


def _level(face: int, moment: NDArray, power: NDArray, bucket_ratio: float) -> ClusterLevel:
    """Non-empty cells as clusters at their centroids, sorted into buckets ~bucket_ratio cells wide."""
    norm = np.linalg.norm(moment, axis=1)
    used = norm > 0
    directions = moment[used] / norm[used, None]
    grid = max(1, int(round(face / bucket_ratio)))
    bucket = _cells(directions, grid)
    order = np.argsort(bucket, kind="stable")
    starts = np.concatenate([[0], np.cumsum(np.bincount(bucket, minlength=6 * grid * grid))])
    return ClusterLevel(face, directions[order].astype(np.float32), _float32_power(power[used][order]), grid, starts)


def _power_scale(peak: float) -> float:
    """The power of two _float32_power scales by, for the largest power `peak` (1 up to 2^64)."""
    return 2.0 ** (64 - np.ceil(np.log2(peak))) if peak > 2.0**64 else 1.0


def _float32_power(power: NDArray) -> NDArray:
    """(power, solid angle) in float32, all four columns scaled by one power of two when the largest
    power passes 2^64 (inputs near float32's maximum), so that kernel weights (up to 1/alpha^4) times
    power, summed, stay finite in float32. P is their ratio, which the common factor leaves exact."""
    scale = _power_scale(float(np.max(power[:, :3])) if power.size else 0.0)
    return (power * scale if scale != 1.0 else power).astype(np.float32)


@dataclass(frozen=True)
class Band:
    """One distance band: chords from inner / 2 (weight rising) to outer (falling to 0)."""

    clusters: ClusterLevel
    inner: float  # 0 for the first band
    outer: float  # 2 for the last band (no outer taper: the kernel ends at 90 degrees)
    face: int = 0  # the edge-sampled cube it is evaluated on (0: the output's directions)


def lobe_quadrature(alpha: float, nodes: int = 256) -> tuple[NDArray, NDArray]:
    """Gauss-Legendre nodes of the lobe over l in GGX's importance variable z (tan theta_h =
    alpha tan z, the NDF's mass sin 2z dz dphi): (d . l = cos 2 theta_h, weights), the weights
    summing to int K dl = 4 int_0^{z_max} cos(2 theta_h) sin(2z) dz (z_max: theta_h = pi/4)."""
    z_max = np.arctan2(1.0, alpha)
    x, w = gauss_legendre(nodes)
    z = 0.5 * z_max * (x + 1.0)
    cosine = np.cos(2.0 * np.arctan2(alpha * np.sin(z), np.cos(z)))
    return cosine, 2.0 * z_max * w * cosine * np.sin(2.0 * z)


def band_mass(alpha: float, inner: float, outer: float, nodes: int = 256) -> float:
    """The band's share of the lobe, int K (phi_outer - phi_inner) / int K (lobe_quadrature)."""
    cosine, density = lobe_quadrature(alpha, nodes)
    weight = np.ones_like(cosine) if outer >= 2.0 else _taper(cosine, outer)
    if inner > 0:
        weight = weight - _taper(cosine, inner)
    return float(np.sum(density * weight) / np.sum(density))


def plan_bands(alpha: float, pyramid: ClusterPyramid | LazyPyramid, quality: ConvolutionQuality,
               spacing: float) -> list[Band]:
    """Bands from R_0 = max(core x alpha, 4 finest cluster widths) doubling up to chord 2, for an
    output whose texels are `spacing` apart. Each band's clusters are 1/ratio of its kernel's
    scale, coarser for small shares of the lobe (SHARE), and finer while that costs fewer than
    pair_budget texel pairs (then it is nearly free)."""
    outer = max(quality.core * alpha, 4.0 * pyramid.finest_width)
    inner = 0.0
    bands = []
    output_points = 6.0 * (2.0 / spacing + 1.0) ** 2
    while True:
        last = outer >= np.sqrt(2.0)  # the kernel is 0 beyond 90 degrees (chord sqrt 2)
        band_outer = 2.0 if last else outer
        scale = 0.5 * inner if inner > 0 else min(alpha, 0.5 * outer)
        if last:
            scale = min(scale, HORIZON_SCALE)
        coarsening = _coarsening(band_mass(alpha, inner, band_outer))
        face = _evaluation_face(inner, quality, spacing)
        points = 6.0 * face * face if face else output_points
        level = pyramid.level_for(scale / quality.ratio * coarsening)
        area = min(band_outer, 2.0) ** 2 / 4.0
        for finer_face in pyramid.faces[:pyramid.faces.index(level.face)][::-1]:
            # a finer level has at least as many clusters: no need to build it to know it is too many
            if points * len(level.power) * area > quality.pair_budget:
                break
            finer = pyramid.level(finer_face)
            if points * len(finer.power) * area > quality.pair_budget:
                break
            level = finer
        bands.append(Band(level, inner, band_outer, face))
        if last:
            return bands
        inner, outer = outer, 2.0 * outer


def _taper(cosines: NDArray, radius: float) -> NDArray:
    """phi_R: 1 for chord <= R/2, a cubic smoothstep in u = 2 - 2 cos down to 0 at chord R."""
    u0, u1 = 0.25 * radius * radius, radius * radius
    scale = 2.0 / (u1 - u0)
    t = cosines * np.float32(scale)
    t += np.float32((u1 - 2.0) / (u1 - u0))
    np.clip(t, 0.0, 1.0, out=t)
    smooth = t * t
    t *= -2.0
    t += 3.0
    smooth *= t
    return smooth


def kernel_weights(cosines: NDArray, alpha: float, inner: float = 0.0, outer: float = 2.0) -> NDArray:
    """K (phi_outer - phi_inner) / (alpha^2 / pi) for the cosines of pairs (the array is overwritten).
    With u = 2 - 2c: alpha^2 + (1 - alpha^2) u/4 = A - B c, A = (1 + alpha^2)/2, B = (1 - alpha^2)/2."""
    a2 = alpha * alpha
    taper = None
    if outer < 2.0:
        taper = _taper(cosines, outer)
        if inner > 0:
            taper -= _taper(cosines, inner)
    elif inner > 0:
        taper = _taper(cosines, inner)
        taper -= 1.0
        taper *= -1.0
    denominator = cosines * np.float32(-0.5 * (1.0 - a2))
    denominator += np.float32(0.5 * (1.0 + a2))
    denominator *= denominator
    weight = np.maximum(cosines, 0.0, out=cosines)
    weight /= denominator
    if taper is not None:
        weight *= taper
    return weight


def _gather(clusters: ClusterLevel, buckets: NDArray) -> NDArray:
    """Indices of the clusters in the given buckets, in one vectorized step."""
    starts = clusters.starts[buckets]
    counts = clusters.starts[buckets + 1] - starts
    total = int(counts.sum())
    shift = np.repeat(starts - (np.cumsum(counts) - counts), counts)
    return np.arange(total) + shift


TABLE_ENTRIES = 1 << 12


@dataclass(frozen=True)
class KernelTable:
    """K (phi_outer - phi_inner) / (alpha^2 / pi) tabulated in the cosine over [low, 1], each entry
    the value at its bin's middle. The bins, 1/4096 of the band's range (16 kB, so the table stays
    in the first-level cache), are far finer than any scale of the kernel. The lookup's index
    (c - low) x scale comes out of the matrix product itself, with directions (d, 1) and
    (scale l, -low scale): a lookup is then 3 array passes where the formula takes ~20."""

    low: float
    scale: float
    values: NDArray  # float32 [TABLE_ENTRIES + 2]: entry N repeats N - 1 (c = 1), entry N + 1 is 0 (c < low)

    @classmethod
    def build(cls, alpha: float, inner: float, outer: float) -> KernelTable:
        low = max(1.0 - 0.5 * min(outer, 2.0) ** 2, 0.0)  # the kernel is 0 below the horizon
        scale = TABLE_ENTRIES / (1.0 - low)
        middles = (low + (np.arange(TABLE_ENTRIES) + 0.5) / scale).astype(np.float32)
        values = kernel_weights(middles, alpha, inner, outer)
        return cls(low, scale, np.concatenate([values, values[-1:], [0.0]]).astype(np.float32))

    def scaled(self, directions: NDArray) -> NDArray:
        """(scale l, -low scale) [n, 4] float32 for cluster directions l."""
        return np.concatenate([directions * self.scale, np.full((len(directions), 1), -self.low * self.scale)],
                              axis=1).astype(np.float32)

    def lookup(self, positions: NDArray, entries: NDArray | None = None, out: NDArray | None = None) -> NDArray:
        """Weights at table positions (c - low) x scale (the array is overwritten; `entries`, int32,
        and `out`, float32, shaped like it, are scratch arrays to reuse)."""
        np.clip(positions, -1.0, TABLE_ENTRIES, out=positions)
        if entries is None:
            entries = np.empty(positions.shape, np.int32)
        np.copyto(entries, positions, casting="unsafe")  # truncation, as astype
        return np.take(self.values, entries, out=out, mode="wrap")  # -1 reads the last entry, 0


_BUFFERS: dict[tuple[str, int], NDArray] = {}


def _buffer(name: str, dtype, shape: tuple[int, int]) -> NDArray:
    """A reused scratch array (one per name and process): fresh large temporaries are page-faulted
    in afresh at every chunk, which costs as much system time as the arithmetic."""
    size = shape[0] * shape[1]
    key = (name, np.dtype(dtype).num)
    if key not in _BUFFERS or _BUFFERS[key].size < size:
        _BUFFERS[key] = np.empty(max(size, PAIRS_PER_CHUNK), dtype)
    return _BUFFERS[key][:size].reshape(shape)


def _tile_sum(directions: NDArray, rows: NDArray, index: NDArray, table: KernelTable, scaled: NDArray,
              power: NDArray) -> NDArray:
    total = np.zeros((len(rows), power.shape[1]))
    step = max(1, PAIRS_PER_CHUNK // len(rows))
    points = np.take(directions, rows, axis=0)
    for start in range(0, index.size, step):
        part = index[start:start + step]
        shape = (len(rows), len(part))
        positions = np.matmul(points, np.take(scaled, part, axis=0).T, out=_buffer("positions", np.float32, shape))
        weights = table.lookup(positions, _buffer("entries", np.int32, shape), _buffer("weights", np.float32, shape))
        total += weights @ np.take(power, part, axis=0)
    return total


def _near_buckets(tile_grid: int, bucket_grid: int, reach: float, tiles: NDArray) -> list[NDArray]:
    """For each of the given tiles, the buckets whose centers are within `reach` (radians) of its
    center: one matrix-vector product a tile, so that a tile's buckets are the same whichever
    tiles it is computed with (a matrix product's rounding may depend on the batch's shape)."""
    centers = _cell_centers32(tile_grid)[tiles]
    buckets = _cell_centers32(bucket_grid)
    threshold = np.float32(np.cos(min(reach, np.pi)))
    return [np.flatnonzero(buckets @ center >= threshold) for center in centers]


PARALLEL_MIN_TILES = 64  # bands with fewer tiles in all are summed in this process: workers would cost more
PIECES_PER_JOB = 4  # each band's tiles are split into this many pieces a worker


@dataclass(frozen=True)
class _BandSetup:
    """What summing one band's tiles needs: evaluation points (d, 1) in float32 sorted into tiles,
    the band's clusters, and its kernel table."""

    points: NDArray  # [n, 4] float32
    order: NDArray  # points by tile
    tile_starts: NDArray  # [6 tile_grid^2 + 1]
    tile_grid: int
    reach: float
    clusters: ClusterLevel
    table: KernelTable
    scaled: NDArray
    todo: NDArray  # the non-empty tiles

    @classmethod
    def of(cls, points: NDArray, directions: NDArray, alpha: float, band: Band, tile_grid: int) -> _BandSetup:
        tiles = _cells(directions, tile_grid)
        order = np.argsort(tiles, kind="stable")
        tile_starts = np.concatenate([[0], np.cumsum(np.bincount(tiles, minlength=6 * tile_grid ** 2))])
        reach = _chord_angle(band.outer) + _cell_radius(tile_grid) + _cell_radius(band.clusters.bucket_grid)
        table = KernelTable.build(alpha, band.inner, band.outer)
        todo = np.flatnonzero(tile_starts[1:] > tile_starts[:-1])
        return cls(points, order, tile_starts, tile_grid, reach, band.clusters, table,
                   table.scaled(band.clusters.directions), todo)


def _points(directions: NDArray) -> NDArray:
    return np.concatenate([directions, np.ones((len(directions), 1))], axis=1).astype(np.float32)


def _tiles_sum(setup: _BandSetup, tiles: NDArray) -> tuple[NDArray, NDArray]:
    """(rows, sums) of the band's `tiles` that have clusters within reach, all in two arrays (one
    pair a task to send back, not one a tile)."""
    rows_parts, sums_parts = [], []
    clusters = setup.clusters
    for tile, buckets in zip(tiles, _near_buckets(setup.tile_grid, clusters.bucket_grid, setup.reach, tiles)):
        rows = setup.order[setup.tile_starts[tile]:setup.tile_starts[tile + 1]]
        index = _gather(clusters, buckets)
        if index.size:
            rows_parts.append(rows)
            sums_parts.append(_tile_sum(setup.points, rows, index, setup.table, setup.scaled, clusters.power))
    if not rows_parts:
        return np.empty(0, np.int64), np.empty((0, 4))
    return np.concatenate(rows_parts), np.concatenate(sums_parts)


def _sum_bands(setups: list[_BandSetup], jobs: int,
               done: Callable[[int, NDArray], None] | None = None) -> list[NDArray]:
    """Each band's sums [n, 4], band after band (`done(band, sums)` as each is complete). With jobs > 1
    the bands' tiles are summed by this process and jobs - 1 forked ones, each taking the next
    piece as it is free (pbrtool.workers.share_work), into arrays they share; a tile's sums are the
    same whoever computes them, so the result is the same to the byte."""
    done = done or (lambda band, sums: None)
    if jobs > 1 and sum(len(setup.todo) for setup in setups) >= PARALLEL_MIN_TILES:
        tasks = [(band, piece) for band, setup in enumerate(setups)
                 for piece in np.array_split(setup.todo, PIECES_PER_JOB * jobs) if piece.size]
        out = [shared_zeros((len(setup.order), 4)) for setup in setups]
        left = [0] * len(setups)
        for band, _ in tasks:
            left[band] += 1
        for band, count in enumerate(left):
            if count == 0:
                done(band, out[band])

        def work(index: int) -> None:
            band, tiles = tasks[index]
            rows, sums = _tiles_sum(setups[band], tiles)
            out[band][rows] = sums

        def finished(index: int) -> None:
            band = tasks[index][0]
            left[band] -= 1
            if left[band] == 0:
                done(band, out[band])

        share_work(len(tasks), work, jobs, finished)
    else:
        out = [np.zeros((len(setup.order), 4)) for setup in setups]
        for band, setup in enumerate(setups):
            rows, sums = _tiles_sum(setup, setup.todo)
            out[band][rows] = sums
            done(band, out[band])
    return out


def band_sum(directions: NDArray, alpha: float, band: Band, tile_grid: int, jobs: int = 1) -> NDArray:
    """sum over the band's clusters of (power, solid angle) x K (phi_outer - phi_inner) / (alpha^2 / pi): [n, 4].
    With jobs > 1 the tiles are summed in that many forked processes (the same bytes)."""
    return _sum_bands([_BandSetup.of(_points(directions), directions, alpha, band, tile_grid)], jobs)[0]


def _tile_grid(band: Band, spacing: float, tile_factor: float) -> int:
    """Tiles about tile_factor x the band's reach wide (and a few evaluation points)."""
    width = max(tile_factor * _chord_angle(band.outer), 3.0 * spacing)
    return int(np.clip(round(np.sqrt(2.0) / width), 1, 256))


def _evaluation_face(inner: float, quality: ConvolutionQuality, spacing: float) -> int:
    """Face of the edge-sampled cube a band is evaluated on, or 0 for the output's own directions.
    A grid is used when its spacing may be at least twice the output's (the band's inner taper,
    half its inner radius, spans `oversample` grid steps or more); it is then the finest such
    grid: a quarter of the output's points or fewer, as accurate as that allows."""
    if inner <= 0 or 0.5 * inner / quality.oversample < 1.9 * spacing:
        return 0
    face = 4
    while 2.0 / (2 * face) >= 1.9 * spacing and face < 4096:
        face *= 2
    return face + 1


def convolve(directions: NDArray, alpha: float, pyramid: ClusterPyramid | LazyPyramid, quality: ConvolutionQuality,
             spacing: float, jobs: int = 1, bands: list[Band] | None = None) -> NDArray:
    """P(d) [n, 3] at unit directions, for an output whose texels are `spacing` apart (chord):
    bands smoother than that are evaluated on coarser cubes and read bilinearly, the same way
    whether the directions are the output's texels or any others. The denominator is the same
    sum over solid angles, so a constant map stays constant to rounding and lobes narrower than
    a texel stay normalized, as in the reference. `bands`: plan_bands' plan, if made already."""
    bands = bands if bands is not None else plan_bands(alpha, pyramid, quality, spacing)
    return convolve_many([(directions, alpha, spacing, bands)], quality, jobs)[0]


def prepare_many(requests: list[tuple[NDArray, float, float, list[Band]]],
                 quality: ConvolutionQuality) -> list[list[_BandSetup]]:
    """What convolve_many sums for each request: its bands' evaluation points sorted into tiles
    and their kernel tables (made beforehand where a core is free meanwhile)."""
    return [_band_setups(directions, alpha, spacing, bands, quality) for directions, alpha, spacing, bands in requests]


def convolve_many(requests: list[tuple[NDArray, float, float, list[Band]]], quality: ConvolutionQuality,
                  jobs: int = 1, done: Callable[[int], None] | None = None,
                  prepared: list[list[_BandSetup]] | None = None) -> list[NDArray]:
    """convolve() for each (directions, alpha, spacing, planned bands), every band of every
    request summed at once (shared by jobs processes with jobs > 1: no core waits for a level's
    last tile, and small levels are shared too); the same values as one call each.
    `done(i)` is called as request i's sums are all in (requests are summed in order).
    `prepared`: prepare_many(requests, quality), if made already."""
    groups = prepared if prepared is not None else prepare_many(requests, quality)
    owner = [i for i, group in enumerate(groups) for _ in group]
    first = np.cumsum([0] + [len(group) for group in groups])
    left = [len(group) for group in groups]
    out: list[NDArray | None] = [None] * len(requests)
    sums: list[NDArray | None] = [None] * len(owner)

    def band_done(band: int, part: NDArray) -> None:
        """A request whose bands are all in is put together at once, while the workers sum the others."""
        sums[band] = part
        i = owner[band]
        left[i] -= 1
        if left[i]:
            return
        directions, _, _, bands = requests[i]
        total = np.zeros((len(directions), 4))
        for band_index, band_plan in enumerate(bands, start=first[i]):
            part, sums[band_index] = sums[band_index], None
            if band_plan.face:
                total += envmap.cube_lookup(part.reshape(6, band_plan.face, band_plan.face, 4), directions)
            else:
                total += part
        out[i] = total[:, :3] / np.maximum(total[:, 3:], 1e-300)
        if done is not None:
            done(i)

    _sum_bands([setup for group in groups for setup in group], jobs, band_done)
    return out


def _band_setups(directions: NDArray, alpha: float, spacing: float, bands: list[Band],
                 quality: ConvolutionQuality) -> list[_BandSetup]:
    setups = []
    output_points = None
    for band in bands:
        if band.face:
            grid_points = envmap.unit_cube_directions(band.face)
            grid = _tile_grid(band, 2.0 / (band.face - 1), quality.tile_factor)
            setups.append(_BandSetup.of(_points(grid_points), grid_points, alpha, band, grid))
        else:
            output_points = _points(directions) if output_points is None else output_points
            grid = _tile_grid(band, spacing, quality.tile_factor)
            setups.append(_BandSetup.of(output_points, directions, alpha, band, grid))
    return setups
