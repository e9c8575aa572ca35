"""GGX prefiltered environments for split-sum image-based lighting (DESIGN.md "Prefiltered
environment"; Filament.md "Pre-filtering the environment map"; Karis 2013).

With n = v = d, level k stores
    P_k(d) = int L(l) D(h) <d.l> dl / int D(h) <d.l> dl,   h = normalize(d + l),  alpha = r_k^2.
The weight depends only on the angle gamma between d and l: K(gamma) = D(cos(gamma/2)) <cos gamma>,
a zonal kernel, so l = (sin 2 theta_h cos phi, sin 2 theta_h sin phi, cos 2 theta_h) in d's frame.

How P_k is computed (the "hybrid" method):
- The brightest texels (a sun) are split off as a light list and integrated exactly, every
  texel with its solid angle and the kernel's whole tail: no sampling noise where it matters most.
- The rest, which is smooth by construction, is integrated by deterministic quadrature in the
  GGX importance variable z (tan theta_h = alpha tan z, the NDF's mass is sin 2z dz dphi), with
  Gauss-Legendre nodes in z and uniform nodes in phi. Each node reads a mip pyramid of the
  smooth part at the level whose texels match the node's footprint (filtered importance
  sampling, Krivanek and Colbert 2008, with deterministic nodes), trilinearly.
The quadrature weights are normalized by their own sum, so a constant map stays constant.

Geometry, weights and sums are float64; pyramids and outputs are float32.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pbrtool.ibl import envmap
from pbrtool.ibl.environment import Environment, LightList, downsample_cube, resample_to_cube, split_bright
from pbrtool.ibl.gpu_cube import area_average, face_directions
from pbrtool.ibl.levels import levels_read, lod_for  # noqa: F401  (re-exported)
from pbrtool.shading.brdf import d_ggx

__all__ = [
    "level_roughness",
    "lod_for",
    "levels_read",
    "ggx_lobe",
    "lobe_normalization",
    "light_contribution",
    "lobe_nodes",
    "SmoothPyramid",
    "prefilter_directions",
    "PrefilterQuality",
    "QUALITY_SAMPLES",
    "prefilter_levels",
    "Prefiltered",
]

CHUNK_DIRECTIONS = 1 << 16
QUALITY_SAMPLES = {"draft": 24, "default": 64, "high": 256}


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
    """int K dl = 4 int_0^{z_max} cos(2 theta_h(z)) sin(2z) dz, by Gauss-Legendre (z_max: theta_h = pi/4)."""
    z_max = np.arctan2(1.0, alpha)
    x, w = np.polynomial.legendre.leggauss(nodes)
    z = 0.5 * z_max * (x + 1.0)
    theta = np.arctan2(alpha * np.sin(z), np.cos(z))
    return float(4.0 * 0.5 * z_max * np.sum(w * np.cos(2.0 * theta) * np.sin(2.0 * z)))


def light_contribution(directions: NDArray, lights: LightList, alpha: float) -> NDArray:
    """sum_i K(d . l_i) power_i / int K: the exact share of the light list in P(d)."""
    out = np.zeros((len(directions), 3))
    if lights.count == 0:
        return out
    norm = lobe_normalization(alpha)
    step = max(1, (1 << 22) // max(lights.count, 1))
    for start in range(0, len(directions), step):
        part = slice(start, start + step)
        k = ggx_lobe(directions[part] @ lights.directions.T, alpha)
        out[part] = k @ lights.power / norm
    return out


def orthonormal_basis(n: NDArray) -> tuple[NDArray, NDArray]:
    """Tangent and bitangent of unit normals (Duff et al. 2017, 'Building an orthonormal basis, revisited')."""
    sign = np.where(n[..., 2] >= 0.0, 1.0, -1.0).astype(n.dtype)
    a = -1.0 / (sign + n[..., 2])
    b = n[..., 0] * n[..., 1] * a
    t = np.stack([1.0 + sign * n[..., 0] ** 2 * a, sign * b, -sign * n[..., 0]], axis=-1)
    s = np.stack([b, sign + n[..., 1] ** 2 * a, -n[..., 1]], axis=-1)
    return t, s


@dataclass(frozen=True)
class LobeNodes:
    sin_2theta: NDArray  # [m]
    cos_2theta: NDArray
    cos_phi: NDArray
    sin_phi: NDArray
    weight: NDArray  # sums to 1
    footprint: NDArray  # solid angle each node stands for, in l-space


def _node_counts(samples: int) -> tuple[int, int]:
    """(nodes in z, nodes in phi) for a budget: phi gets about 1.5x the z count."""
    n_z = max(2, int(round(np.sqrt(samples / 1.5))))
    n_phi = max(3, int(round(samples / n_z)))
    return n_z, n_phi


def lobe_nodes(alpha: float, samples: int) -> LobeNodes:
    """Quadrature nodes of the normalized GGX lobe K over l, in d's frame (see module docstring)."""
    n_z, n_phi = _node_counts(samples)
    z_max = np.arctan2(1.0, alpha)
    x, w = np.polynomial.legendre.leggauss(n_z)
    z = 0.5 * z_max * (x + 1.0)
    wz = 0.5 * z_max * w
    theta = np.arctan2(alpha * np.sin(z), np.cos(z))
    # each ring is turned by a golden-ratio fraction of a step, so rings do not line up
    ring_offset = np.mod(np.arange(n_z) * 0.6180339887498949, 1.0)
    phi = 2.0 * np.pi * (np.arange(n_phi)[None, :] + ring_offset[:, None]) / n_phi
    mass = wz * np.sin(2.0 * z) * np.cos(2.0 * theta)  # du x <d.l>, per ring
    weight = np.repeat(mass / n_phi, n_phi)
    dtheta_dz = alpha / (np.cos(z) ** 2 + (alpha * np.sin(z)) ** 2)
    footprint = np.repeat(wz * dtheta_dz * 4.0 * np.cos(theta) * np.sin(theta) * (2.0 * np.pi / n_phi), n_phi)
    return LobeNodes(
        sin_2theta=np.repeat(np.sin(2.0 * theta), n_phi),
        cos_2theta=np.repeat(np.cos(2.0 * theta), n_phi),
        cos_phi=np.cos(phi).ravel(),
        sin_phi=np.sin(phi).ravel(),
        weight=weight / weight.sum(),
        footprint=np.maximum(footprint, 1e-300),
    )


@dataclass
class SmoothPyramid:
    """Mip levels of the smooth part: internal cubes of face size S, S/2, ... down to 4."""

    levels: list[NDArray]

    @classmethod
    def build(cls, environment: Environment, size: int) -> SmoothPyramid:
        return cls.build_from(resample_to_cube(environment, size))

    @classmethod
    def build_from(cls, base: NDArray) -> SmoothPyramid:
        levels = [base]
        while levels[-1].shape[1] >= 8:
            levels.append(downsample_cube(levels[-1]))
        return cls(levels)

    def texel_solid_angle(self, level: int) -> float:
        size = self.levels[level].shape[1]
        return 4.0 * np.pi / (6.0 * (size - 1) ** 2)

    def lookup(self, directions: NDArray, lod: float) -> NDArray:
        """Trilinear radiance [n, 3]: bilinear in the two levels around a continuous lod."""
        lod = float(np.clip(lod, 0.0, len(self.levels) - 1))
        low = int(np.floor(lod))
        value = envmap.cube_lookup(self.levels[low], directions)
        fraction = lod - low
        if fraction > 0.0 and low + 1 < len(self.levels):
            value += fraction * (envmap.cube_lookup(self.levels[low + 1], directions) - value)
        return value


LOD_BIAS = -0.5  # in mip levels, tuned on the sky-plus-sun map (benchmarks/prefilter_accuracy.py)


def prefilter_directions(directions: NDArray, alpha: float, pyramid: SmoothPyramid, lights: LightList,
                         samples: int) -> NDArray:
    """P(d) [n, 3] for unit directions: quadrature over the smooth pyramid plus the exact lights."""
    nodes = lobe_nodes(alpha, samples)
    base = pyramid.texel_solid_angle(0)
    lods = 0.5 * np.log2(nodes.footprint / base) + LOD_BIAS
    out = light_contribution(directions, lights, alpha)
    step = max(1, CHUNK_DIRECTIONS)
    for start in range(0, len(directions), step):
        d = directions[start : start + step].astype(np.float32)
        t, b = orthonormal_basis(d)
        total = np.zeros((len(d), 3), np.float32)
        for m in range(len(nodes.weight)):  # nodes, not pixels: each step is vectorized over d
            l = (nodes.sin_2theta[m] * nodes.cos_phi[m]) * t
            l += (nodes.sin_2theta[m] * nodes.sin_phi[m]) * b
            l += nodes.cos_2theta[m] * d
            total += np.float32(nodes.weight[m]) * pyramid.lookup(l, lods[m])
        out[start : start + step] += total
    return out


@dataclass(frozen=True)
class PrefilterQuality:
    samples: int = QUALITY_SAMPLES["default"]  # quadrature nodes per texel of level 1 (x 2 each level down)
    contrast: float = 32.0  # texels above contrast x mean luminance are exact lights
    max_lights: int = 8192


@dataclass
class Prefiltered:
    roughness: NDArray  # per level
    levels: list[NDArray | None]  # internal cubes [6, w_k, w_k, 3] or lat-long [2 w_k, 4 w_k, 3], float32
    lights: int  # texels integrated exactly


def _source_size(environment: Environment, face: int) -> int:
    """Face size of the smooth pyramid's base: the output's level-0 face. (Twice as fine was
    measured on a 2048x1024 map: no more accurate, 1.8x slower.)"""
    return int(face)


def _level_directions(layout: str, w: int, mirror: bool) -> tuple[tuple[int, ...], NDArray]:
    """Output shape (without channels) and unit directions of one level's texels."""
    if layout == "gpu":
        return (6, w, w), face_directions(w, mirror).reshape(-1, 3)
    if layout == "cube":
        return (6, w, w), envmap.unit_cube_directions(w)
    d = envmap.latlong_directions(4 * w, 2 * w).reshape(-1, 3)
    return (2 * w, 4 * w), d / np.linalg.norm(d, axis=-1, keepdims=True)


def _mirror_level(environment: Environment, whole: NDArray, layout: str, w: int, d: NDArray, shape, mirror: bool):
    """Level 0: the environment itself, averaged over each output texel's cell."""
    if layout == "gpu":
        return area_average(environment, w, mirror)
    if layout == "cube":
        mirror_cube = whole
        while mirror_cube.shape[1] > w:
            mirror_cube = downsample_cube(mirror_cube)
        return mirror_cube.astype(np.float32)
    return envmap.cube_lookup(whole, d).reshape(*shape, 3).astype(np.float32)


def prefilter_levels(environment: Environment, face: int, levels: int, *, layout: str = "cube",
                     quality: PrefilterQuality = PrefilterQuality(), source_face: int | None = None,
                     needed: set[int] | None = None, mirror: bool = True,
                     progress: Callable[[int], None] | None = None) -> Prefiltered:
    """Every level of the prefiltered environment: level k has face size face >> k (lat-long:
    4 w x 2 w for w = face >> k) and roughness level_roughness(levels)[k]. Layouts: "cube"
    (OpenEXR's edge-sampled internal cube), "latlong", and "gpu" (GPU faces at texel centers,
    pbrtool.ibl.gpu_cube, flipped in x unless `mirror`). With `needed`, only those levels are
    computed; the others are None (a renderer that reads two levels per roughness needs no more)."""
    roughness = level_roughness(levels)
    smooth, lights = split_bright(environment, contrast=quality.contrast, max_lights=quality.max_lights)
    source = source_face or _source_size(environment, face)
    # one resampling pass for both the smooth part (channels 0-2) and the whole map (3-5)
    both = resample_to_cube(smooth.with_image(np.concatenate([smooth.image, environment.image], -1)), source)
    pyramid = SmoothPyramid.build_from(both[..., :3])
    whole = both[..., 3:]
    out = []
    for k, r in enumerate(roughness):
        if needed is not None and k not in needed:
            out.append(None)
        else:
            w = max(face >> k, 1)
            shape, d = _level_directions(layout, w, mirror)
            if k == 0:
                out.append(_mirror_level(environment, whole, layout, w, d, shape, mirror))
            else:
                # level k has a quarter of the texels of level k-1: twice the nodes cost half as much,
                # and the broad lobes of rough levels are where the error was largest
                samples = min(quality.samples << (k - 1), 1024)
                value = prefilter_directions(d, float(r * r), pyramid, lights, samples)
                out.append(value.reshape(*shape, 3).astype(np.float32))
        if progress is not None:
            progress(1)
    return Prefiltered(roughness, out, lights.count)
