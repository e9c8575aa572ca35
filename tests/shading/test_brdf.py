import numpy as np
import pytest

from pbrtool.shading import brdf
from tests.tolerances import EXACT

TOLERANCE_NORMALIZATION = 1e-6


def graded_cosine_rule(alpha, count=200):
    """Gauss-Legendre in theta over panels graded around the NDF's width alpha."""
    edges = np.unique(np.clip(np.r_[0.0, alpha * np.geomspace(1e-3, 1e3, 25), np.pi / 2], 0, np.pi / 2))
    x, w = np.polynomial.legendre.leggauss(count)
    thetas, weights = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        thetas.append(0.5 * (b - a) * (x + 1) + a)
        weights.append(0.5 * (b - a) * w)
    return np.concatenate(thetas), np.concatenate(weights)


@pytest.mark.parametrize("alpha", [1e-3, 0.05, 0.3, 1.0])
def test_ggx_is_normalized(alpha):
    """int D(h) (n.h) dh = 1 over the hemisphere (Walter et al. 2007), by graded quadrature."""
    theta, w = graded_cosine_rule(alpha)
    sin2 = np.sin(theta) ** 2
    d = brdf.d_ggx(np.cos(theta), alpha, sin2)
    assert 2 * np.pi * np.sum(w * d * np.cos(theta) * np.sin(theta)) == pytest.approx(1.0, abs=TOLERANCE_NORMALIZATION)


@pytest.mark.parametrize("alpha", [0.01, 0.2, 0.7, 1.0])
def test_charlie_is_normalized(alpha):
    theta, w = graded_cosine_rule(0.5)
    d = brdf.d_charlie(np.cos(theta), alpha, np.sin(theta) ** 2)
    assert 2 * np.pi * np.sum(w * d * np.cos(theta) * np.sin(theta)) == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("at, ab", [(0.1, 0.1), (0.05, 0.4), (0.6, 0.2), (1.0, 0.3)])
def test_anisotropic_ggx_is_normalized_and_matches_isotropic(at, ab):
    theta, wt = graded_cosine_rule(min(at, ab), count=60)
    phi, wp = np.polynomial.legendre.leggauss(256)
    phi = np.pi * (phi + 1)
    wp = np.pi * wp
    t, p = np.meshgrid(theta, phi, indexing="ij")
    h = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1)
    d = brdf.d_ggx_anisotropic(h[..., 2], h[..., 0], h[..., 1], at, ab)
    integral = np.sum(wt[:, None] * wp[None, :] * d * np.cos(t) * np.sin(t))
    assert integral == pytest.approx(1.0, abs=1e-5)
    iso = brdf.d_ggx(h[..., 2], at, np.sin(t) ** 2)
    assert np.allclose(brdf.d_ggx_anisotropic(h[..., 2], h[..., 0], h[..., 1], at, at), iso, rtol=1e-10)


def smith_lambda(mu, alpha):
    """Heitz 2014 eq. 72 (GGX): Lambda = (-1 + sqrt(1 + alpha^2 tan^2 theta)) / 2."""
    tan2 = (1 - mu * mu) / (mu * mu)
    return 0.5 * (-1 + np.sqrt(1 + alpha * alpha * tan2))


@pytest.mark.parametrize("alpha", [0.01, 0.2, 0.5, 1.0])
def test_height_correlated_smith_matches_heitz(alpha):
    mu_v, mu_l = np.meshgrid(np.linspace(0.02, 1, 50), np.linspace(0.02, 1, 50))
    g2 = 1 / (1 + smith_lambda(mu_v, alpha) + smith_lambda(mu_l, alpha))
    assert np.allclose(brdf.v_smith_ggx_correlated(mu_v, mu_l, alpha), g2 / (4 * mu_v * mu_l), rtol=EXACT)


def test_fast_visibility_error_is_bounded():
    """Hammon's approximation, measured on NoV, NoL in [0.01, 1] and alpha in [0, 1]: max
    |V_fast/V - 1| is 0.281 (both grazing, NoV = NoL = 0.02, alpha = 0.025), median 0.060;
    exact at NoV = NoL = 1."""
    mu = np.linspace(0.01, 1, 100)
    mu_v, mu_l, alpha = np.meshgrid(mu, mu, np.linspace(0.0, 1.0, 41), indexing="ij")
    exact = brdf.v_smith_ggx_correlated(mu_v, mu_l, alpha)
    fast = brdf.v_smith_ggx_correlated_fast(mu_v, mu_l, alpha)
    relative = np.abs(fast / exact - 1)
    assert relative.max() < 0.29
    assert np.median(relative) < 0.065
    assert np.allclose(fast[-1, -1], exact[-1, -1])


def test_reciprocity():
    rng = np.random.default_rng(3)
    a, b, c, alpha = rng.random((4, 1000))
    assert np.allclose(brdf.v_smith_ggx_correlated(a, b, alpha), brdf.v_smith_ggx_correlated(b, a, alpha))
    assert np.allclose(brdf.v_smith_ggx_correlated_fast(a, b, alpha), brdf.v_smith_ggx_correlated_fast(b, a, alpha))
    assert np.allclose(brdf.fd_burley(a, b, c, alpha), brdf.fd_burley(b, a, c, alpha))
    assert np.allclose(brdf.v_neubelt(a, b), brdf.v_neubelt(b, a))
    tv, bv, tl, bl = rng.random((4, 1000)) - 0.5
    assert np.allclose(
        brdf.v_smith_ggx_correlated_anisotropic(alpha, c, tv, bv, tl, bl, a, b),
        brdf.v_smith_ggx_correlated_anisotropic(alpha, c, tl, bl, tv, bv, b, a),
    )


def test_anisotropic_visibility_reduces_to_isotropic():
    rng = np.random.default_rng(4)
    v = rng.normal(size=(500, 3))
    l = rng.normal(size=(500, 3))
    v[:, 2] = np.abs(v[:, 2])
    l[:, 2] = np.abs(l[:, 2])
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    l /= np.linalg.norm(l, axis=1, keepdims=True)
    alpha = rng.random(500)
    aniso = brdf.v_smith_ggx_correlated_anisotropic(alpha, alpha, v[:, 0], v[:, 1], l[:, 0], l[:, 1], v[:, 2], l[:, 2])
    assert np.allclose(aniso, brdf.v_smith_ggx_correlated(v[:, 2], l[:, 2], alpha), rtol=1e-10)


def test_schlick_limits():
    assert brdf.f_schlick(1.0, 0.04) == pytest.approx(0.04)
    assert brdf.f_schlick(0.0, 0.04) == pytest.approx(1.0)
    assert brdf.f_schlick(0.0, 0.04, 0.5) == pytest.approx(0.5)
    rgb = brdf.f_schlick(np.array([0.5, 1.0])[:, None], np.array([1.0, 0.5, 0.0]))
    assert rgb.shape == (2, 3) and np.allclose(rgb[1], [1.0, 0.5, 0.0])


def test_lambert_albedo_is_one():
    theta, w = graded_cosine_rule(0.5)
    assert 2 * np.pi * np.sum(w * brdf.fd_lambert() * np.cos(theta) * np.sin(theta)) == pytest.approx(1.0)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_lambert_is_one_over_pi_in_the_shape_and_type_asked_for(dtype):
    """The float32 shading path asks for float32 blocks: a float64 one would widen the whole block."""
    block = brdf.fd_lambert((3, 2), dtype)
    assert block.shape == (3, 2) and block.dtype == dtype and np.all(block == dtype(1 / np.pi))


def test_half_precision_inputs_are_computed_in_float32():
    """Kernels compute in their inputs' float type but never below float32 (float16 has 3 digits)."""
    assert brdf.d_ggx(np.float16(0.9), np.float16(0.5)).dtype == np.float32
    assert brdf.f_schlick(np.array([0.5], np.float16), 0.04).dtype == np.float32


def test_a_given_sine_takes_the_cosines_float_type():
    """A float64 |n x h|^2 beside float32 cosines does not widen the float32 block."""
    d = brdf.d_ggx(np.array([0.9], np.float32), np.float32(0.5), np.array([0.19]))
    assert d.dtype == np.float32


def test_float32_charlie_near_the_normal_uses_the_given_sine():
    """NoH = cos(1e-4) is 1.0 in float32, so 1 - NoH^2 is 0 there; the given sin^2 = 1e-8 keeps
    D = (2 + 1/alpha) sin(theta)^(1/alpha) / (2 pi) = 3e-4 / (2 pi) at alpha = 1 (Estevez and Kulla 2017)."""
    n_dot_h = np.float32(np.cos(1e-4))
    assert n_dot_h == 1.0
    d = brdf.d_charlie(n_dot_h, np.float32(1.0), np.float32(1e-8))
    assert d == pytest.approx(3e-4 / (2 * np.pi), rel=1e-6)


def test_float32_ggx_peak_is_accurate_with_the_cross_product_form():
    """Near NoH = 1, 1 - NoH^2 in float32 is pure round-off; |n x h|^2 is not (Filament.md)."""
    theta = np.float32(1e-4)
    alpha = np.float32(0.002)
    exact = brdf.d_ggx(np.cos(np.float64(theta)), np.float64(alpha), np.sin(np.float64(theta)) ** 2)
    good = brdf.d_ggx(np.cos(theta), alpha, np.sin(theta) ** 2)
    naive = brdf.d_ggx(np.cos(theta), alpha)
    assert good.dtype == np.float32
    assert abs(good / exact - 1) < 1e-5
    assert abs(naive / exact - 1) > 1e-3


KERNELS = {
    "d_ggx": lambda a, b, c, d: brdf.d_ggx(a, b),
    "d_ggx_anisotropic": lambda a, b, c, d: brdf.d_ggx_anisotropic(
        a, np.sqrt(1 - a * a) * np.cos(6 * b), np.sqrt(1 - a * a) * np.sin(6 * b), c, d
    ),
    "v_smith": lambda a, b, c, d: brdf.v_smith_ggx_correlated(a, b, c),
    "v_smith_fast": lambda a, b, c, d: brdf.v_smith_ggx_correlated_fast(a, b, c),
    "v_smith_aniso": lambda a, b, c, d: brdf.v_smith_ggx_correlated_anisotropic(c, d, a, b, b, a, a, b),
    "f_schlick": lambda a, b, c, d: brdf.f_schlick(a, b, c),
    "fd_burley": lambda a, b, c, d: brdf.fd_burley(a, b, c, d),
    "v_kelemen": lambda a, b, c, d: brdf.v_kelemen(a),
    "d_charlie": lambda a, b, c, d: brdf.d_charlie(a, b),
    "v_neubelt": lambda a, b, c, d: brdf.v_neubelt(a, b),
    "anisotropic_alphas": lambda a, b, c, d: np.stack(brdf.anisotropic_alphas(a, 2 * b - 1)),
}


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("name", KERNELS)
def test_kernels_are_finite_on_the_unit_cube(name, dtype):
    values = np.array([0.0, 1e-7, 1e-3, 0.1, 0.5, 0.9, 1 - 1e-7, 1.0], dtype=dtype)
    a, b, c, d = np.meshgrid(values, values, values, values, indexing="ij")
    with np.errstate(over="raise", invalid="raise", divide="raise", under="ignore"):
        out = KERNELS[name](a, b, c, d)
    assert out.dtype == dtype
    assert np.all(np.isfinite(out))


def test_kelemen_and_neubelt_visibility_closed_forms():
    """V_Kelemen = 1 / (4 LoH^2); V_Neubelt = 1 / (4 (NoL + NoV - NoL NoV)) (Filament.md)."""
    l_dot_h = np.array([0.2, 0.5, 0.9, 1.0])
    assert np.allclose(brdf.v_kelemen(l_dot_h), 1 / (4 * l_dot_h**2), rtol=EXACT)
    n_dot_v, n_dot_l = np.array([0.1, 0.5, 1.0]), np.array([0.3, 0.5, 0.2])
    assert np.allclose(brdf.v_neubelt(n_dot_v, n_dot_l), 1 / (4 * (n_dot_l + n_dot_v - n_dot_l * n_dot_v)), rtol=EXACT)


def test_integer_inputs_are_computed_in_float64():
    """_float: NumPy integer arrays become float64, so 1 / (4 LoH^2) is not integer arithmetic."""
    assert brdf.v_kelemen(np.array([1, 2])).tolist() == [0.25, 0.0625]
    assert brdf.d_ggx(np.array([1]), np.array([1])).dtype == np.float64
