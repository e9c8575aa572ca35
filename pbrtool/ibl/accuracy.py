"""Measured accuracy of prefiltered levels against brute force, as the benchmarks define it and
the scene bakes record it: at random directions d, |P(d) - P_ref(d)| (max over RGB) divided by
max over RGB of P_ref(d), where P_ref sums every source texel with its solid angle
(pbrtool.ibl.brute_force). Levels are read as a renderer reads them (bilinear cube lookups).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pbrtool.ibl import envmap
from pbrtool.ibl.brute_force import prefiltered_reference
from pbrtool.ibl.environment import Environment

__all__ = ["random_directions", "relative_error", "LevelErrors", "prefilter_errors"]


def random_directions(count: int, seed: int = 0) -> NDArray:
    """`count` unit vectors, uniform on the sphere, from a seeded generator."""
    d = np.random.default_rng(seed).normal(size=(count, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def relative_error(value: NDArray, reference: NDArray) -> NDArray:
    """|value - reference| (max over RGB) / max over RGB of the reference, per direction."""
    return np.abs(value - reference).max(axis=-1) / np.maximum(reference.max(axis=-1), 1e-12)


@dataclass
class LevelErrors:
    """Relative errors per level (level index -> errors at the directions)."""

    errors: dict[int, NDArray]
    directions: int

    def pooled(self) -> NDArray:
        return np.concatenate(list(self.errors.values())) if self.errors else np.zeros(0)

    def median(self) -> float:
        pooled = self.pooled()
        return float(np.median(pooled)) if pooled.size else 0.0

    def p90(self) -> float:
        pooled = self.pooled()
        return float(np.percentile(pooled, 90)) if pooled.size else 0.0

    def by_level(self) -> dict[int, tuple[float, float]]:
        """Level -> (median, 90th percentile) relative error."""
        return {k: (float(np.median(e)), float(np.percentile(e, 90))) for k, e in self.errors.items()}


def prefilter_errors(environment: Environment, levels: Sequence[NDArray | None], roughness: Sequence[float],
                     directions: NDArray, only: set[int] | None = None) -> LevelErrors:
    """Errors of the cube levels (level 0, the mirror, is skipped) against brute force."""
    errors = {}
    for k, level in enumerate(levels):
        if k == 0 or level is None or (only is not None and k not in only):
            continue
        reference = prefiltered_reference(directions, environment, float(roughness[k]) ** 2)
        errors[k] = relative_error(envmap.cube_lookup(level, directions), reference)
    return LevelErrors(errors, len(directions))
