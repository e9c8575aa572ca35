"""Gauss-Legendre rules on [-1, 1], by Golub and Welsch (1969): the nodes are the eigenvalues of
the symmetric tridiagonal Jacobi matrix of the Legendre recurrence (off-diagonal k / sqrt(4 k^2 - 1),
k = 1 .. n - 1, zero diagonal), each weight 2 v_0^2 with v the node's unit eigenvector. An n-point
rule integrates polynomials of degree up to 2n - 1 exactly. Nodes are accurate to rounding, and
weights to 1e-11 of the largest at 500 nodes (tests/ibl/test_quadrature.py, against SciPy).

NumPy's own rule (numpy.polynomial.legendre.leggauss) gives the same nodes, but importing
numpy.polynomial costs a bake 30 ms of start-up; numpy.linalg is loaded with NumPy anyway.
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray

__all__ = ["gauss_legendre"]


@functools.cache
def gauss_legendre(count: int) -> tuple[NDArray, NDArray]:
    """(nodes ascending, weights) of the `count`-point rule on [-1, 1], float64, read-only."""
    if count < 1:
        raise ValueError(f"a Gauss-Legendre rule needs at least one node, not {count}")
    k = np.arange(1, count, dtype=np.float64)
    jacobi = np.diag(k / np.sqrt(4.0 * k * k - 1.0), 1)
    nodes, vectors = np.linalg.eigh(jacobi + jacobi.T)
    nodes = 0.5 * (nodes - nodes[::-1])  # exactly symmetric about 0, as the rule is
    weights = vectors[0] ** 2
    weights = weights + weights[::-1]
    weights *= 2.0 / np.sum(weights)  # they sum to the interval's length, 2
    for array in (nodes, weights):
        array.flags.writeable = False
    return nodes, weights
