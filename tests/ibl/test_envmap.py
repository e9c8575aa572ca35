import shutil
import subprocess

import numpy as np
import pytest

from pbrtool.ibl import envmap
from pbrtool.io.images import read_image, write_exr
from tests.common import latlong_directions, unit_vectors


def test_latlong_follows_openexr():
    """ImfEnvmap: pixel (0, 0) is latitude +pi/2, longitude +pi; the center column is +Z;
    a quarter from the left is +X."""
    w, h = 9, 5
    d = envmap.latlong_directions(w, h)
    assert np.allclose(d[0, 0], [0, 1, 0], atol=1e-12)
    assert np.allclose(d[2, 4], [0, 0, 1])
    assert np.allclose(d[2, 2], [1, 0, 0])
    assert np.allclose(d[2, 6], [-1, 0, 0])
    assert np.allclose(d[2, 0], [0, 0, -1]) and np.allclose(d[2, 8], [0, 0, -1])
    x, y = envmap.latlong_position(d, w, h)
    grid_y, grid_x = np.mgrid[0:h, 0:w]
    inner = (grid_y > 0) & (grid_y < h - 1) & (grid_x > 0) & (grid_x < w - 1)
    assert np.allclose(x[inner], grid_x[inner]) and np.allclose(y[inner], grid_y[inner])


@pytest.mark.parametrize("w, h", [(8, 4), (64, 32), (3, 2)])
def test_latlong_solid_angles_sum_to_the_sphere(w, h):
    assert envmap.latlong_solid_angles(w, h).sum() == pytest.approx(4 * np.pi)


@pytest.mark.parametrize("size", [1, 2, 5, 64])
def test_cube_solid_angles_sum_to_the_sphere(size):
    assert 6 * envmap.cube_solid_angles(size).sum() == pytest.approx(4 * np.pi)


def test_cube_solid_angle_of_a_cell_matches_quadrature():
    """The analytic cell solid angle against int dA / (1 + a^2 + b^2)^(3/2)."""
    size = 5
    omega = envmap.cube_solid_angles(size)
    x, w = np.polynomial.legendre.leggauss(40)
    lo, hi = 0.25, 0.75  # cell of texel (3, 3): center 0.5, half width 0.25
    a = lo + (hi - lo) * (x + 1) / 2
    wa = (hi - lo) / 2 * w
    A, B = np.meshgrid(a, a)
    integral = np.sum(np.outer(wa, wa) / (1 + A**2 + B**2) ** 1.5)
    assert omega[3, 3] == pytest.approx(integral, rel=1e-10)


def test_cube_faces_point_the_right_way():
    d = envmap.cube_directions(3)
    centers = d[:, 1, 1]
    assert np.allclose(centers, [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    face, i, j = envmap.cube_position(d[:, 1, 1], 3)
    assert face.tolist() == [0, 1, 2, 3, 4, 5] and np.allclose(i, 1) and np.allclose(j, 1)


def test_cube_image_round_trip_and_face_placement():
    cube = np.random.default_rng(1).random((6, 4, 4, 3))
    image = envmap.cube_to_image(cube)
    assert image.shape == (24, 4, 3)
    assert np.array_equal(envmap.image_to_cube(image), cube)
    # ImfEnvmap: -Y face is stored as is (column i, row j)
    assert np.array_equal(image[12:16], cube[3])


def test_lookups_reproduce_a_linear_function():
    f = lambda d: 2.0 + d[..., :1] * 0.5 + d[..., 1:2] * 0.25 - d[..., 2:3] * 0.125
    ll = f(envmap.latlong_directions(257, 129))
    rng = np.random.default_rng(2)
    probe = rng.normal(size=(200, 3))
    probe /= np.linalg.norm(probe, axis=1, keepdims=True)
    assert np.allclose(envmap.latlong_lookup(ll, probe), f(probe), atol=2e-4)
    cube_dirs = envmap.cube_directions(65)
    cube = f(cube_dirs / np.linalg.norm(cube_dirs, axis=-1, keepdims=True))
    assert np.allclose(envmap.cube_lookup(cube, probe), f(probe), atol=2e-4)


def test_rotation_turns_z_towards_x():
    assert np.allclose(envmap.rotate_y(np.array([0.0, 0.0, 1.0]), 90), [1, 0, 0])


@pytest.mark.parametrize("degrees", [1.0, -30.0, 0.5])
def test_rotation_by_small_and_negative_angles_is_the_rotation_matrix(degrees):
    """Right-handed rotation about +Y: x' = x cos + z sin, z' = -x sin + z cos."""
    d = unit_vectors(50, seed=32)
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    matrix = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    assert np.allclose(envmap.rotate_y(d, degrees), d @ matrix.T, atol=1e-15)


@pytest.mark.skipif(shutil.which("exrenvmap") is None, reason="needs exrenvmap (Debian package openexr)")
def test_our_cube_layout_agrees_with_openexr_exrenvmap(tmp_path):
    """Write a cube of a smooth, asymmetric function in our layout; OpenEXR's exrenvmap turns it
    into a lat-long map that must match the same function in our lat-long layout."""
    f = lambda d: np.concatenate([1.5 + d[..., :1], 1.5 + d[..., 1:2], 1.5 + d[..., 2:3]], axis=-1)
    size = 64
    d = envmap.cube_directions(size)
    cube = f(d / np.linalg.norm(d, axis=-1, keepdims=True)).astype(np.float32)
    write_exr(tmp_path / "cube.exr", envmap.cube_to_image(cube), channels=["R", "G", "B"],
              attributes={"textureformat": "CubeFace Environment"})
    subprocess.run(["exrenvmap", "-l", "-w", "128", str(tmp_path / "cube.exr"), str(tmp_path / "ll.exr")],
                   check=True, capture_output=True)
    converted, _ = read_image(tmp_path / "ll.exr")
    expected = f(envmap.latlong_directions(128, 64))
    assert converted.shape == expected.shape
    # measured 1.9e-3 (exrenvmap filters); a transposed face is off by 1.1
    assert np.max(np.abs(converted[..., :3] - expected)) < 5e-3


def test_cube_to_latlong_reads_the_cube_in_openexrs_latlong_directions():
    f = lambda d: 2.0 + d[..., :1] * [0.5, 1.0] + d[..., 1:2] * [0.25, 0.0] - d[..., 2:3] * [0.125, 0.5]
    cube_dirs = envmap.cube_directions(33)
    cube = f(cube_dirs / np.linalg.norm(cube_dirs, axis=-1, keepdims=True))
    image = envmap.cube_to_latlong(cube)
    assert image.shape == (66, 132, 2) and image.dtype == np.float32
    assert np.abs(image - f(latlong_directions(132, 66))).max() < 2e-3


# OpenEXR's ImfEnvmap.cpp, written out here for the cases the tests below need:
# LatLongMap::latLong puts a map of one row on latitude 0 and one of one column on longitude 0;
# CubeMap::direction puts a face of one texel at (0, 0) in the face; faceAndPixelPosition takes
# the major axis with ties going to x, then y (|x| >= |y| and |x| >= |z|, else |y| >= |z|).
def openexr_face(r) -> int:
    a = [abs(v) for v in r]
    axis = 0 if a[0] >= a[1] and a[0] >= a[2] else (1 if a[1] >= a[2] else 2)
    return 2 * axis + (0 if r[axis] > 0 else 1)


@pytest.mark.parametrize("w, h", [(1, 1), (5, 1), (1, 5), (2, 3)])
def test_maps_of_one_or_two_rows_or_columns_follow_openexr(w, h):
    latitude, longitude = envmap.latlong_angles(w, h)
    assert latitude.shape == (h,) and longitude.shape == (w,)
    expected_lat = [0.0] if h == 1 else np.pi / 2 - np.pi * np.arange(h) / (h - 1)
    expected_lon = [0.0] if w == 1 else np.pi - 2 * np.pi * np.arange(w) / (w - 1)
    assert np.allclose(latitude, expected_lat, atol=1e-15) and np.allclose(longitude, expected_lon, atol=1e-15)
    d = envmap.latlong_directions(w, h)
    assert d.shape == (h, w, 3) and np.allclose(np.linalg.norm(d, axis=-1), 1)


def test_a_one_texel_face_looks_down_its_axis():
    assert np.allclose(envmap.cube_directions(1)[:, 0, 0],
                       [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], atol=0)


@pytest.mark.parametrize("w, h", [(3, 2), (5, 3), (6, 4), (2, 3)])
def test_latlong_solid_angles_are_the_cells_areas(w, h):
    """Each pixel's cell (half cells on the first and last rows and columns), integrated
    numerically: the integral of cos(latitude) over the cell's latitudes times its longitudes."""
    from scipy.integrate import quad

    omega = envmap.latlong_solid_angles(w, h)
    step_lat, step_lon = np.pi / (h - 1), 2 * np.pi / (w - 1)
    for y in range(h):
        lat = np.pi / 2 - y * step_lat
        band = quad(np.cos, max(lat - step_lat / 2, -np.pi / 2), min(lat + step_lat / 2, np.pi / 2))[0]
        for x in range(w):
            width = step_lon / 2 if x in (0, w - 1) else step_lon
            assert omega[y, x] == pytest.approx(band * width, rel=1e-12)


@pytest.mark.parametrize("w, h", [(1, 1), (4, 1), (1, 4), (2, 1)])
def test_degenerate_maps_share_the_sphere(w, h):
    omega = envmap.latlong_solid_angles(w, h)
    assert omega.shape == (h, w) and omega.sum() == pytest.approx(4 * np.pi)
    assert envmap.latlong_solid_angles(w, h, slice(0, 1)).shape == (1, w)


def test_cube_position_breaks_ties_as_openexr():
    ties = np.array([[1, 1, 0], [1, 0, 1], [0, 1, 1], [1, 1, 1], [-1, -1, 0], [-1, 0, -1], [0, -1, -1],
                     [0, -1, 1], [-1, 1, -1]], float)
    size = 5
    face, i, j = envmap.cube_position(ties, size)
    assert face.tolist() == [openexr_face(r) for r in ties]
    # on +X the position in face is ((y/|x| + 1)/2, (z/|x| + 1)/2) (S - 1): (1, 1, 0) lies on its edge i = S - 1
    assert (i[0], j[0]) == (size - 1, (size - 1) / 2)


def test_cube_position_of_the_zero_direction_is_some_texel():
    """A zero vector (a degenerate normal) has no face; it must still land inside the cube, not on NaN."""
    face, i, j = envmap.cube_position(np.zeros((1, 3)), 5)
    assert 0 <= face[0] < 6 and 0 <= i[0] <= 4 and 0 <= j[0] <= 4
    assert np.isfinite(envmap.cube_lookup(np.ones((6, 5, 5, 1)), np.zeros((1, 3)))).all()


def test_cube_position_keeps_the_shape_of_its_directions():
    """Directions shaped [6, S, S, 3] (the cube's own texels): each interior texel finds itself."""
    size = 5
    face, i, j = envmap.cube_position(envmap.cube_directions(size), size)
    inner = (slice(None), slice(1, -1), slice(1, -1))
    grid_j, grid_i = np.mgrid[0:size, 0:size]
    assert np.array_equal(face[inner], np.broadcast_to(np.arange(6)[:, None, None], face.shape)[inner])
    assert np.allclose(i[inner], np.broadcast_to(grid_i, i.shape)[inner])
    assert np.allclose(j[inner], np.broadcast_to(grid_j, j.shape)[inner])


def test_positions_of_float32_directions_are_computed_in_float64():
    """The module computes in float64 whatever the input: positions of float32 directions equal
    the float64 formulas evaluated on the same (exactly widened) values."""
    d32 = unit_vectors(500, seed=31).astype(np.float32)
    d = d32.astype(np.float64)
    w, h = 4096, 2048
    x, y = envmap.latlong_position(d32, w, h)
    lon = np.arctan2(d[:, 0], d[:, 2])
    lat = np.arcsin(d[:, 1] / np.linalg.norm(d, axis=1))
    assert np.abs(x - (0.5 - lon / (2 * np.pi)) * (w - 1)).max() < 1e-9
    assert np.abs(y - (0.5 - lat / np.pi) * (h - 1)).max() < 1e-9
    size = 1024
    face, i, j = envmap.cube_position(d32, size)
    for n, r in enumerate(d[:50]):
        f = openexr_face(r)
        axis = f // 2
        a, b = (r[1], r[2]) if axis == 0 else ((r[0], r[2]) if axis == 1 else (r[0], r[1]))
        assert face[n] == f
        assert abs(i[n] - (a / abs(r[axis]) + 1) / 2 * (size - 1)) < 1e-9
        assert abs(j[n] - (b / abs(r[axis]) + 1) / 2 * (size - 1)) < 1e-9


def test_bilinear_on_two_texel_wide_and_high_images():
    image = np.array([[[0.0], [2.0]], [[4.0], [10.0]]])
    assert envmap.bilinear(image, np.array([0.5]), np.array([0.5]))[0, 0] == pytest.approx(4.0)
    assert envmap.bilinear(image, np.array([0.25]), np.array([1.0]))[0, 0] == pytest.approx(5.5)
    row = np.array([[[1.0], [3.0], [7.0]]])  # one row: no vertical step
    assert envmap.bilinear(row, np.array([1.5]), np.array([0.0]))[0, 0] == pytest.approx(5.0)
