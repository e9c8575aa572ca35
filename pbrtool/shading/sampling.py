"""Sample generation and importance sampling, in the local frame where the normal is +Z.

Each sampler maps uniform points u in [0, 1)^2 (shape [..., 2]) to unit vectors (shape
[..., 3]) and has a matching pdf with respect to solid angle. Float64 throughout: these feed
bakes and reference renders, where float32 round-off in the inverse CDFs is visible at small
roughness.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pbrtool.shading import vectors
from pbrtool.shading.brdf import ALPHA_MIN, d_ggx, d_ggx_anisotropic

__all__ = [
    "radical_inverse_base2",
    "radical_inverse_base3",
    "hammersley",
    "reflect",
    "sample_cosine_hemisphere",
    "pdf_cosine_hemisphere",
    "sample_ggx_ndf",
    "pdf_ggx_ndf",
    "smith_g1_ggx",
    "sample_ggx_vndf",
    "pdf_ggx_vndf",
]


def radical_inverse_base2(index: ArrayLike) -> NDArray:
    """Van der Corput radical inverse in base 2 of 32-bit indices (Hammersley 1964)."""
    bits = np.asarray(index, dtype=np.uint64) & np.uint64(0xFFFFFFFF)
    bits = ((bits << np.uint64(16)) | (bits >> np.uint64(16))) & np.uint64(0xFFFFFFFF)
    for shift, mask in ((1, 0x55555555), (2, 0x33333333), (4, 0x0F0F0F0F), (8, 0x00FF00FF)):
        m = np.uint64(mask)
        s = np.uint64(shift)
        bits = (((bits & m) << s) | ((bits >> s) & m)) & np.uint64(0xFFFFFFFF)
    return bits.astype(np.float64) * (1.0 / 4294967296.0)


def radical_inverse_base3(index: ArrayLike) -> NDArray:
    """Van der Corput radical inverse in base 3: the base-3 digits of the index mirrored about
    the point, sum d_k 3^-(k+1) (Halton 1960's second coordinate)."""
    remaining = np.asarray(index, dtype=np.uint64)  # divmod makes new arrays: the input stays as it is
    out = np.zeros(remaining.shape)
    scale = 1.0 / 3.0
    three = np.uint64(3)
    while remaining.any():
        remaining, digit = np.divmod(remaining, three)
        out += digit * scale
        scale /= 3.0
    return out


def hammersley(count: int) -> NDArray:
    """The 2-D Hammersley point set (i/N, radical_inverse(i)), shape [count, 2] (Hammersley 1964)."""
    index = np.arange(count, dtype=np.uint64)
    return np.stack([index.astype(np.float64) / count, radical_inverse_base2(index)], axis=-1)


def reflect(v: ArrayLike, h: ArrayLike) -> NDArray:
    """Mirror v about h: l = 2 (v.h) h - v (Filament.md 'Image based lights')."""
    v = np.asarray(v, dtype=np.float64)
    h = np.asarray(h, dtype=np.float64)
    return 2.0 * vectors.dot(v, h, keepdims=True) * h - v


def _spherical(cos_theta: NDArray, phi: NDArray) -> NDArray:
    sin_theta = np.sqrt(np.maximum(1.0 - cos_theta * cos_theta, 0.0))
    return np.stack([sin_theta * np.cos(phi), sin_theta * np.sin(phi), cos_theta], axis=-1)


def sample_cosine_hemisphere(u: ArrayLike) -> NDArray:
    """Cosine-weighted hemisphere directions, pdf cos(theta)/pi (Malley's method)."""
    u = np.asarray(u, dtype=np.float64)
    return _spherical(np.sqrt(np.maximum(1.0 - u[..., 0], 0.0)), 2.0 * np.pi * u[..., 1])


def pdf_cosine_hemisphere(direction: ArrayLike) -> NDArray:
    """Solid-angle pdf of sample_cosine_hemisphere: max(cos theta, 0)/pi."""
    return np.maximum(np.asarray(direction, dtype=np.float64)[..., 2], 0.0) / np.pi


def sample_ggx_ndf(u: ArrayLike, alpha: ArrayLike) -> NDArray:
    """Half vectors distributed as D(h) NoH: cos^2 theta = (1 - u)/(1 + (alpha^2 - 1) u)
    (Walter et al. 2007 eq. 35-36)."""
    u = np.asarray(u, dtype=np.float64)
    alpha = np.maximum(np.asarray(alpha, dtype=np.float64), ALPHA_MIN)
    u0 = u[..., 0]
    # tan^2 theta = alpha^2 u / (1 - u): exact for small alpha, unlike the cos^2 form.
    tan2 = alpha * alpha * u0 / np.maximum(1.0 - u0, 1e-300)
    cos_theta = 1.0 / np.sqrt(1.0 + tan2)
    return _spherical(cos_theta, 2.0 * np.pi * u[..., 1])


def pdf_ggx_ndf(h: ArrayLike, alpha: ArrayLike) -> NDArray:
    """Solid-angle pdf of sample_ggx_ndf's half vectors: D(h) NoH (Walter et al. 2007 eq. 24)."""
    h = np.asarray(h, dtype=np.float64)
    n_dot_h = np.maximum(h[..., 2], 0.0)
    sin2 = h[..., 0] ** 2 + h[..., 1] ** 2
    return d_ggx(n_dot_h, np.asarray(alpha, dtype=np.float64), sin2) * n_dot_h


def smith_g1_ggx(v: ArrayLike, alpha_x: ArrayLike, alpha_y: ArrayLike) -> NDArray:
    """Smith masking G1(v) = 2 / (1 + sqrt(1 + (ax^2 vx^2 + ay^2 vy^2)/vz^2)) (Heitz 2014 eq. 43)."""
    v = np.asarray(v, dtype=np.float64)
    vz2 = np.maximum(v[..., 2] ** 2, 1e-300)
    tan2 = ((alpha_x * v[..., 0]) ** 2 + (alpha_y * v[..., 1]) ** 2) / vz2
    return np.where(v[..., 2] > 0.0, 2.0 / (1.0 + np.sqrt(1.0 + tan2)), 0.0)


def sample_ggx_vndf(u: ArrayLike, v: ArrayLike, alpha_x: ArrayLike, alpha_y: ArrayLike | None = None) -> NDArray:
    """Visible normals of (anisotropic) GGX for view v
    (Heitz 2018, 'Sampling the GGX distribution of visible normals')."""
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    ax = np.maximum(np.asarray(alpha_x, dtype=np.float64), ALPHA_MIN)
    ay = ax if alpha_y is None else np.maximum(np.asarray(alpha_y, dtype=np.float64), ALPHA_MIN)
    vh = np.stack(np.broadcast_arrays(ax * v[..., 0], ay * v[..., 1], v[..., 2]), axis=-1)
    vh = vh / vectors.norm(vh, keepdims=True)
    lensq = vh[..., 0] ** 2 + vh[..., 1] ** 2
    safe = np.sqrt(np.where(lensq > 0.0, lensq, 1.0))
    t1 = np.where(
        (lensq > 0.0)[..., None],
        np.stack([-vh[..., 1], vh[..., 0], np.zeros_like(lensq)], axis=-1) / safe[..., None],
        np.array([1.0, 0.0, 0.0]),
    )
    t2 = vectors.cross(vh, t1)
    r = np.sqrt(u[..., 0])
    phi = 2.0 * np.pi * u[..., 1]
    p1 = r * np.cos(phi)
    p2 = r * np.sin(phi)
    s = 0.5 * (1.0 + vh[..., 2])
    p2 = (1.0 - s) * np.sqrt(np.maximum(1.0 - p1 * p1, 0.0)) + s * p2
    p3 = np.sqrt(np.maximum(1.0 - p1 * p1 - p2 * p2, 0.0))
    nh = p1[..., None] * t1 + p2[..., None] * t2 + p3[..., None] * vh
    ne = np.stack(np.broadcast_arrays(ax * nh[..., 0], ay * nh[..., 1], np.maximum(nh[..., 2], 0.0)), axis=-1)
    return ne / vectors.norm(ne, keepdims=True)


def pdf_ggx_vndf(h: ArrayLike, v: ArrayLike, alpha_x: ArrayLike, alpha_y: ArrayLike | None = None) -> NDArray:
    """Solid-angle pdf of visible normals: G1(v) max(v.h, 0) D(h) / v.z (Heitz 2018 eq. 3)."""
    h = np.asarray(h, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    ax = np.maximum(np.asarray(alpha_x, dtype=np.float64), ALPHA_MIN)
    ay = ax if alpha_y is None else np.maximum(np.asarray(alpha_y, dtype=np.float64), ALPHA_MIN)
    d = d_ggx_anisotropic(h[..., 2], h[..., 0], h[..., 1], ax, ay)
    v_dot_h = np.maximum(vectors.dot(v, h), 0.0)
    return smith_g1_ggx(v, ax, ay) * v_dot_h * d / np.maximum(v[..., 2], 1e-300)
