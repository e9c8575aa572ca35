import numpy as np
import pytest

from pbrtool.shading import sh
from tests.common import latlong_directions, latlong_solid_angles, unit_vectors
from tests.tolerances import EXACT, FLOAT32


def sphere_rule(n_theta=64, n_phi=128):
    """Gauss-Legendre in cos(theta) on [-1, 0] and [0, 1] x uniform phi: exact for these
    polynomials, and for ones with a kink at the equator."""
    x, w = np.polynomial.legendre.leggauss(n_theta // 2)
    mu = np.concatenate([0.5 * (x - 1), 0.5 * (x + 1)])
    w = np.concatenate([0.5 * w, 0.5 * w])
    phi = 2 * np.pi * (np.arange(n_phi) + 0.5) / n_phi
    m, p = np.meshgrid(mu, phi, indexing="ij")
    s = np.sqrt(1 - m * m)
    d = np.stack([s * np.cos(p), s * np.sin(p), m], -1).reshape(-1, 3)
    weights = (w[:, None] * np.full(n_phi, 2 * np.pi / n_phi)[None, :]).reshape(-1)
    return d, weights


def test_basis_is_orthonormal():
    d, w = sphere_rule()
    y = sh.sh_basis(d)
    assert np.allclose((y * w[:, None]).T @ y, np.eye(9), atol=1e-10)


def test_basis_constants_are_the_published_ones():
    """The 6-digit constants written in the JSON (BASIS) match the exact normalization."""
    x, y, z = 0.36, 0.48, 0.8
    values = sh.sh_basis(np.array([x, y, z]))
    written = [eval(formula, {"x": x, "y": y, "z": z}) for _, _, formula in sh.BASIS]
    assert np.allclose(values, written, rtol=FLOAT32)


def test_constant_radiance_gives_constant_irradiance():
    """L = 1: L_00 = sqrt(4 pi), E/pi = 1 everywhere."""
    d, w = sphere_rule()
    coefficients = sh.project(d, w, np.ones((len(d), 1)))
    assert coefficients[0, 0] == pytest.approx(np.sqrt(4 * np.pi))
    assert np.allclose(coefficients[1:], 0, atol=EXACT)
    irradiance = sh.irradiance_coefficients(coefficients)
    assert np.allclose(sh.evaluate(irradiance, d), 1.0)


def test_cosine_lobe_closed_form():
    """L = max(z, 0): L_00 = sqrt(pi)/2, L_10 = sqrt(pi/3), L_20 = sqrt(5 pi)/8; and E/pi at the
    pole, from bands 0-2 only, is 1/4 + (2/3)(1/2) + (1/4)(5/16) = 127/192 (the whole series gives 2/3)."""
    d, w = sphere_rule(256, 64)
    radiance = np.maximum(d[:, 2:3], 0)
    c = sh.project(d, w, radiance)[:, 0]
    assert c[0] == pytest.approx(np.sqrt(np.pi) / 2, rel=1e-6)
    assert c[2] == pytest.approx(np.sqrt(np.pi / 3), rel=1e-6)
    assert c[6] == pytest.approx(np.sqrt(5 * np.pi) / 8, rel=1e-6)
    assert np.allclose(c[[1, 3, 4, 5, 7, 8]], 0, atol=1e-10)
    irradiance = sh.evaluate(sh.irradiance_coefficients(c[:, None]), np.array([[0, 0, 1.0]]))[0, 0]
    assert irradiance == pytest.approx(127 / 192, rel=1e-6)


def test_basis_from_monomials_is_the_basis():
    d = np.random.default_rng(3).normal(size=(500, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    x, y, z = d.T
    monomials = np.stack([np.ones_like(x), x, y, z, x * y, y * z, z * z, x * z, x * x, y * y])
    assert np.allclose(sh.BASIS_FROM_MONOMIALS @ monomials, sh.sh_basis(d).T, atol=1e-15)


def filament_shader(sh, n):
    """Filament's irradianceSH() in shading_lit.fs (bands 0-2), written out: the pre-scaled
    coefficients multiply bare polynomials."""
    x, y, z = n[:, 0], n[:, 1], n[:, 2]
    polynomials = [np.ones_like(x), y, z, x, y * x, y * z, 3 * z * z - 1, z * x, x * x - y * y]
    return sum(sh[i][None, :] * p[:, None] for i, p in enumerate(polynomials))


def test_shader_coefficients_are_what_filaments_shader_expects():
    c = np.random.default_rng(5).normal(size=(9, 3))
    n = unit_vectors(300, seed=6)
    assert np.allclose(filament_shader(sh.to_shader(c), n), sh.evaluate(c, n), atol=EXACT)
    assert np.allclose(sh.from_shader(sh.to_shader(c)), c, atol=1e-15)


def test_image_shaped_samples_project_like_a_list():
    """Directions [H, W, 3], solid angles [H, W], radiance [H, W, C]: constant radiance 1 over the
    whole sphere is L_00 = 4 pi Y_00 = 2 sqrt(pi) and nothing in the other bands (the lat-long grid
    is symmetric under x, y, z -> -x, -y, -z)."""
    directions, omega = latlong_directions(7, 5), latlong_solid_angles(7, 5)
    coefficients = sh.project(directions, omega, np.ones((5, 7, 3)))
    assert coefficients.shape == (9, 3)
    assert np.allclose(coefficients[0], 2 * np.sqrt(np.pi), rtol=EXACT)
    assert np.allclose(coefficients[1:4], 0, atol=EXACT)


def test_float32_directions_give_the_float64_basis():
    n32 = unit_vectors(100, seed=9).astype(np.float32)
    basis = sh.sh_basis(n32)
    assert basis.dtype == np.float64 and np.allclose(basis, sh.sh_basis(n32.astype(np.float64)), rtol=1e-12, atol=0)


def test_mirroring_integer_coefficients_gives_floats():
    c = [[1, 2, 3]] * 9
    mirrored = sh.mirror_x(c)
    assert mirrored.dtype == np.float64 and list(mirrored[:, 0]) == [1, 1, 1, -1, -1, 1, 1, -1, 1]


def test_mirroring_the_coefficients_is_mirroring_the_map():
    c = np.random.default_rng(7).normal(size=(9, 3))
    n = unit_vectors(300, seed=8)
    assert np.allclose(sh.evaluate(sh.mirror_x(c), n), sh.evaluate(c, n * [-1, 1, 1]), atol=EXACT)
    assert np.array_equal(c, np.random.default_rng(7).normal(size=(9, 3)))  # the input is not changed
