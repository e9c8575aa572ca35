"""resample_to_cube against the smooth function the map samples: each edge-sampled cube texel averages
the map over its cell, which for a smooth map is its value at the texel's direction to O(cell^2)."""

import numpy as np
import pytest

from pbrtool.ibl import envmap
from pbrtool.ibl.environment import Environment, resample_to_cube, split_bright
from tests.common import latlong_directions, texels_in_chunks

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
        texels_in_chunks(monkeypatch, width * rows_per_chunk)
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


def _turned(d, degrees):
    """About +Y, +Z towards +X for positive angles (DESIGN.md: environment rotation)."""
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    return d @ np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])


@pytest.mark.parametrize("rotation", [0.0, 30.0])
def test_directions_at_are_the_texels_directions(rotation):
    rng = np.random.default_rng(2)
    latlong = Environment("latlong", np.ones((12, 40, 3), np.float32), rotation)  # not 2:1, to tell the axes apart
    rows, columns = rng.integers(0, 12, 50), rng.integers(0, 40, 50)
    expected = _turned(latlong_directions(40, 12)[rows, columns], rotation)
    assert latlong.directions_at(rows, columns) == pytest.approx(expected, abs=1e-12)
    cube = Environment("cube", np.ones((6, 8, 8, 3), np.float32), rotation)
    rows, columns = rng.integers(0, 48, 50), rng.integers(0, 8, 50)
    got = cube.directions_at(rows, columns)
    assert np.linalg.norm(got, axis=1) == pytest.approx(1.0, abs=1e-12)
    assert got == pytest.approx(cube.directions(slice(None))[rows, columns], abs=1e-12)
    unturned = envmap.cube_directions(8).reshape(48, 8, 3)[rows, columns]
    unturned /= np.linalg.norm(unturned, axis=1, keepdims=True)
    assert got == pytest.approx(_turned(unturned, rotation), abs=1e-12)


def _dim_map(width=64, height=32, level=0.01):
    """A dark map (mean well under 1) on which bright texels are placed by hand."""
    return np.full((height, width, 3), level, np.float32)


def test_split_bright_takes_texels_above_32_times_the_mean_by_default():
    image = _dim_map()
    image[10, 5] = [0.0, 0.5, 0.0]  # ~45x the mean: a light
    image[20, 30] = [0.25, 0.0, 0.0]  # ~22x: stays in the map
    env = Environment("latlong", image)
    smooth, lights = split_bright(env)
    mean = float((image.max(-1) * env.solid_angles()).sum() / env.solid_angles().sum())
    assert 32 * mean < 0.5 and 0.25 < 32 * mean  # the two texels sit either side of the default threshold
    assert len(lights.power) == 1 and smooth.image[10, 5].max() == 0 and smooth.image[20, 30, 0] == 0.25
    assert lights.power[0] == pytest.approx(image[10, 5] * env.solid_angles()[10, 5], rel=1e-12)
    assert lights.directions[0] == pytest.approx(latlong_directions(64, 32)[10, 5], abs=1e-12)
    # a texel at 32.5x the mean (the mean counting it) is a light too
    omega = env.solid_angles()
    share = omega[16, 40] / omega.sum()
    image[16, 40] = 32.5 * mean / (1 - 32.5 * share)
    before = float((image.max(-1) * omega).sum() / omega.sum())
    assert 32 * before < image[16, 40, 0] < 33 * before
    assert len(split_bright(Environment("latlong", image))[1].power) == 2
    image[16, 40] = 0.01
    # the parts add up to the input
    light = np.zeros_like(image)
    light[10, 5] = image[10, 5]
    assert np.array_equal(smooth.image + light, image)


def test_split_bright_keeps_the_brightest_when_there_are_too_many():
    image = _dim_map()
    for k in range(10):
        image[5 + k, 3] = 1.0 + k  # ten lights, the brightest at row 14
    env = Environment("latlong", image)
    smooth, lights = split_bright(env, max_lights=4)
    assert len(lights.power) == 4
    assert sorted(np.round(lights.power.max(axis=1) / env.solid_angles()[11:15, 3], 6)) == [7.0, 8.0, 9.0, 10.0]
    assert smooth.image[5:11, 3].min() >= 1.0 and smooth.image[11:15, 3].max() == 0


def test_split_bright_allows_8192_lights_by_default():
    image = _dim_map(1024, 512, 1e-4)
    rows, columns = np.divmod(np.arange(8193) * 63, 1024)  # 1.6 % of the texels: ~0.5x their value is the threshold
    image[rows, columns] = 50.0
    smooth, lights = split_bright(Environment("latlong", image))
    assert len(lights.power) == 8192


def test_a_black_map_has_no_lights():
    env = Environment("latlong", np.zeros((8, 16, 3), np.float32))
    smooth, lights = split_bright(env)
    assert len(lights.power) == 0 and len(lights.directions) == 0 and not smooth.image.any()
