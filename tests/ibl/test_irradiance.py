import numpy as np
import pytest

from pbrtool.ibl import envmap, procedural
from pbrtool.ibl.brute_force import irradiance_reference
from pbrtool.ibl.environment import Environment
from pbrtool.ibl.gpu_cube import face_directions
from pbrtool.ibl.irradiance import irradiance_at, irradiance_cube, irradiance_faces, sh_irradiance
from pbrtool.shading import sh
from tests.common import latlong_directions, latlong_solid_angles, texels_in_chunks, unit_vectors
from tests.tolerances import EXACT


def test_constant_environment():
    env = Environment("latlong", procedural.uniform(64, 32, (2.0, 1.0, 0.5)))
    cube = irradiance_cube(env, 8, 8)
    assert cube.dtype == np.float32 and cube.shape == (6, 8, 8, 3)
    assert np.allclose(cube, [2.0, 1.0, 0.5], rtol=1e-6)
    source = np.full((6, 4, 4, 3), [2.0, 1.0, 0.5])
    assert np.allclose(irradiance_at(unit_vectors(20), source), [2.0, 1.0, 0.5], rtol=1e-12)  # no light list
    # 6144 directions against a 32-face source: more than two chunks of directions (1365 each)
    assert np.allclose(irradiance_faces(env, 32), [2.0, 1.0, 0.5], rtol=1e-6)
    # the projection sums texels (midpoint rule per cell): on 64 x 32 texels the l >= 1
    # coefficients of a constant come out near 1e-3 instead of 0
    assert np.allclose(sh.evaluate(sh_irradiance(env), unit_vectors()), [2.0, 1.0, 0.5], rtol=1e-3)


@pytest.mark.slow
def test_irradiance_cube_matches_brute_force_on_a_sun_map():
    env = Environment("latlong", procedural.sky_with_sun(256))
    cube = irradiance_cube(env, 16)
    d = envmap.cube_directions(16).reshape(-1, 3)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    reference = irradiance_reference(d, env)
    relative = np.abs(cube.reshape(-1, 3) - reference) / reference
    assert relative.max() < 5e-3


def test_sh_is_a_band_limited_approximation_on_a_sun_map():
    """Measured on sky_with_sun(256) at 400 random directions: SH irradiance is off by a median
    14 %, 90th percentile 89 %, max 240 % (relative to the brute-force irradiance): three bands
    cannot hold a sun's terminator, and their ringing dominates the dim side. Use the
    irradiance cube (or the prefiltered level L-1) when there is a sun."""
    env = Environment("latlong", procedural.sky_with_sun(256))
    d = unit_vectors(400)
    reference = irradiance_reference(d, env)
    relative = np.abs(sh.evaluate(sh_irradiance(env), d) - reference).max(axis=1) / reference.max(axis=1)
    assert 0.05 < np.median(relative) < 0.3
    assert relative.max() > 1.0  # it really is this far off: report it, do not hide it


@pytest.mark.parametrize("width, rotation", [(64, 0.0), (256, 37.0), (128, -90.0), (7, 0.0), (2, 0.0),
                                             (600, 10.0)])  # 300 rows: more than one chunk of rows
def test_latlong_sh_is_the_texel_by_texel_sum(width, rotation):
    """The factored lat-long projection against the plain sum of L Y(w) dw over every texel."""
    image = np.random.default_rng(width).random((max(width // 2, 1), width, 3)).astype(np.float32)
    env = Environment("latlong", image, rotation=rotation)
    d = envmap.rotate_y(envmap.latlong_directions(width, image.shape[0]), rotation).reshape(-1, 3)
    omega = envmap.latlong_solid_angles(width, image.shape[0]).reshape(-1)
    total = (sh.sh_basis(d) * omega[:, None]).T @ image.reshape(-1, 3).astype(np.float64)
    assert np.allclose(sh_irradiance(env), sh.irradiance_coefficients(total), rtol=EXACT, atol=EXACT)


def test_gpu_irradiance_faces_of_a_linear_map():
    """L = 1 + 0.5 x: E/pi = 1 + 0.5 (2/3) n_x exactly (band 1, factor 2/3), at every GPU texel center;
    without mirroring the faces hold the map flipped in x."""
    d = envmap.latlong_directions(128, 64)
    env = Environment("latlong", (1 + 0.5 * d[..., :1] * [1, 2, 0]).astype(np.float32))
    n = face_directions(4).reshape(6, 4, 4, 3)
    expected = 1 + 0.5 * (2 / 3) * n[..., :1] * [1, 2, 0]
    faces = irradiance_faces(env, 4, 16)
    assert faces.shape == (6, 4, 4, 3) and faces.dtype == np.float32
    assert np.abs(faces - expected).max() < 2e-3
    flipped = irradiance_faces(env, 4, 16, mirror=False)
    assert np.abs(flipped - (1 + 0.5 * (2 / 3) * -n[..., :1] * [1, 2, 0])).max() < 2e-3


def test_a_sun_texel_adds_its_exact_cosine_term():
    """A dim 64 x 32 map with one texel 10,000 x brighter (split off as a light): E/pi at every GPU
    texel center against the plain sum (1/pi) sum L w max(n.l, 0) over the map's texels."""
    image = np.full((32, 64, 3), 0.01, np.float32)
    image[10, 20] = [100.0, 60.0, 30.0]
    env = Environment("latlong", image)
    n = face_directions(4).reshape(-1, 3)
    d = latlong_directions(64, 32).reshape(-1, 3)
    omega = latlong_solid_angles(64, 32).reshape(-1)
    expected = np.maximum(n @ d.T, 0.0) @ (image.reshape(-1, 3).astype(np.float64) * omega[:, None]) / np.pi
    got = irradiance_faces(env, 4).reshape(-1, 3)
    # measured 4.4e-6 (the dim part's quadrature); the sun adds up to 0.27 here
    assert np.abs(got - expected).max() < 1e-4
    assert expected.max() > 0.25


def test_sh_of_a_cube_map_sums_every_chunk_of_texels(monkeypatch):
    """A constant cube: by the cube's symmetries every l >= 1 moment of its texels vanishes, so
    E/pi is the constant exactly, whatever the chunks the texels come in."""
    texels_in_chunks(monkeypatch, 8 * 5)
    env = Environment("cube", np.full((6, 8, 8, 3), [2.0, 1.0, 0.5], np.float32))
    assert np.allclose(sh.evaluate(sh_irradiance(env), unit_vectors(50)), [2.0, 1.0, 0.5], rtol=1e-12)
