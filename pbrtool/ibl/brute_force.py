"""The reference for prefiltering and irradiance: a sum over every source texel weighted by its
solid angle (DESIGN.md "Prefiltered environment"). Slow by design (texels x directions); for
tests and benchmarks on small maps or few directions. Float64.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pbrtool.ibl.environment import Environment
from pbrtool.ibl.prefilter import ggx_lobe

__all__ = ["prefiltered_reference", "irradiance_reference"]


def _weighted_sum(directions: NDArray, environment: Environment, kernel) -> tuple[NDArray, NDArray]:
    numerator = np.zeros((len(directions), 3))
    denominator = np.zeros(len(directions))
    for texel_directions, omega, radiance in environment.texels(chunk=1 << 14):
        w = kernel(directions @ texel_directions.T) * omega[None, :]
        numerator += w @ radiance.astype(np.float64)
        denominator += w.sum(axis=1)
    return numerator, denominator


def prefiltered_reference(directions: NDArray, environment: Environment, alpha: float) -> NDArray:
    """sum_j L_j w_j K(d . l_j) / sum_j w_j K(d . l_j), K the GGX lobe with n = v = d."""
    numerator, denominator = _weighted_sum(directions, environment, lambda c: ggx_lobe(c, alpha))
    return numerator / denominator[:, None]


def irradiance_reference(directions: NDArray, environment: Environment) -> NDArray:
    """E(n)/pi = (1/pi) sum_j L_j w_j <n . l_j>: the radiance a white Lambertian surface reflects."""
    numerator, _ = _weighted_sum(directions, environment, lambda c: np.maximum(c, 0.0))
    return numerator / np.pi
