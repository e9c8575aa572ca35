"""The split-sum DFG table (DESIGN.md "DFG LUT"; Filament.md "Image based lights"; Karis 2013;
Kulla and Conty 2017).

For a view at NoV and perceptual roughness r (alpha = r^2):
    x = int D V Fc NoL dl,  y = int D V NoL dl   (GGX D, height-correlated Smith V, Fc = (1 - VoH)^5)
    cloth = int D V NoL dl                        (Charlie D, Neubelt V, F = 1)
so that the specular albedo is E(f0) = x + f0 (y - x).

Both integrals are written over the half vector h, importance-mapped so that D(h) NoH dh =
du dphi / (2 pi) with u the NDF's CDF in theta_h; the integrand is then w = 4 V NoL VoH / NoH
(times Fc for x). Two methods:

- `quadrature` (default): deterministic Gauss-Legendre in (u, phi). The horizon NoL > 0 is
  handled analytically: with theta_v = acos NoV, every phi is visible for theta_h below
  (pi/2 - theta_v)/2, none above (pi/2 + theta_v)/2, and between them phi runs to
  acos((NoV/(2 cos theta_h) - NoV cos theta_h)/(sin theta_v sin theta_h)). The u range is split
  at those two angles and each piece gets its own rule, so the integrand is smooth on every panel.
- `mc`: the classic estimator of Filament's cmgen, GGX importance sampling with Hammersley points
  (cloth: uniform hemisphere sampling), for compatibility and comparison.

All arithmetic is float64 (the table is stored as float32 or half; float32 intermediates would
cost more than the 1e-4 accuracy goal near the roughness -> 0 peak).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pbrtool.ibl.quadrature import gauss_legendre
from pbrtool.shading.brdf import ALPHA_MIN, d_charlie, v_neubelt, v_smith_ggx_correlated
from pbrtool.shading.sampling import hammersley

__all__ = [
    "METHODS",
    "LAYOUTS",
    "DEFAULT_NODES",
    "DEFAULT_SAMPLES",
    "nodes_for_samples",
    "default_samples",
    "DfgQuality",
    "texel_centers",
    "dfg_quadrature",
    "dfg_monte_carlo",
    "evaluate",
    "bake",
    "bake_rows",
    "estimate_error",
    "from_layout",
    "to_layout",
]

METHODS = ("quadrature", "mc")
LAYOUTS = ("filament", "split-sum")
# The shape of the quadrature rule, Gauss-Legendre nodes (panel 1: z, phi; panel 2: z, phi),
# scaled to a sample budget by nodes_for_samples. At 576 evaluations a texel (this shape) a
# 128^2 table has max error 3.3e-6 (x), 1.3e-5 (y), 6.9e-5 (cloth) (benchmarks/dfg_accuracy.py).
DEFAULT_NODES = (24, 8, 24, 16)
DEFAULT_SAMPLES = 24 * 8 + 24 * 16
# The least samples that meet max error <= 1e-4 at 128^2 (measured; benchmarks/dfg_accuracy.py):
# x, y need 256 (6.5e-5, 5.2e-5); the cloth channel needs 576 (6.9e-5).
GOAL_SAMPLES = {"quadrature": 256, "quadrature+cloth": 576, "mc": 1024}


def default_samples(method: str, cloth: bool) -> int:
    """Samples a texel that a default bake spends (mc: cmgen's 1024, which misses the goal)."""
    if method == "quadrature":
        return GOAL_SAMPLES["quadrature+cloth" if cloth else "quadrature"]
    return GOAL_SAMPLES["mc"]
NOV_MIN = 1e-7  # NoV = 0 is evaluated here: the integrals are continuous there
_CHUNK_ELEMENTS = 1 << 19  # evaluation points held at once: 4 MB arrays, which stay in the caches


def nodes_for_samples(samples: int) -> tuple[int, int, int, int]:
    """Quadrature node counts spending about `samples` integrand evaluations a texel (the
    default shape scaled, each count at least 2)."""
    scale = np.sqrt(samples / DEFAULT_SAMPLES)
    return tuple(max(2, int(round(n * scale))) for n in DEFAULT_NODES)


@dataclass(frozen=True)
class DfgQuality:
    """How to integrate: `samples` is integrand evaluations a texel, for either method (None:
    default_samples, the least that meets the accuracy goal)."""

    method: str = "quadrature"
    samples: int | None = None

    def resolved(self, cloth: bool) -> DfgQuality:
        return self if self.samples is not None else DfgQuality(self.method, default_samples(self.method, cloth))


def texel_centers(size: int) -> NDArray:
    """(i + 0.5) / size for i in [0, size): the NoV of column i and roughness of row i (DESIGN.md)."""
    return (np.arange(size, dtype=np.float64) + 0.5) / size


# Each lobe's outer variable z: theta_h(z), z(theta_h), and the NDF's mass per unit z (d u / d z,
# with u the CDF of D(h) NoH in theta_h).

def _ggx_theta(z: NDArray, alpha: NDArray) -> NDArray:
    """GGX: tan theta_h = alpha tan z, i.e. u = sin^2 z (Walter et al. 2007 eq. 35 with u = sin^2 z)."""
    return np.arctan2(alpha * np.sin(z), np.cos(z))


def _ggx_variable(theta: NDArray, alpha: NDArray) -> NDArray:
    """GGX: z = atan(tan theta_h / alpha) (pi/2 for alpha = 0 and theta > 0)."""
    return np.arctan2(np.sin(theta), alpha * np.cos(theta))


def _ggx_mass(z: NDArray) -> NDArray:
    """GGX: du/dz = sin 2z. Unlike u itself, z keeps theta_h(z) analytic up to the horizon."""
    return np.sin(2.0 * z)


def _charlie_theta(u: NDArray, alpha: NDArray) -> NDArray:
    """Charlie: sin theta_h = u^(1/(2 + 1/alpha)) (Estevez and Kulla 2017)."""
    exponent = 1.0 / (2.0 + 1.0 / alpha)
    return np.arcsin(np.clip(np.exp(exponent * np.log(np.maximum(u, 1e-300))), 0.0, 1.0))


def _charlie_variable(theta: NDArray, alpha: NDArray) -> NDArray:
    """Charlie: z = u = sin(theta_h)^(2 + 1/alpha) (Estevez and Kulla 2017)."""
    return np.exp((2.0 + 1.0 / alpha) * np.log(np.maximum(np.sin(theta), 1e-300)))


def _charlie_mass(z: NDArray) -> NDArray:
    return np.ones_like(z)


_LOBES = {
    "ggx": (_ggx_theta, _ggx_variable, _ggx_mass),
    "charlie": (_charlie_theta, _charlie_variable, _charlie_mass),
}


_CLUSTERING = 1  # applications of s -> s - sin(2 pi s)/(2 pi) on the horizon panel


def _clustered(s: NDArray) -> tuple[NDArray, NDArray]:
    """Nested maps s -> s - sin(2 pi s)/(2 pi), and their derivative: nodes crowd both ends."""
    jacobian = np.ones_like(s)
    for _ in range(_CLUSTERING):
        jacobian = jacobian * (1.0 - np.cos(2.0 * np.pi * s))
        s = s - np.sin(2.0 * np.pi * s) / (2.0 * np.pi)
    return s, jacobian


def _phi_max(n_dot_v, sin_v, theta_h):
    """Largest phi with NoL >= 0 at theta_h: cos phi_max = -NoV cos(2 theta_h) / (sin_v sin(2 theta_h))."""
    c = n_dot_v * np.cos(2.0 * theta_h) / np.maximum(sin_v * np.sin(2.0 * theta_h), 1e-300)
    return np.arccos(np.clip(-c, -1.0, 1.0))


def _gauss_legendre(count: int) -> tuple[NDArray, NDArray]:
    x, w = gauss_legendre(count)
    return 0.5 * (x + 1.0), 0.5 * w


def _panel(lobe, n_dot_v, sin_v, alpha, theta_h, u_weight, phi_max, phi_nodes):
    """Sums over one panel: theta_h, u_weight are [T, n], phi_max [T, n] or one number (pi: every
    phi visible, whose cosines are then the same for every texel); phi in [0, phi_max] by GL.

    The integrand is w = 4 V NoL VoH / NoH per unit of du dphi / (2 pi), doubled for phi < 0.
    """
    gl_x, gl_w = _gauss_legendre(phi_nodes)
    cos_h, sin_h = np.cos(theta_h), np.sin(theta_h)
    nv = n_dot_v[:, None, None]
    cos_phi = np.cos(np.multiply.outer(phi_max, gl_x))  # [T, n, m], or [m] for one phi_max
    v_dot_h = (sin_v[:, None] * sin_h)[..., None] * cos_phi
    v_dot_h += (n_dot_v[:, None] * cos_h)[..., None]
    np.clip(v_dot_h, 0.0, 1.0, out=v_dot_h)
    n_dot_l = v_dot_h * (2.0 * cos_h)[..., None]
    n_dot_l -= nv
    np.maximum(n_dot_l, 0.0, out=n_dot_l)
    if lobe == "ggx":
        vis = v_smith_ggx_correlated(nv, n_dot_l, alpha[:, None, None])
    else:
        vis = v_neubelt(nv, n_dot_l)
    scale = (u_weight * phi_max / (np.pi * np.maximum(cos_h, 1e-300)))[..., None] * (4.0 * gl_w)
    w = vis
    w *= n_dot_l
    w *= v_dot_h
    w *= scale
    y = np.sum(w, axis=(1, 2))
    if lobe != "ggx":
        return [y]
    one_minus = 1.0 - v_dot_h
    fc = one_minus * one_minus
    fc *= fc
    fc *= one_minus
    fc *= w
    return [np.sum(fc, axis=(1, 2)), y]


def _quadrature_lobe(n_dot_v, alpha, nodes, lobe):
    """(x, y) for GGX or (cloth,) for Charlie, by Gauss-Legendre on two horizon-split panels.

    Outer variable z: the NDF's CDF in theta_h or a smooth function of it (so a sharp lobe is
    resolved whatever alpha).
    Panel 1, theta_h in [0, theta_1]: every phi is visible. Panel 2, theta_h in [theta_1,
    theta_2]: phi runs to phi_max(theta_h), which changes on the scale of NoV near both ends, so
    the panel's nodes are clustered there.
    """
    inverse, variable, mass = _LOBES[lobe]
    sv = np.sqrt(np.maximum(1.0 - n_dot_v * n_dot_v, 0.0))
    tv = np.arccos(n_dot_v)
    a = alpha[:, None]
    theta_1 = (0.25 * np.pi - 0.5 * tv)[:, None]
    z_0 = variable(np.zeros_like(theta_1), a)
    z_1 = variable(theta_1, a)
    z_2 = variable(theta_1 + tv[:, None], a)
    n_1, m_1, n_2, m_2 = nodes
    gl_x, gl_w = _gauss_legendre(n_1)
    z = z_0 + (z_1 - z_0) * gl_x  # [T, n]
    theta_h = inverse(z, a)
    weight = (z_1 - z_0) * gl_w * mass(z)
    first = _panel(lobe, n_dot_v, sv, alpha, theta_h, weight, np.pi, m_1)

    gl_x, gl_w = _gauss_legendre(n_2)
    s, jacobian = _clustered(gl_x)
    z = z_1 + (z_2 - z_1) * s
    theta_h = inverse(z, a)
    phi_max = _phi_max(n_dot_v[:, None], sv[:, None], theta_h)
    weight = (z_2 - z_1) * jacobian * gl_w * mass(z)
    second = _panel(lobe, n_dot_v, sv, alpha, theta_h, weight, phi_max, m_2)
    return [p + q for p, q in zip(first, second)]


def _chunks(count: int, per_item: int):
    step = max(1, _CHUNK_ELEMENTS // max(per_item, 1))
    for start in range(0, count, step):
        yield slice(start, min(start + step, count))


def _prepare(n_dot_v: ArrayLike, roughness: ArrayLike):
    n_dot_v, roughness = np.broadcast_arrays(np.asarray(n_dot_v, np.float64), np.asarray(roughness, np.float64))
    shape = n_dot_v.shape
    nov = np.clip(n_dot_v.ravel(), NOV_MIN, 1.0)
    alpha = np.clip(roughness.ravel(), 0.0, 1.0) ** 2
    return shape, nov, alpha


def _node_counts(nodes) -> tuple[int, int, int, int]:
    if isinstance(nodes, int):
        return (nodes, nodes, nodes, nodes)
    return tuple(nodes)


def dfg_quadrature(n_dot_v: ArrayLike, roughness: ArrayLike, *, cloth: bool = False,
                   nodes=DEFAULT_NODES) -> NDArray:
    """DFG terms [..., (x, y[, cloth])] by horizon-split Gauss-Legendre quadrature (DESIGN.md "DFG LUT")."""
    shape, nov, alpha = _prepare(n_dot_v, roughness)
    out = np.empty((nov.size, 3 if cloth else 2))
    nodes = _node_counts(nodes)
    for part in _chunks(nov.size, nodes[0] * nodes[1] + nodes[2] * nodes[3]):
        out[part, 0], out[part, 1] = _quadrature_lobe(nov[part], alpha[part], nodes, "ggx")
        if cloth:
            (out[part, 2],) = _quadrature_lobe(nov[part], np.maximum(alpha[part], ALPHA_MIN), nodes, "charlie")
    return out.reshape(*shape, out.shape[-1])


def dfg_monte_carlo(n_dot_v: ArrayLike, roughness: ArrayLike, *, cloth: bool = False,
                    samples: int = 1024) -> NDArray:
    """DFG terms by Filament cmgen's estimator: GGX-importance-sampled Hammersley points (cloth:
    uniform) (Karis 2013)."""
    shape, nov, alpha = _prepare(n_dot_v, roughness)
    points = hammersley(samples)
    out = np.empty((nov.size, 3 if cloth else 2))
    for part in _chunks(nov.size, samples):
        nv = nov[part][:, None]
        a = alpha[part][:, None]
        sin_v = np.sqrt(1.0 - nv * nv)
        # GGX: h from the NDF, l = reflect(v, h), weight 4 V NoL VoH / NoH.
        tan2 = a * a * points[:, 0] / (1.0 - points[:, 0])
        cos_h = 1.0 / np.sqrt(1.0 + tan2)
        sin_h = np.sqrt(np.maximum(1.0 - cos_h * cos_h, 0.0))
        phi = 2.0 * np.pi * points[:, 1]
        v_dot_h = sin_v * sin_h * np.cos(phi) + nv * cos_h
        n_dot_l = 2.0 * v_dot_h * cos_h - nv
        visible = n_dot_l > 0.0
        nl = np.where(visible, n_dot_l, 0.0)
        vh = np.clip(v_dot_h, 0.0, 1.0)
        w = np.where(visible, 4.0 * v_smith_ggx_correlated(nv, nl, a) * nl * vh / cos_h, 0.0)
        out[part, 0] = np.mean(w * (1.0 - vh) ** 5, axis=1)
        out[part, 1] = np.mean(w, axis=1)
        if cloth:
            # uniform hemisphere l: pdf 1 / (2 pi)
            cos_l = points[:, 0]
            sin_l = np.sqrt(1.0 - cos_l * cos_l)
            lx, ly, lz = sin_l * np.cos(phi), sin_l * np.sin(phi), cos_l
            hx, hz = lx + sin_v, lz + nv
            norm = np.sqrt(hx * hx + ly * ly + hz * hz)
            n_dot_h = hz / norm
            sin2_h = (hx * hx + ly * ly) / (norm * norm)
            ca = np.maximum(a, ALPHA_MIN)
            integrand = d_charlie(n_dot_h, ca, sin2_h) * v_neubelt(nv, lz) * lz
            out[part, 2] = 2.0 * np.pi * np.mean(integrand, axis=1)
    return out.reshape(*shape, out.shape[-1])


def evaluate(
    n_dot_v: ArrayLike, roughness: ArrayLike, *, cloth: bool = False, quality: DfgQuality = DfgQuality()
) -> NDArray:
    """DFG terms [..., (x, y[, cloth])] at any (NoV, perceptual roughness) with the given method."""
    quality = quality.resolved(cloth)
    if quality.method == "quadrature":
        return dfg_quadrature(n_dot_v, roughness, cloth=cloth, nodes=nodes_for_samples(quality.samples))
    if quality.method == "mc":
        return dfg_monte_carlo(n_dot_v, roughness, cloth=cloth, samples=quality.samples)
    raise ValueError(f"unknown DFG method {quality.method!r}; use one of {', '.join(METHODS)}")


def bake(
    size: int, *, cloth: bool = False, quality: DfgQuality = DfgQuality(), progress: Callable[[int], None] | None = None
) -> NDArray:
    """The DFG image [size, size, 2|3] in Filament's layout: column i NoV = (i + 0.5)/size, scanline
    j (from the top) roughness (j + 0.5)/size; channels x, y[, cloth] (DESIGN.md "DFG LUT").

    `progress(rows)` is called as rows are finished."""
    table = np.empty((size, size, 3 if cloth else 2))
    rows_at_once = max(1, (1 << 14) // size)
    for start in range(0, size, rows_at_once):
        rows = np.arange(start, min(start + rows_at_once, size))
        table[rows] = bake_rows(size, rows, cloth=cloth, quality=quality)
        if progress is not None:
            progress(len(rows))
    return table


def bake_rows(size: int, rows: ArrayLike, *, cloth: bool = False, quality: DfgQuality = DfgQuality()) -> NDArray:
    """Scanlines `rows` [k] of bake(size): [k, size, 2|3] (a renderer that reads a few
    roughness values needs only the rows about them)."""
    centers = texel_centers(size)
    n_dot_v, roughness = np.meshgrid(centers, centers[np.asarray(rows, np.int64)])  # [row j, column i]
    return evaluate(n_dot_v, roughness, cloth=cloth, quality=quality)


def error_texels(size: int, texels: int = 256) -> tuple[NDArray, NDArray]:
    """(rows, columns) of the texels estimate_error measures: every grazing and smoothest texel
    (where the table's largest errors are), and a regular grid of about `texels`."""
    step = max(1, int(np.ceil(size / np.sqrt(texels))))
    index = np.array(sorted({0, 1, size - 1, *range(0, size, step)}))  # (np.unique would import numpy.ma)
    rows, columns = np.meshgrid(index, index, indexing="ij")
    rows = np.r_[rows.ravel(), np.arange(size), np.zeros(size, int)]
    columns = np.r_[columns.ravel(), np.zeros(size, int), np.arange(size)]
    return rows, columns


def reference_quality(quality: DfgQuality, cloth: bool) -> DfgQuality:
    """The quadrature estimate_error measures against: 8x the samples (of the default, for mc),
    whose own error is under 1e-6 (tests/ibl/test_dfg.py), a percent of the default table's."""
    quality = quality.resolved(cloth)
    samples = (
        DEFAULT_SAMPLES if quality.method == "mc" else min(max(quality.samples, DEFAULT_SAMPLES), 4 * DEFAULT_SAMPLES)
    )
    return DfgQuality("quadrature", 8 * samples)


def reference_at(size: int, rows: NDArray, columns: NDArray, *, cloth: bool, quality: DfgQuality) -> NDArray:
    """The reference quadrature's terms at texels (rows, columns) of a size x size table."""
    centers = texel_centers(size)
    return evaluate(centers[columns], centers[rows], cloth=cloth, quality=reference_quality(quality, cloth))


def estimate_error(size: int, table: NDArray, *, cloth: bool, quality: DfgQuality, texels: int = 256,
                   reference: NDArray | None = None) -> NDArray:
    """Max absolute error per channel of `table`, measured on the texels error_texels names against
    the reference quadrature (`reference`: its values there, where already computed)."""
    rows, columns = error_texels(size, texels)
    if reference is None:
        reference = reference_at(size, rows, columns, cloth=cloth, quality=quality)
    return np.max(np.abs(table[rows, columns] - reference), axis=0)


def to_layout(table: NDArray, layout: str) -> NDArray:
    """Filament's layout (x, y[, cloth]) as is, or Karis' split-sum (scale = y - x, bias = x[, cloth])."""
    if layout == "filament":
        return table
    if layout == "split-sum":
        out = table.copy()
        out[..., 0] = table[..., 1] - table[..., 0]
        out[..., 1] = table[..., 0]
        return out
    raise ValueError(f"unknown DFG layout {layout!r}; use one of {', '.join(LAYOUTS)}")


def from_layout(image: NDArray, layout: str) -> NDArray:
    """The inverse of to_layout: Filament's (x, y[, cloth]) from a table in `layout`."""
    if layout == "filament":
        return image
    if layout == "split-sum":
        out = image.copy()
        out[..., 0] = image[..., 1]
        out[..., 1] = image[..., 0] + image[..., 1]
        return out
    raise ValueError(f"unknown DFG layout {layout!r}; use one of {', '.join(LAYOUTS)}")
