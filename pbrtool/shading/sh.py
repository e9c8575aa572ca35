"""Real spherical harmonics, 3 bands (9 coefficients), for diffuse irradiance (Ramamoorthi and
Hanrahan 2001, "An efficient representation for irradiance environment maps").

Basis Y_i(x, y, z) for unit directions, in this order (index: l, m, formula):
    0: 0, 0   0.282095                      (1/2) sqrt(1/pi)
    1: 1,-1   0.488603 y                    sqrt(3/(4 pi)) y
    2: 1, 0   0.488603 z
    3: 1, 1   0.488603 x
    4: 2,-2   1.092548 x y                  (1/2) sqrt(15/pi) x y
    5: 2,-1   1.092548 y z
    6: 2, 0   0.315392 (3 z^2 - 1)          (1/4) sqrt(5/pi) (3 z^2 - 1)
    7: 2, 1   1.092548 x z
    8: 2, 2   0.546274 (x^2 - y^2)          (1/4) sqrt(15/pi) (x^2 - y^2)
Float64.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["BASIS", "sh_basis", "project", "project_moments", "MONOMIALS", "irradiance_coefficients", "evaluate",
           "COSINE_LOBE_BANDS", "SHADER_SCALE", "to_shader", "from_shader", "mirror_x", "SHADER_NAMES"]

BASIS = (
    (0, 0, "0.282095"),
    (1, -1, "0.488603*y"),
    (1, 0, "0.488603*z"),
    (1, 1, "0.488603*x"),
    (2, -2, "1.092548*x*y"),
    (2, -1, "1.092548*y*z"),
    (2, 0, "0.315392*(3*z*z-1)"),
    (2, 1, "1.092548*x*z"),
    (2, 2, "0.546274*(x*x-y*y)"),
)
# Clamped-cosine convolution per band, A_l / pi (Ramamoorthi and Hanrahan 2001 eq. 8-9): pi, 2pi/3, pi/4.
COSINE_LOBE_BANDS = np.array([1.0, 2.0 / 3.0, 0.25])


def sh_basis(directions: NDArray) -> NDArray:
    """The 9 real SH basis functions at unit directions [..., 3] -> [..., 9] (Ramamoorthi and Hanrahan 2001 eq. 3)."""
    d = np.asarray(directions, dtype=np.float64)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    c0 = 0.5 * np.sqrt(1.0 / np.pi)
    c1 = np.sqrt(3.0 / (4.0 * np.pi))
    c2 = 0.5 * np.sqrt(15.0 / np.pi)
    c3 = 0.25 * np.sqrt(5.0 / np.pi)
    c4 = 0.25 * np.sqrt(15.0 / np.pi)
    return np.stack([
        np.full_like(x, c0), c1 * y, c1 * z, c1 * x,
        c2 * x * y, c2 * y * z, c3 * (3.0 * z * z - 1.0), c2 * x * z, c4 * (x * x - y * y),
    ], axis=-1)


# The basis as a linear map of the monomials of degree <= 2 (the formulas of BASIS, term by term):
# Y(d) = BASIS_FROM_MONOMIALS @ m(d), m = (1, x, y, z, xy, yz, zz, xz, xx, yy).
MONOMIALS = ("1", "x", "y", "z", "xy", "yz", "zz", "xz", "xx", "yy")
_C0, _C1 = 0.5 * np.sqrt(1.0 / np.pi), np.sqrt(3.0 / (4.0 * np.pi))
_C2, _C3, _C4 = 0.5 * np.sqrt(15.0 / np.pi), 0.25 * np.sqrt(5.0 / np.pi), 0.25 * np.sqrt(15.0 / np.pi)
BASIS_FROM_MONOMIALS = np.array([
    # 1     x    y    z    xy   yz   zz       xz   xx   yy
    [_C0, 0, 0, 0, 0, 0, 0, 0, 0, 0],
    [0, 0, _C1, 0, 0, 0, 0, 0, 0, 0],
    [0, 0, 0, _C1, 0, 0, 0, 0, 0, 0],
    [0, _C1, 0, 0, 0, 0, 0, 0, 0, 0],
    [0, 0, 0, 0, _C2, 0, 0, 0, 0, 0],
    [0, 0, 0, 0, 0, _C2, 0, 0, 0, 0],
    [-_C3, 0, 0, 0, 0, 0, 3 * _C3, 0, 0, 0],
    [0, 0, 0, 0, 0, 0, 0, _C2, 0, 0],
    [0, 0, 0, 0, 0, 0, 0, 0, _C4, -_C4],
])


def project_moments(moments: NDArray) -> NDArray:
    """L_i = sum_j L_j Y_i(w_j) dw_j from the moments sum_j L_j m(w_j) dw_j [10, C]
    (Ramamoorthi and Hanrahan 2001 eq. 3, term by term)."""
    return BASIS_FROM_MONOMIALS @ moments


def project(directions: NDArray, solid_angles: NDArray, radiance: NDArray) -> NDArray:
    """L_i = sum_j L(w_j) Y_i(w_j) dw_j: [9, C] coefficients of radiance samples (a quadrature)."""
    basis = sh_basis(directions) * np.asarray(solid_angles, np.float64)[..., None]
    return basis.reshape(-1, 9).T @ np.asarray(radiance, np.float64).reshape(-1, radiance.shape[-1])


def irradiance_coefficients(radiance_coefficients: NDArray) -> NDArray:
    """c_i = (A_l / pi) L_i, so that E(n)/pi = sum_i c_i Y_i(n) (Ramamoorthi and Hanrahan 2001 eq. 7)."""
    bands = np.repeat(COSINE_LOBE_BANDS, [1, 3, 5])
    return radiance_coefficients * bands[:, None]


def evaluate(coefficients: NDArray, directions: NDArray) -> NDArray:
    """sum_i c_i Y_i(d): [..., C] for coefficients [9, C]."""
    return sh_basis(directions) @ coefficients


# Filament's shader (shading_lit.fs, Irradiance_SphericalHarmonics) evaluates
#   sh[0] + sh[1] y + sh[2] z + sh[3] x + sh[4] yx + sh[5] yz + sh[6] (3 z^2 - 1) + sh[7] zx + sh[8] (x^2 - y^2)
# so cmgen's "irradiance, pre-scaled base" coefficients (--sh-shader, IndirectLight::Builder::
# irradiance(3, sh)) are c_i times the constant of Y_i: the basis constants are folded in.
SHADER_SCALE = np.array([_C0, _C1, _C1, _C1, _C2, _C2, _C3, _C2, _C4])
SHADER_NAMES = ("L00", "L1-1", "L10", "L11", "L2-2", "L2-1", "L20", "L21", "L22")


def to_shader(coefficients: NDArray) -> NDArray:
    """Pre-scaled coefficients for Filament's shader from c_i (E/pi = sum c_i Y_i): c_i K_i."""
    return np.asarray(coefficients, np.float64) * SHADER_SCALE[:, None]


def from_shader(prescaled: NDArray) -> NDArray:
    """c_i from Filament's pre-scaled coefficients (the inverse of to_shader)."""
    return np.asarray(prescaled, np.float64) / SHADER_SCALE[:, None]


def mirror_x(coefficients: NDArray) -> NDArray:
    """Coefficients of the environment flipped in x, L'(x, y, z) = L(-x, y, z): the basis
    functions odd in x (x, xy, xz) change sign."""
    out = np.array(coefficients, np.float64, copy=True)
    out[[3, 4, 7]] *= -1.0
    return out
