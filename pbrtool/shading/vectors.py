"""Algebra on arrays of 3-vectors [..., 3] (the last axis holds x, y, z).

NumPy reduces a last axis of length 3 (`np.sum(a * b, -1)`, `np.linalg.norm(a, axis=-1)`) with an
inner loop of 3 elements per vector, 6-8x slower than three explicit products and two sums. These
functions give the same bits as those calls: the same products, summed left to right, and for
the cross product NumPy's own formula (a1 b2 - a2 b1, a2 b0 - a0 b2, a0 b1 - a1 b0). `largest`
is `a.max(axis=-1)` the same way (a maximum is exact; NaN propagates as there).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["dot", "norm", "cross", "largest"]


def dot(a: NDArray, b: NDArray, keepdims: bool = False) -> NDArray:
    """a . b over the last axis ([...], or [..., 1] with `keepdims`)."""
    p = np.multiply(a, b)
    out = p[..., 0] + p[..., 1]
    out += p[..., 2]
    return out[..., None] if keepdims else out


def norm(a: NDArray, keepdims: bool = False) -> NDArray:
    """Euclidean length |a| over the last axis."""
    return np.sqrt(dot(a, a, keepdims))


def cross(a: NDArray, b: NDArray) -> NDArray:
    """a x b over the last axis (broadcasting the others)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    shape = np.broadcast_shapes(np.shape(a), np.shape(b))
    out = np.empty(shape, np.result_type(a, b))
    np.subtract(a1 * b2, a2 * b1, out=out[..., 0])
    np.subtract(a2 * b0, a0 * b2, out=out[..., 1])
    np.subtract(a0 * b1, a1 * b0, out=out[..., 2])
    return out


def largest(a: NDArray) -> NDArray:
    """The largest of the last axis's three components (a color's brightest channel)."""
    return np.maximum(np.maximum(a[..., 0], a[..., 1]), a[..., 2])
