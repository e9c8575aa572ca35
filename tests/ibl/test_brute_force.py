"""The brute-force reference itself, against closed forms, on maps larger than one of its chunks."""

import numpy as np
import pytest

from pbrtool.ibl.brute_force import irradiance_reference, prefiltered_reference
from pbrtool.ibl.environment import Environment
from tests.common import latlong_directions, unit_vectors

# 256 x 128 texels: two chunks of 16384, so a sum kept over the last chunk only is caught
WIDTH, HEIGHT = 256, 128


def test_a_constant_map_prefilters_and_irradiates_to_its_constant():
    env = Environment("latlong", np.full((HEIGHT, WIDTH, 3), [0.5, 1.0, 2.0], np.float32))
    d = unit_vectors(12, seed=5)
    assert np.allclose(prefiltered_reference(d, env, 0.3), [0.5, 1.0, 2.0], rtol=1e-9)
    # E/pi of a constant radiance L is L: (1/pi) integral of max(n.l, 0) over the sphere is 1
    assert np.allclose(irradiance_reference(d, env), [0.5, 1.0, 2.0], rtol=2e-3)


def test_irradiance_of_a_linear_map_is_the_closed_form():
    """L(l) = 1 + l.a gives E(n)/pi = 1 + (2/3) n.a: the integral of l (n.l)+ over the sphere is 2 pi n / 3."""
    a = np.array([0.3, -0.5, 0.4])
    d = latlong_directions(WIDTH, HEIGHT)
    env = Environment("latlong", (1 + d @ a)[..., None].repeat(3, -1).astype(np.float32))
    n = unit_vectors(20, seed=6)
    expected = 1 + (2 / 3) * (n @ a)
    assert irradiance_reference(n, env)[:, 1] == pytest.approx(expected, abs=2e-3)
