"""GGX prefiltered environments for split-sum image-based lighting (DESIGN.md "Prefiltered
environment"; Filament.md "Pre-filtering the environment map"; Karis 2013).

With n = v = d, level k stores
    P_k(d) = int L(l) D(h) <d.l> dl / int D(h) <d.l> dl,   h = normalize(d + l),  alpha = r_k^2.
The weight depends only on the angle gamma between d and l: K(gamma) = D(cos(gamma/2)) <cos gamma>,
a zonal kernel, so P_k is a spherical convolution. It is summed texel by texel over clusters of
the source at several resolutions, band by band in distance (pbrtool.ibl.convolution): the sharp
core of the lobe over the source's own texels, the broad tail over merged clusters that keep
their parts' first moment. No sampling and no filtered pyramid: the error is that of the
clusters' second moments and of the bands' evaluation grids, set by the quality.

The denominator is the same sum over the texels' solid angles, as the reference sums it: a
constant map stays constant to rounding, and lobes narrower than a texel stay normalized.
Geometry and sums are float64 where they accumulate; texel pairs are float32.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pbrtool.ibl import envmap
from pbrtool.ibl.convolution import (
    ClusterPyramid,
    ConvolutionQuality,
    LazyPyramid,
    convolve,
    convolve_many,
    lobe_quadrature,
    plan_bands,
    prepare_many,
    source_face,
)
from pbrtool.ibl.environment import Environment, FaceRunner, faces_in_order, resample_to_cube
from pbrtool.ibl.gpu_cube import area_average, area_chunks, area_part, face_directions, sums_texels
from pbrtool.ibl.irradiance import sh_irradiance
from pbrtool.ibl.levels import levels_read, lod_for  # noqa: F401  (re-exported)
from pbrtool.shading.brdf import d_ggx
from pbrtool.workers import shared, sharing_pool

__all__ = [
    "level_roughness",
    "lod_for",
    "levels_read",
    "ggx_lobe",
    "lobe_normalization",
    "QUALITIES",
    "PrefilterQuality",
    "level_spacing",
    "prefilter_directions",
    "prefilter_levels",
    "finest_face",
    "Prefiltered",
]

# draft / default / high: measured on the captured OpenEXR maps in benchmarks/prefilter_accuracy.py
QUALITIES = {
    "draft": ConvolutionQuality(core=4.0, ratio=1.0, oversample=1.0, pair_budget=5e6),
    "default": ConvolutionQuality(core=4.0, ratio=2.0, oversample=2.0, pair_budget=2e7),
    "high": ConvolutionQuality(core=6.0, ratio=5.0, oversample=6.0, pair_budget=1e8),
}


def level_roughness(levels: int) -> NDArray:
    """Perceptual roughness of each level, r_k = 1 - sqrt(1 - k/(L-1)) (inverse of Filament's
    lod = (L-1) r (2-r)); level 0 is the mirror, level L-1 roughness 1."""
    if levels < 2:
        return np.zeros(max(levels, 1))
    k = np.arange(levels, dtype=np.float64)
    return 1.0 - np.sqrt(np.maximum(1.0 - k / (levels - 1), 0.0))


def ggx_lobe(cos_gamma: NDArray, alpha: float) -> NDArray:
    """K = D(h) <d.l> with n = v = d: cos theta_h = sqrt((1 + cos gamma)/2) (DESIGN.md; Karis 2013)."""
    cos_gamma = np.clip(cos_gamma, -1.0, 1.0)
    cos2 = 0.5 * (1.0 + cos_gamma)
    return d_ggx(np.sqrt(cos2), alpha, 0.5 * (1.0 - cos_gamma)) * np.maximum(cos_gamma, 0.0)


def lobe_normalization(alpha: float, nodes: int = 512) -> float:
    """int K dl, by Gauss-Legendre in GGX's importance variable (pbrtool.ibl.convolution.lobe_quadrature)."""
    return float(np.sum(lobe_quadrature(alpha, nodes)[1]))


@dataclass(frozen=True)
class PrefilterQuality:
    """Which preset of the convolution (QUALITIES), and the finest clusters' face (None: as fine
    as the source's texels)."""

    name: str = "default"
    finest: int | None = None

    @property
    def convolution(self) -> ConvolutionQuality:
        return QUALITIES[self.name]


@dataclass
class Prefiltered:
    roughness: NDArray  # per level
    levels: list[NDArray | None]  # internal cubes [6, w_k, w_k, 3] or lat-long [2 w_k, 4 w_k, 3], float32
    clusters: int  # clusters of the finest level (about the source's texel count)
    sh: NDArray | None = None  # [9, 3] irradiance SH, when asked for


def level_spacing(layout: str, w: int) -> float:
    """Chord between neighbouring texels of a level of face w (at a face's or the equator's middle)."""
    if layout == "latlong":
        return np.pi / max(2 * w - 1, 1)
    return 2.0 / max(w - 1 if layout == "cube" else w, 1)


def prefilter_directions(directions: NDArray, alpha: float, pyramid: ClusterPyramid, quality: PrefilterQuality,
                         spacing: float, jobs: int = 1) -> NDArray:
    """P(d) [n, 3] at unit directions, computed as for a level whose texels are `spacing` apart:
    the values a level's texels get, at any directions (this is what the benchmark measures)."""
    return convolve(directions, alpha, pyramid, quality.convolution, spacing, jobs)


def _level_directions(layout: str, w: int, mirror: bool) -> tuple[tuple[int, ...], NDArray]:
    """Output shape (without channels) and unit directions of one level's texels."""
    if layout == "gpu":
        return (6, w, w), face_directions(w, mirror).reshape(-1, 3)
    if layout == "cube":
        return (6, w, w), envmap.unit_cube_directions(w)
    d = envmap.latlong_directions(4 * w, 2 * w).reshape(-1, 3)
    return (2 * w, 4 * w), d / np.linalg.norm(d, axis=-1, keepdims=True)


def _mirror_level(environment: Environment, layout: str, w: int, d: NDArray, shape, mirror: bool,
                  each_face: FaceRunner = faces_in_order):
    """Level 0: the environment itself, averaged over each output texel's cell (where that takes
    supersampled lookups, face by face through `each_face`)."""
    if layout == "gpu":
        return area_average(environment, w, mirror, each_face=each_face)
    if layout == "cube":
        return resample_to_cube(environment, w, each_face)
    return envmap.cube_lookup(resample_to_cube(environment, w, each_face), d).reshape(*shape, 3).astype(np.float32)


# maps with more texels have them summed in pieces by the workers; below it, moving the pieces'
# sums between processes costs what sharing the work gains (measured on 2048 x 1024: no faster)
PARALLEL_TEXELS = 1 << 22


def _area_task(arguments: tuple[int, bool, slice]):
    """area_part of a chunk of texel rows, in a worker of a sharing_pool forked with the environment."""
    size, mirror, rows = arguments
    return area_part(shared(), size, mirror, rows)


def _level_zero(environment: Environment, layout: str, face: int, mirror: bool,
                each_face: FaceRunner = faces_in_order) -> NDArray:
    shape, d = _level_directions(layout, face, mirror)
    return _mirror_level(environment, layout, face, d, shape, mirror, each_face)


def _mirror_task(arguments: tuple[str, int, bool]) -> NDArray:
    """Level 0, in a worker of a sharing_pool forked with the environment."""
    return _level_zero(shared(), *arguments)


class _SharedFaces:
    """A FaceRunner for two threads: the six faces of a supersampled level 0, taken one at a time
    by the thread that makes level 0 and, once its plan is done, by the planning thread (help);
    put back in face order, so the level is the same to the byte whoever made which face. An
    error in either thread's face stops both: the other takes no more faces."""

    def __init__(self, condition):
        self._changed = condition
        self._work: Callable[[int], NDArray] | None = None
        self._next = 0
        self._made: dict[int, NDArray] = {}
        self._error: BaseException | None = None

    def __call__(self, work: Callable[[int], NDArray]) -> list[NDArray]:
        """The level-0 thread's run: every face, with the planning thread's help once it comes."""
        with self._changed:
            self._work = work
        self._take()
        with self._changed:
            while len(self._made) < 6 and self._error is None:
                self._changed.wait()  # for a face the planning thread is making
            if self._error is not None:
                raise self._error
            return [self._made[face] for face in range(6)]

    def help(self) -> None:
        """The planning thread, its plan done: the faces not yet taken, if level 0 has any."""
        self._take()

    def _take(self) -> None:
        while True:
            with self._changed:
                if self._work is None or self._error is not None or self._next >= 6:
                    return
                face, work = self._next, self._work
                self._next += 1
            try:
                result = work(face)
            except BaseException as error:
                with self._changed:
                    self._error = error
                    self._changed.notify_all()
                raise
            with self._changed:
                self._made[face] = result
                self._changed.notify_all()


def _plan_beside_a_thread(environment: Environment, plan: Callable[[], None], zero: bool, sh: bool, layout: str,
                          face: int, mirror: bool) -> tuple[NDArray | None, NDArray | None]:
    """plan(), with level 0 (if `zero`) and the SH (if `sh`) made on a thread meanwhile: NumPy lets
    go of the interpreter's lock in their array passes, so the two run on two cores without a
    fork, whose copy-on-write page faults slowed this process's sums (measured on KernerEnv at
    2048 x 1024: 0.34-0.38 s for the pair against 0.41-0.44 s with a forked worker, 0.49-0.56 s
    one after the other). Where level 0 takes supersampled lookups (faces as fine as the map's
    texels: 512 from 2048 x 1024, three times the plan's time), this thread makes its remaining
    faces too once the plan is done (_SharedFaces). (level 0, SH), None where not made here."""
    import threading  # noqa: PLC0415 - only where jobs > 1

    made: dict[str, object] = {}
    faces = _SharedFaces(threading.Condition())

    def beside() -> None:
        try:
            made["level"] = _level_zero(environment, layout, face, mirror, faces) if zero else None
            made["sh"] = sh_irradiance(environment) if sh else None
        except BaseException as error:  # noqa: BLE001 - raised by the caller's thread
            made["error"] = error

    thread = threading.Thread(target=beside, name="level 0 and SH")
    thread.start()
    try:
        plan()
        faces.help()
    finally:  # (an interrupted plan waits for the thread: a few tenths of a second at most)
        thread.join()
    if "error" in made:
        raise made["error"]
    return made["level"], made["sh"]


def _plan_beside_workers(environment: Environment, pyramid: LazyPyramid, plan: Callable[[], None], zero: bool,
                         sh: bool, layout: str, face: int, mirror: bool,
                         jobs: int) -> tuple[NDArray | None, NDArray | None]:
    """plan(), with level 0 (if `zero`) and the SH (if `sh`, of maps up to PARALLEL_TEXELS) made
    meanwhile: on a thread for maps up to PARALLEL_TEXELS, else by `jobs` forked workers, who
    also sum the finest clusters' texel chunks; (level 0, SH), None where not made here."""
    if environment.texel_count <= PARALLEL_TEXELS:
        return _plan_beside_a_thread(environment, plan, zero, sh, layout, face, mirror)
    level = None
    with sharing_pool(jobs, environment) as pool:
        pending, parts = None, None
        if zero and layout == "gpu" and sums_texels(environment, face):  # in pieces too
            parts = pool.imap(_area_task, [(face, mirror, rows) for rows in area_chunks(environment, face)])
        elif zero:
            pending = pool.apply_async(_mirror_task, ((layout, face, mirror),))
        # the SH of a large map stays for this process at the end: a worker's temporaries beside
        # the clusters' would raise the peak (by 160 MiB at 8192 x 4096)
        pyramid.pool = pool
        try:
            plan()
        finally:
            pyramid.pool = None
        if parts is not None:
            level = area_average(environment, face, mirror, parts=parts)
        elif pending is not None:
            level = pending.get()
    return level, None


def finest_face(environment: Environment, alpha: float, quality: PrefilterQuality) -> int:
    """Face of the finest clusters: as fine as the source's texels, but no finer than the
    sharpest computed lobe can use (4 ratio / alpha: its first band's clusters are alpha / ratio
    wide), so that an 8K map costs what a 1K map does."""
    source = source_face(environment)
    needed = 4
    while needed < 4.0 * quality.convolution.ratio / max(alpha, 1e-6) and needed < source:
        needed *= 2
    return min(source, needed)


def prefilter_levels(environment: Environment, face: int, levels: int, *, layout: str = "cube",
                     quality: PrefilterQuality = PrefilterQuality(), needed: set[int] | None = None,
                     mirror: bool = True, progress: Callable[[int], None] | None = None, jobs: int = 1,
                     sh: bool = False) -> Prefiltered:
    """Every level of the prefiltered environment: level k has face size face >> k (lat-long:
    4 w x 2 w for w = face >> k) and roughness level_roughness(levels)[k]. Layouts: "cube"
    (OpenEXR's edge-sampled internal cube), "latlong", and "gpu" (GPU faces at texel centers,
    pbrtool.ibl.gpu_cube, flipped in x unless `mirror`). With `needed`, only those levels are
    computed; the others are None (a renderer that reads two levels per roughness needs no more).
    `jobs`: processes for the convolutions' tiles (the same bytes for any count). `sh`: also the
    irradiance SH of every source texel (pbrtool.ibl.irradiance.sh_irradiance; with jobs > 1 made
    by a worker while the clusters are built)."""
    roughness = level_roughness(levels)
    wanted = [k for k in range(levels) if needed is None or k in needed]
    convolved = [k for k in wanted if k > 0]
    report = progress or (lambda count: None)
    for _ in range(levels - len(wanted)):  # one call a level, the levels not asked for first
        report(1)
    out: list[NDArray | None] = [None] * levels
    pyramid = None
    coefficients = None
    shapes, requests, prepared = [], [], []
    if convolved:
        sharpest = min(float(roughness[k] ** 2) for k in convolved)
        pyramid = LazyPyramid(environment, quality.finest or finest_face(environment, sharpest, quality))

        def plan() -> None:
            """The levels' bands (planning builds the cluster levels they use, and only those),
            their evaluation points sorted into tiles and their kernel tables."""
            for k in convolved:
                w = max(face >> k, 1)
                alpha, spacing = float(roughness[k] ** 2), level_spacing(layout, w)
                shape, d = _level_directions(layout, w, mirror)
                shapes.append(shape)
                requests.append((d, alpha, spacing, plan_bands(alpha, pyramid, quality.convolution, spacing)))
            prepared.extend(prepare_many(requests, quality.convolution))

        if jobs > 1:
            out[0], coefficients = _plan_beside_workers(environment, pyramid, plan, 0 in wanted, sh, layout, face,
                                                        mirror, jobs)
        else:
            plan()
    if 0 in wanted:
        if out[0] is None:
            out[0] = _level_zero(environment, layout, face, mirror)
        report(1)
    values = convolve_many(requests, quality.convolution, jobs, done=lambda index: report(1), prepared=prepared)
    for k, shape, value in zip(convolved, shapes, values, strict=True):
        out[k] = value.reshape(*shape, 3).astype(np.float32)
    clusters = len(pyramid.finest_built.power) if pyramid is not None else 0
    if sh and coefficients is None:
        coefficients = sh_irradiance(environment)
    return Prefiltered(roughness, out, clusters, coefficients)
