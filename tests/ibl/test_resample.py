"""resample_to_cube against the smooth function the map samples: each edge-sampled cube texel averages
the map over its cell, which for a smooth map is its value at the texel's direction to O(cell^2)."""

import numpy as np
import pytest

from pbrtool.ibl import envmap
from pbrtool.ibl.environment import Environment, resample_to_cube, split_bright
from tests.common import latlong_directions, spy_on_environment, texels_in_chunks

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


# OpenEXR's cube faces, written out here: texel (i, j) of face f at plane coordinates (a, b)
FACE_VECTORS = [lambda a, b: (np.ones_like(a), a, b), lambda a, b: (-np.ones_like(a), a, b),
                lambda a, b: (a, np.ones_like(a), b), lambda a, b: (a, -np.ones_like(a), b),
                lambda a, b: (a, b, np.ones_like(a)), lambda a, b: (a, b, -np.ones_like(a))]


def _on_face(face, a, b):
    d = np.stack(np.broadcast_arrays(*FACE_VECTORS[face](a, b)), -1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _plane_cell_mean(f, face, center_a, center_b, half, n=48):
    """Solid-angle mean of f over the square [center +- half]^2 of a face's plane (past the face's
    edges too), by Gauss-Legendre quadrature with the plane-to-sphere Jacobian (1 + a^2 + b^2)^(-3/2)."""
    x, w = np.polynomial.legendre.leggauss(n)
    a, b = np.meshgrid(center_a + half * x, center_b + half * x)
    weight = np.outer(w, w) * (1 + a**2 + b**2) ** -1.5
    return float((f(_on_face(face, a, b)) * weight).sum() / weight.sum())


@pytest.mark.parametrize("size", [2, 3])
def test_summed_cells_reach_half_a_cell_past_their_face_edge(size):
    """Where the source is fine, a texel is the mean over its cell: the square of side 2/(S - 1)
    around it in its face's plane, which for texels on a face's edge reaches past the edge onto the
    next face (the edges are shared). 1024 x 512 into faces of 2 and 3."""
    env = Environment("latlong", radiance(latlong_directions(1024, 512))[..., None].astype(np.float32))
    cube = resample_to_cube(env, size)[..., 0]
    half = 1.0 / (size - 1)
    c = np.linspace(-1, 1, size)
    expected = np.array([[[_plane_cell_mean(radiance, f, c[i], c[j], half) for i in range(size)]
                          for j in range(size)] for f in range(6)])
    # measured 2.1e-4 and 5.2e-4 (the source's texels); edge cells reaching a third or a half cell less far,
    # or a whole cell further, are off by 2.3e-2 to 4.6e-2
    assert np.abs(cube - expected).max() < 1.5e-3


@pytest.mark.parametrize("width, height, summed", [(12, 8, True), (19, 5, False), (10, 6, False)])
def test_texels_are_summed_where_the_source_is_twice_as_fine(monkeypatch, width, height, summed):
    """Faces of 2 (24 texels): a source of 96 texels, 4 per cube texel, is summed; 95 or 60 are looked up."""
    seen = spy_on_environment(monkeypatch)
    cube = resample_to_cube(Environment("latlong", np.ones((height, width, 3), np.float32)), 2)
    assert (seen["texels"] > 0) is summed and (not seen["lookups"]) is summed
    assert cube.dtype == np.float32 and np.allclose(cube, 1.0)


@pytest.mark.parametrize("width, height, size, samples", [(4, 2, 8, 2), (6, 4, 2, 2), (10, 6, 2, 3)])
def test_supersampling_takes_about_one_and_a_half_lookups_per_source_texel(monkeypatch, width, height, size,
                                                                            samples):
    """ceil(1.5 sqrt(source texels / cube texels)) lookups across each cell, 2 to 4 (8 texels into
    384: 2; 24 into 24: 2; 60 into 24: 3)."""
    seen = spy_on_environment(monkeypatch)
    resample_to_cube(Environment("latlong", np.ones((height, width, 3), np.float32)), size)
    assert sum(len(d) for d in seen["lookups"]) == 6 * size * size * samples**2


@pytest.mark.parametrize("size", [2, 3])
def test_supersampled_cells_are_read_on_a_grid_over_the_cell(monkeypatch, size):
    """A coarse source: each texel's cell, the square [c - h, c + h]^2 with h = 1/(S - 1), is read at
    the midpoints of a 2 x 2 grid over it; points past the face's edge are read on the edge."""
    seen = spy_on_environment(monkeypatch)
    resample_to_cube(Environment("latlong", np.ones((2, 4, 3), np.float32)), size)
    assert len(seen["lookups"]) == 6
    c = np.linspace(-1, 1, size)
    offsets = np.array([-0.5, 0.5]) / (size - 1)
    for face, got in enumerate(seen["lookups"]):
        got = got.reshape(size, size, 4, 3)
        got = got / np.linalg.norm(got, axis=-1, keepdims=True)
        for j in range(size):
            for i in range(size):
                a, b = np.meshgrid(np.clip(c[i] + offsets, -1, 1), np.clip(c[j] + offsets, -1, 1))
                expected = _on_face(face, a.ravel(), b.ravel())
                assert np.allclose(np.sort(got[j, i], axis=0), np.sort(expected, axis=0), atol=1e-12)


def test_a_coarse_source_gives_a_float32_cube():
    cube = resample_to_cube(Environment("latlong", np.ones((4, 8, 3), np.float32)), 4)
    assert cube.dtype == np.float32 and cube.shape == (6, 4, 4, 3)


def test_cells_no_source_texel_reaches_take_the_value_at_their_texel():
    """A 1000 x 2 map has texels on the poles only: the other texels read the map in their own
    direction. The map rises linearly from left to right, so a read is (1/2 - longitude / 2 pi)(W - 1)."""
    width, size = 1000, 4
    image = np.broadcast_to(np.arange(width, dtype=np.float32)[None, :, None], (2, width, 3)).copy()
    cube = resample_to_cube(Environment("latlong", image), size)
    c = np.linspace(-1, 1, size)
    a, b = np.meshgrid(c, c)
    for face in (0, 1, 4, 5):
        d = _on_face(face, a, b)
        longitude = np.arctan2(d[..., 0], d[..., 2])
        inner = (slice(1, -1), slice(None)) if face < 2 else (slice(None), slice(None))
        expected = (0.5 - longitude / (2 * np.pi)) * (width - 1)
        assert np.allclose(cube[face][inner][..., 0], expected[inner], rtol=1e-5), face


def test_a_bright_texel_lands_in_the_one_cell_that_holds_it():
    """A cube source whose only light is the +X face's center texel: summed into faces of 3, only
    the +X center texel is lit (the other faces see that direction at infinity)."""
    source = np.zeros((6, 9, 9, 3), np.float32)
    source[0, 4, 4] = 1.0
    cube = resample_to_cube(Environment("cube", source), 3)
    lit = np.argwhere(cube[..., 0] > 0)
    assert lit.tolist() == [[0, 1, 1]]


def test_a_turned_environment_is_read_in_its_own_frame():
    """Turned by 90 degrees, what the map holds at +Z is seen at +X (DESIGN.md: +Z towards +X)."""
    d = latlong_directions(256, 128)
    env = Environment("latlong", np.stack([d[..., 2], d[..., 0], d[..., 1]], -1).astype(np.float32), rotation=90.0)
    got = env.lookup(np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))
    assert np.allclose(got, [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0]], atol=2e-3)


@pytest.mark.parametrize("chunk", [None, 5])
def test_a_cube_environments_texels_are_every_texel_once(chunk):
    size = 5
    image = np.random.default_rng(4).random((6, size, size, 3)).astype(np.float32)
    env = Environment("cube", image)
    parts = list(env.texels() if chunk is None else env.texels(chunk))
    directions = np.concatenate([p[0] for p in parts])
    omega = np.concatenate([p[1] for p in parts])
    values = np.concatenate([p[2] for p in parts])
    assert len(directions) == 6 * size * size and omega.sum() == pytest.approx(4 * np.pi)
    expected = envmap.cube_directions(size).reshape(-1, 3)
    assert np.allclose(directions, expected / np.linalg.norm(expected, axis=1, keepdims=True))
    assert np.array_equal(values, image.reshape(-1, 3))


def test_split_bright_of_a_cube_map():
    """One bright texel at the +X face's center of a dim cube of 5: its power is its value times its
    cell's solid angle (quadrature here), and the smooth part keeps the cube's shape."""
    size = 5
    image = np.full((6, size, size, 3), 0.01, np.float32)
    image[0, 2, 2] = [4.0, 2.0, 1.0]
    smooth, lights = split_bright(Environment("cube", image))
    assert smooth.image.shape == image.shape and smooth.image[0, 2, 2].max() == 0
    assert lights.directions.tolist() == [[1.0, 0.0, 0.0]]
    x, w = np.polynomial.legendre.leggauss(40)
    a = 0.25 * x  # the center texel's cell: [-1/4, 1/4]^2 on the plane x = 1
    omega = float(np.sum(np.outer(0.25 * w, 0.25 * w) / (1 + a[:, None] ** 2 + a[None, :] ** 2) ** 1.5))
    assert lights.power[0] == pytest.approx(np.array([4.0, 2.0, 1.0]) * omega, rel=1e-9)
