"""BRDF terms of Filament's material model, vectorized over any leading shape.

Every function takes NumPy arrays (or scalars) that broadcast together and returns an array of
their common shape and floating dtype: float32 in gives float32 out (enough for shading),
float64 in gives float64 out (use it for bakes). Inputs are cosines clamped to [0, 1] by the
caller, except where a docstring says otherwise. No term returns NaN or Inf for inputs in
[0, 1]: singular limits (alpha -> 0, grazing angles) are bounded by ALPHA_MIN and the dtype's
smallest normal number.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "ALPHA_MIN",
    "d_ggx",
    "d_ggx_anisotropic",
    "v_smith_ggx_correlated",
    "v_smith_ggx_correlated_fast",
    "v_smith_ggx_correlated_anisotropic",
    "f_schlick",
    "fd_lambert",
    "fd_burley",
    "v_kelemen",
    "d_charlie",
    "v_neubelt",
    "anisotropic_alphas",
]

# alpha below this is treated as this: a mirror's NDF is a Dirac delta with no finite density.
# 1e-7 is perceptual roughness 3e-4, under the smallest texel center of a 1024-wide DFG table,
# and keeps D <= 1/(pi alpha^2) ~ 3e13 finite in float32.
ALPHA_MIN = 1e-7


def _tiny(array: NDArray) -> float:
    """Smallest normal number of the array's dtype: the floor of denominators that vanish only
    at exactly grazing angles (a larger floor would bias bakes at NoV = 1e-7)."""
    return float(np.finfo(array.dtype).tiny)


def _float(*values: ArrayLike) -> list[NDArray]:
    """Arrays of one floating dtype: that of the typed (NumPy) inputs, float64 for plain Python
    numbers alone, never below float32. Python scalars do not widen float32 arrays."""
    typed = [v for v in values if isinstance(v, (np.ndarray, np.generic))]
    dtype = np.result_type(*typed) if typed else np.dtype(np.float64)
    if not np.issubdtype(dtype, np.floating):
        dtype = np.dtype(np.float64)
    elif dtype == np.float16:
        dtype = np.dtype(np.float32)
    return [np.asarray(v, dtype=dtype) for v in values]


def _sin2_theta(n_dot_h: NDArray, given: ArrayLike | None) -> NDArray:
    """|n x h|^2: the caller's value when it has one, else 1 - NoH^2 (clamped at 0)."""
    if given is None:
        return np.maximum(1.0 - n_dot_h * n_dot_h, 0.0)
    return np.asarray(given, dtype=n_dot_h.dtype)


def d_ggx(n_dot_h: ArrayLike, alpha: ArrayLike, one_minus_n_dot_h_sq: ArrayLike | None = None) -> NDArray:
    """GGX normal distribution D(h) (Filament.md eq. 'D_GGX'; Walter et al. 2007).

    D = alpha^2 / (pi (NoH^2 (alpha^2 - 1) + 1)^2), written as Filament's
    (alpha / (|n x h|^2 + (NoH alpha)^2))^2 / pi. Pass `one_minus_n_dot_h_sq` = |n x h|^2 when
    it is known from the half vector's tangent components: 1 - NoH^2 loses all precision in
    float32 near NoH = 1, exactly where a smooth surface's peak is.
    """
    n_dot_h, alpha = _float(n_dot_h, alpha)
    alpha = np.maximum(alpha, ALPHA_MIN)
    one_minus = _sin2_theta(n_dot_h, one_minus_n_dot_h_sq)
    a = n_dot_h * alpha
    k = alpha / (one_minus + a * a)
    return k * k * (1.0 / np.pi)


def d_ggx_anisotropic(
    n_dot_h: ArrayLike, t_dot_h: ArrayLike, b_dot_h: ArrayLike, at: ArrayLike, ab: ArrayLike
) -> NDArray:
    """Anisotropic GGX D(h) (Filament.md eq. 'D_GGX_Anisotropic'; Burley 2012).

    D = 1 / (pi at ab (ToH^2/at^2 + BoH^2/ab^2 + NoH^2)^2), in Filament's form
    a2^3 / (pi at ab ... ) that stays finite for small alphas.
    """
    n_dot_h, t_dot_h, b_dot_h, at, ab = _float(n_dot_h, t_dot_h, b_dot_h, at, ab)
    at = np.maximum(at, ALPHA_MIN)
    ab = np.maximum(ab, ALPHA_MIN)
    a2 = at * ab
    v2 = (ab * t_dot_h) ** 2 + (at * b_dot_h) ** 2 + (a2 * n_dot_h) ** 2
    w2 = a2 / np.maximum(v2, np.finfo(v2.dtype).tiny)
    return a2 * w2 * w2 * (1.0 / np.pi)


def v_smith_ggx_correlated(n_dot_v: ArrayLike, n_dot_l: ArrayLike, alpha: ArrayLike) -> NDArray:
    """Height-correlated Smith visibility V = G / (4 NoV NoL) (Filament.md eq. 'V_SmithGGXCorrelated'; Heitz 2014)."""
    n_dot_v, n_dot_l, alpha = _float(n_dot_v, n_dot_l, alpha)
    a2 = alpha * alpha
    ggx_l = n_dot_v * np.sqrt((n_dot_l - n_dot_l * a2) * n_dot_l + a2)
    ggx_v = n_dot_l * np.sqrt((n_dot_v - n_dot_v * a2) * n_dot_v + a2)
    return 0.5 / np.maximum(ggx_v + ggx_l, _tiny(n_dot_v))


def v_smith_ggx_correlated_fast(n_dot_v: ArrayLike, n_dot_l: ArrayLike, alpha: ArrayLike) -> NDArray:
    """Approximate height-correlated Smith visibility, no square roots
    (Filament.md eq. 'V_SmithGGXCorrelatedFast'; Hammon 2017)."""
    n_dot_v, n_dot_l, alpha = _float(n_dot_v, n_dot_l, alpha)
    ggx_v = n_dot_l * (n_dot_v * (1.0 - alpha) + alpha)
    ggx_l = n_dot_v * (n_dot_l * (1.0 - alpha) + alpha)
    return 0.5 / np.maximum(ggx_v + ggx_l, _tiny(n_dot_v))


def v_smith_ggx_correlated_anisotropic(
    at: ArrayLike,
    ab: ArrayLike,
    t_dot_v: ArrayLike,
    b_dot_v: ArrayLike,
    t_dot_l: ArrayLike,
    b_dot_l: ArrayLike,
    n_dot_v: ArrayLike,
    n_dot_l: ArrayLike,
) -> NDArray:
    """Anisotropic height-correlated Smith visibility
    (Filament.md eq. 'V_SmithGGXCorrelated_Anisotropic'; Heitz 2014)."""
    at, ab, t_dot_v, b_dot_v, t_dot_l, b_dot_l, n_dot_v, n_dot_l = _float(
        at, ab, t_dot_v, b_dot_v, t_dot_l, b_dot_l, n_dot_v, n_dot_l
    )
    lambda_v = n_dot_l * np.sqrt((at * t_dot_v) ** 2 + (ab * b_dot_v) ** 2 + n_dot_v * n_dot_v)
    lambda_l = n_dot_v * np.sqrt((at * t_dot_l) ** 2 + (ab * b_dot_l) ** 2 + n_dot_l * n_dot_l)
    return 0.5 / np.maximum(lambda_v + lambda_l, _tiny(n_dot_v))


def anisotropic_alphas(alpha: ArrayLike, anisotropy: ArrayLike) -> tuple[NDArray, NDArray]:
    """Tangent and bitangent roughness at = alpha (1 + a), ab = alpha (1 - a)
    (Filament.md 'Anisotropic model'; Kulla 2017)."""
    alpha, anisotropy = _float(alpha, anisotropy)
    at = np.maximum(alpha * (1.0 + anisotropy), ALPHA_MIN)
    ab = np.maximum(alpha * (1.0 - anisotropy), ALPHA_MIN)
    return at, ab


def f_schlick(u: ArrayLike, f0: ArrayLike, f90: ArrayLike = 1.0) -> NDArray:
    """Schlick Fresnel F = f0 + (f90 - f0)(1 - u)^5, u = VoH (Filament.md eq. 'F_Schlick'; Schlick 1994).

    Broadcasts u against f0: pass u[..., None] with an RGB f0 of shape [..., 3].
    """
    u, f0, f90 = _float(u, f0, f90)
    x = 1.0 - u
    x2 = x * x
    return f0 + (f90 - f0) * (x2 * x2 * x)


def fd_lambert(shape: tuple = (), dtype=np.float64) -> NDArray:
    """Lambertian diffuse 1/pi (Filament.md eq. 'Fd_Lambert')."""
    return np.full(shape, 1.0 / np.pi, dtype=dtype)


def fd_burley(n_dot_v: ArrayLike, n_dot_l: ArrayLike, l_dot_h: ArrayLike, alpha: ArrayLike) -> NDArray:
    """Disney diffuse (Filament.md eq. 'Fd_Burley'; Burley 2012), alpha = perceptual roughness^2."""
    n_dot_v, n_dot_l, l_dot_h, alpha = _float(n_dot_v, n_dot_l, l_dot_h, alpha)
    f90 = 0.5 + 2.0 * alpha * l_dot_h * l_dot_h
    light = f_schlick(n_dot_l, 1.0, f90)
    view = f_schlick(n_dot_v, 1.0, f90)
    return light * view * (1.0 / np.pi)


def v_kelemen(l_dot_h: ArrayLike) -> NDArray:
    """Clear-coat visibility V = 1 / (4 LoH^2) (Filament.md eq. 'V_Kelemen'; Kelemen 2001)."""
    (l_dot_h,) = _float(l_dot_h)
    return 0.25 / np.maximum(l_dot_h * l_dot_h, _tiny(l_dot_h))


def d_charlie(n_dot_h: ArrayLike, alpha: ArrayLike, one_minus_n_dot_h_sq: ArrayLike | None = None) -> NDArray:
    """Charlie sheen NDF D = (2 + 1/alpha) sin(theta_h)^(1/alpha) / (2 pi)
    (Filament.md eq. 'D_Charlie'; Estevez and Kulla 2017).

    Unlike Filament's fp16 shader, sin^2 is not floored at 2^-7: this is the exact distribution.
    """
    n_dot_h, alpha = _float(n_dot_h, alpha)
    alpha = np.maximum(alpha, ALPHA_MIN)
    sin2h = _sin2_theta(n_dot_h, one_minus_n_dot_h_sq)
    inv_alpha = 1.0 / alpha
    return (2.0 + inv_alpha) * sin2h ** (0.5 * inv_alpha) * (1.0 / (2.0 * np.pi))


def v_neubelt(n_dot_v: ArrayLike, n_dot_l: ArrayLike) -> NDArray:
    """Cloth visibility V = 1 / (4 (NoL + NoV - NoL NoV)) (Filament.md eq. 'V_Neubelt'; Neubelt and Pettineo 2013)."""
    n_dot_v, n_dot_l = _float(n_dot_v, n_dot_l)
    return 1.0 / np.maximum(4.0 * (n_dot_l + n_dot_v - n_dot_l * n_dot_v), _tiny(n_dot_v))
