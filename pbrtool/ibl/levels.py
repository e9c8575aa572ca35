"""Which prefiltered mip levels a roughness reads (Filament.md, "Pre-filtering the environment
map": lod = (L - 1) r (2 - r)). Plain Python, no NumPy: `pbrtool lint` uses it for scenes and
starts without loading NumPy.
"""

from __future__ import annotations

import math

__all__ = ["DEFAULT_LEVELS", "lod_for", "levels_read"]

DEFAULT_LEVELS = 5  # prefiltered levels of pbrtool's files: faces 256 to 16


def lod_for(perceptual_roughness: float, levels: int) -> float:
    """Filament's continuous mip level lod = (L-1) r (2 - r), clamped to [0, L-1] (the inverse of
    r_k = 1 - sqrt(1 - k/(L-1)))."""
    last = levels - 1
    return float(min(max(last * perceptual_roughness * (2.0 - perceptual_roughness), 0.0), last))


def levels_read(perceptual_roughness: float, levels: int) -> set[int]:
    """The (at most two) levels a trilinear lookup at this roughness reads."""
    lod = lod_for(perceptual_roughness, levels)
    return {int(math.floor(lod)), min(int(math.ceil(lod)), levels - 1)}
