import shutil
import subprocess

import numpy as np
import pytest

from pbrtool.ibl import envmap
from pbrtool.io.images import read_image, write_exr
from tests.common import latlong_directions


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
