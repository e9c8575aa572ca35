"""resample_to_cube against the smooth function the map samples: each edge-sampled cube texel averages
the map over its cell, which for a smooth map is its value at the texel's direction to O(cell^2)."""

import numpy as np
import pytest

from pbrtool.ibl import envmap
from pbrtool.ibl.environment import Environment, resample_to_cube
from tests.common import latlong_directions

A = np.array([0.3, -0.5, 0.4])
B = np.array([0.6, 0.7, -0.2]) / np.linalg.norm([0.6, 0.7, -0.2])
# measured 2e-3 to 4e-3 (the cell average against the center value, and the source's own texels)
SMOOTH = 8e-3


def radiance(d):
    return 1 + 0.5 * (d @ A) + 0.3 * (d @ B) ** 2


def _expected(size):
    d = envmap.unit_cube_directions(size).reshape(6, size, size, 3)
    return radiance(d / np.linalg.norm(d, axis=-1, keepdims=True))


@pytest.mark.parametrize(("width", "size"), [(64, 32), (128, 32), (512, 32), (512, 16), (1024, 32)])
@pytest.mark.parametrize("rows_per_chunk", [None, 37])  # environment.texels' own chunks, and many small ones
def test_a_smooth_map_resamples_to_its_values_at_the_cube_texels(monkeypatch, width, size, rows_per_chunk):
    if rows_per_chunk:
        texels = Environment.texels
        monkeypatch.setattr(Environment, "texels", lambda self, chunk=0: texels(self, chunk=width * rows_per_chunk))
    d = latlong_directions(width, width // 2)
    values = radiance(d)
    env = Environment("latlong", np.stack([values, 2 * values, 0.5 * values], -1).astype(np.float32))
    cube = resample_to_cube(env, size).astype(np.float64)
    expected = _expected(size)
    for channel, factor in enumerate((1.0, 2.0, 0.5)):
        assert np.abs(cube[..., channel] - factor * expected).max() <= SMOOTH * factor


def test_a_fine_noisy_map_is_averaged_over_each_cell_and_keeps_its_energy():
    """1024 x 512 uniform noise into a 16 cube: ~340 source texels per cell, so each cube texel is
    their mean (sd 0.29 / sqrt(340) = 0.016; a point lookup would keep the noise's 0.29), and the
    cube holds the map's integral over the sphere."""
    env = Environment("latlong", np.random.default_rng(8).uniform(0.0, 1.0, (512, 1024, 3)).astype(np.float32))
    cube = resample_to_cube(env, 16).astype(np.float64)
    assert cube.std(axis=(0, 1, 2)).max() < 0.05
    omega = envmap.cube_solid_angles(16)
    total = (cube * omega[None, ..., None]).sum(axis=(0, 1, 2))
    source = (env.image * env.solid_angles()[..., None]).sum(axis=(0, 1))
    assert total == pytest.approx(source, rel=0.03)
