"""pbrtool.ibl.quadrature's Gauss-Legendre rules against SciPy's and against exact integrals."""

import numpy as np
import pytest
from scipy.special import roots_legendre

from pbrtool.ibl.quadrature import gauss_legendre


@pytest.mark.parametrize("count", [1, 2, 3, 8, 24, 96, 192, 512])
def test_the_rule_is_scipys(count):
    nodes, weights = gauss_legendre(count)
    expected_nodes, expected_weights = roots_legendre(count)
    assert np.abs(nodes - expected_nodes).max() < 1e-15
    assert np.abs(weights - expected_weights).max() < 1e-11 * expected_weights.max()  # of the largest weight


@pytest.mark.parametrize("count", [1, 3, 10])
def test_an_n_point_rule_integrates_every_degree_below_2n_exactly(count):
    """int_-1^1 x^k dx = 2 / (k + 1) for even k, 0 for odd k, up to k = 2n - 1; not at 2n."""
    nodes, weights = gauss_legendre(count)
    for k in range(2 * count):
        assert np.dot(weights, nodes**k) == pytest.approx(2.0 / (k + 1) if k % 2 == 0 else 0.0, abs=1e-14)
    assert abs(np.dot(weights, nodes ** (2 * count)) - 2.0 / (2 * count + 1)) > 1e-6


def test_a_rule_is_read_only_and_needs_a_node():
    nodes, weights = gauss_legendre(4)
    with pytest.raises(ValueError):
        nodes[0] = 0.0
    with pytest.raises(ValueError, match="at least one node"):
        gauss_legendre(0)
