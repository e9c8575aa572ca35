"""GPU cube faces against OpenGL 4.6 section 8.13's table, written out here one direction at a time.

Table 8.19 ("Selection of cube map images"): the major axis picks the face, and
    +X: sc = -rz, tc = -ry    -X: sc = rz, tc = -ry    +Y: sc = rx, tc = rz
    -Y: sc = rx, tc = -rz     +Z: sc = rx, tc = -ry    -Z: sc = -rx, tc = -ry
with s = (sc/|ma| + 1)/2, t = (tc/|ma| + 1)/2; s runs along a row, t down the rows."""

from __future__ import annotations

import numpy as np
import pytest

from pbrtool.ibl import gpu_cube
from pbrtool.ibl.environment import Environment
from tests.common import latlong_directions, spy_on_environment, texels_in_chunks, unit_vectors

TABLE = {0: (0, lambda r: (-r[2], -r[1])), 1: (0, lambda r: (r[2], -r[1])), 2: (1, lambda r: (r[0], r[2])),
         3: (1, lambda r: (r[0], -r[2])), 4: (2, lambda r: (r[0], -r[1])), 5: (2, lambda r: (-r[0], -r[1]))}


def select(r) -> tuple[int, float, float]:
    """Face and (s, t) in [0, 1] of one direction, straight from the table (ties: x, then y, then z)."""
    a = [abs(v) for v in r]
    axis = 0 if a[0] >= a[1] and a[0] >= a[2] else (1 if a[1] >= a[2] else 2)
    face = 2 * axis + (0 if r[axis] > 0 else 1)
    sc, tc = TABLE[face][1](r)
    return face, (sc / a[axis] + 1) / 2, (tc / a[axis] + 1) / 2


def texel_of(r, size) -> int:
    face, s, t = select(r)
    i, j = min(int(s * size), size - 1), min(int(t * size), size - 1)
    return (face * size + j) * size + i


@pytest.mark.parametrize("size", [1, 2, 5])
def test_texel_centers_select_their_own_face_and_texel(size):
    d = gpu_cube.face_directions(size)
    assert d.shape == (6, size, size, 3) and np.allclose(np.linalg.norm(d, axis=-1), 1)
    for face in range(6):
        for j in range(size):
            for i in range(size):
                got_face, s, t = select(d[face, j, i])
                assert got_face == face
                assert (s, t) == pytest.approx(((i + 0.5) / size, (j + 0.5) / size))
    assert np.array_equal(gpu_cube.texel_index(d.reshape(-1, 3), size), np.arange(6 * size * size))


def test_texel_index_of_any_direction_follows_the_table():
    d = np.concatenate([unit_vectors(2000, seed=21), np.eye(3), -np.eye(3), [[1, 1, 0], [0, -1, 1], [1, 1, 1],
                        # on the far edges of a face, s or t = 1 (the last texel, not past it)
                        [1, 0, -1], [1, -1, 0], [1, -1, -1], [0, 1, 1], [-1, 0, 1], [1, -1, 1]]])
    for size in (1, 3, 8):
        assert gpu_cube.texel_index(d, size).tolist() == [texel_of(r, size) for r in d]


def test_without_mirroring_x_is_flipped():
    d = unit_vectors(300, seed=22)
    flipped = d * [-1, 1, 1]
    assert np.array_equal(gpu_cube.texel_index(d, 4, mirror=False), gpu_cube.texel_index(flipped, 4))
    assert np.allclose(gpu_cube.face_directions(3, mirror=False), gpu_cube.face_directions(3) * [-1, 1, 1])


def test_lookup_reads_texel_centers_and_interpolates_linearly_within_a_face():
    size = 6
    d = gpu_cube.face_directions(size)
    rng = np.random.default_rng(23)
    faces = rng.random((6, size, size, 2))
    assert np.allclose(gpu_cube.lookup(faces, d.reshape(-1, 3)), faces.reshape(-1, 2))
    # a field linear in (s, t) on each face is reproduced exactly between texel centers and held at the edges
    a, b, c = rng.random((3, 6))
    centers = (np.arange(size) + 0.5) / size
    s, t = np.meshgrid(centers, centers)
    linear = np.stack([a[f] + b[f] * s + c[f] * t for f in range(6)])[..., None]
    probes = unit_vectors(500, seed=24)
    expected = []
    for r in probes:
        face, s1, t1 = select(r)
        s1, t1 = np.clip(s1, centers[0], centers[-1]), np.clip(t1, centers[0], centers[-1])
        expected.append(a[face] + b[face] * s1 + c[face] * t1)
    assert np.allclose(gpu_cube.lookup(linear, probes)[:, 0], expected, atol=1e-12)
    for mirror in (True, False):  # the same texels, whichever way round
        m = np.array([1, 1, 1]) if mirror else np.array([-1, 1, 1])
        assert np.allclose(gpu_cube.lookup(faces, probes * m, mirror=mirror), gpu_cube.lookup(faces, probes))


def test_lookup_of_a_one_texel_face_is_that_texel():
    faces = np.arange(6.0).reshape(6, 1, 1, 1)
    assert gpu_cube.lookup(faces, np.vstack([np.eye(3), -np.eye(3)]))[:, 0].tolist() == [0, 2, 4, 1, 3, 5]


def cell_mean(f, size, face, j, i, n=24):
    """Solid-angle mean of f over one cell, by an n x n midpoint rule on the face with the Jacobian
    (1 + s^2 + t^2)^(-3/2) of the cube-to-sphere map."""
    u = -1 + 2 * (np.arange(n) + 0.5) / n
    s = -1 + 2 * (i + (u + 1) / 2) / size
    t = -1 + 2 * (j + (u + 1) / 2) / size
    s, t = np.meshgrid(s, t)
    one = np.ones_like(s)
    r = {0: (one, -t, -s), 1: (-one, -t, s), 2: (s, one, t), 3: (s, -one, -t), 4: (s, -t, one), 5: (-s, -t, -one)}
    v = np.stack(r[face], -1)
    w = (1 + s**2 + t**2) ** -1.5
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    return float((f(v) * w).sum() / w.sum())


def smooth(v):
    return 1.5 + v[..., 0] + 0.5 * v[..., 1] ** 2 - 0.7 * v[..., 2] * v[..., 0]


# the source's own error: texels assigned to cells by their centers (shrinks as the source's texel size),
# bilinear reads of a coarse source; measured 1.3e-3, 5.9e-3 and 1.7e-2 with this field (a wrong face,
# orientation or weight is off by 0.1 to 1)
@pytest.mark.parametrize("source, size, tolerance", [pytest.param(2048, 4, 1e-3, marks=pytest.mark.slow),
                                                    (1024, 4, 2e-3), (512, 8, 9e-3), (32, 8, 2.5e-2)])
def test_area_average_is_the_mean_over_each_cell(source, size, tolerance):
    """A fine source is summed into cells (1024x512 into faces of 4; 2048x1024 comes in two chunks of
    texels); a coarse one is supersampled."""
    env = Environment("latlong", smooth(latlong_directions(source, source // 2))[..., None].astype(np.float32))
    faces = gpu_cube.area_average(env, size)
    assert faces.dtype == np.float32 and faces.shape == (6, size, size, 1)
    expected = np.array([[[cell_mean(smooth, size, f, j, i) for i in range(size)] for j in range(size)]
                         for f in range(6)])
    assert np.abs(faces[..., 0] - expected).max() < tolerance
    flipped = gpu_cube.area_average(env, size, mirror=False)
    expected_flipped = np.array([[[cell_mean(lambda v: smooth(v * [-1, 1, 1]), size, f, j, i) for i in range(size)]
                                  for j in range(size)] for f in range(6)])
    assert np.abs(flipped[..., 0] - expected_flipped).max() < tolerance


def test_a_source_read_in_chunks_sums_into_the_same_cells(monkeypatch):
    """1024x512 in chunks of 32 rows (the path of sources past one default chunk): the same cell
    means as in one read, to float32 rounding, and the same as the cells' true means."""
    env = Environment("latlong", smooth(latlong_directions(1024, 512))[..., None].astype(np.float32))
    whole = gpu_cube.area_average(env, 4)
    texels_in_chunks(monkeypatch, 32 * 1024)
    chunked = gpu_cube.area_average(env, 4)
    assert np.allclose(chunked, whole, rtol=1e-5, atol=1e-6)
    expected = np.array([[[cell_mean(smooth, 4, f, j, i) for i in range(4)] for j in range(4)] for f in range(6)])
    assert np.abs(chunked[..., 0] - expected).max() < 2e-3


def test_area_average_keeps_a_constant_and_fills_empty_cells():
    env = Environment("latlong", np.full((8, 16, 3), [0.25, 1.0, 4.0], np.float32))
    for size in (2, 16):
        assert np.allclose(gpu_cube.area_average(env, size), [0.25, 1.0, 4.0], rtol=1e-6)
    env = Environment("latlong", np.full((64, 128, 3), [0.25, 1.0, 4.0], np.float32))
    assert np.allclose(gpu_cube.area_average(env, 16, samples=2), [0.25, 1.0, 4.0], rtol=1e-6)


def test_the_zero_direction_reads_some_texel():
    """A zero vector (a degenerate normal) has no face; it must still read a texel, not NaN."""
    index = gpu_cube.texel_index(np.zeros((1, 3)), 4)
    assert 0 <= index[0] < 6 * 16
    assert np.isfinite(gpu_cube.lookup(np.ones((6, 4, 4, 1)), np.zeros((1, 3)))).all()


@pytest.mark.parametrize("width, height, summed", [(12, 8, True), (19, 5, False), (10, 6, False)])
def test_texels_are_summed_where_the_source_is_twice_as_fine(monkeypatch, width, height, summed):
    """Faces of 2 (24 cells): 96 source texels, 4 per cell, are summed into cells; 95 or 60 are not."""
    seen = spy_on_environment(monkeypatch)
    env = Environment("latlong", np.ones((height, width, 3), np.float32))
    gpu_cube.area_average(env, 2)
    assert (seen["texels"] > 0) is summed and (not seen["lookups"]) is summed


@pytest.mark.parametrize("width, height, size, samples", [(4, 2, 8, 2), (6, 4, 2, 2), (10, 6, 2, 3)])
def test_supersampling_takes_about_one_and_a_half_lookups_per_source_texel(monkeypatch, width, height, size,
                                                                            samples):
    """The default: ceil(1.5 sqrt(source texels / cells)) lookups across each cell, 2 to 4
    (8 texels into 384 cells: 2; 24 into 24: 2; 60 into 24: 3)."""
    seen = spy_on_environment(monkeypatch)
    env = Environment("latlong", np.ones((height, width, 3), np.float32))
    gpu_cube.area_average(env, size)
    assert sum(len(d) for d in seen["lookups"]) == 6 * size * size * samples**2


@pytest.mark.parametrize("mirror", [True, False])
def test_cells_that_no_source_texel_reaches_take_the_value_at_their_center(mirror):
    """A 1000 x 2 map has texels on the poles only: the other cells read the map at their centers.
    The map rises linearly from left to right, so a read is (1/2 - longitude / 2 pi)(W - 1)."""
    width, size = 1000, 4
    image = np.broadcast_to(np.arange(width, dtype=np.float32)[None, :, None], (2, width, 3)).copy()
    faces = gpu_cube.area_average(Environment("latlong", image), size, mirror=mirror)
    centers = -1 + 2 * (np.arange(size) + 0.5) / size
    s, t = np.meshgrid(centers, centers)
    one = np.ones_like(s)
    for face, r in {0: (one, -t, -s), 1: (-one, -t, s), 4: (s, -t, one), 5: (-s, -t, -one)}.items():
        x = r[0] if mirror else -r[0]
        longitude = np.arctan2(x, r[2])
        expected = (0.5 - longitude / (2 * np.pi)) * (width - 1)
        assert np.allclose(faces[face, ..., 0], expected, rtol=1e-5), face
