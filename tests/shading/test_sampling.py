"""Samplers against their pdfs: chi-square tests of histograms (as Mitsuba and pbrt test them)."""

import numpy as np
import pytest
from scipy import stats

from pbrtool.shading import sampling
from pbrtool.shading.brdf import d_ggx

SIGNIFICANCE = 1e-4  # a correct sampler fails with this probability per test
BINS_THETA, BINS_PHI = 24, 24
SAMPLES = 200_000


def test_radical_inverse_known_values():
    assert sampling.radical_inverse_base2([0, 1, 2, 3, 6, 2**31]).tolist() == [0.0, 0.5, 0.25, 0.75, 0.375, 2**-32]


def test_radical_inverse_base3_mirrors_the_ternary_digits():
    # 3 = 10_3 -> 0.01_3 = 1/9; 5 = 12_3 -> 0.21_3 = 7/9; 9 = 100_3 -> 1/27; 3^20 -> 3^-21
    got = sampling.radical_inverse_base3([0, 1, 2, 3, 4, 5, 9, 3**20])
    assert np.allclose(got, [0.0, 1 / 3, 2 / 3, 1 / 9, 4 / 9, 7 / 9, 1 / 27, 3.0**-21], rtol=1e-14, atol=0)
    # exact for indices past float64's 2^53 (the digits come from integer division)
    assert sampling.radical_inverse_base3([3**39 + 1])[0] == pytest.approx(1 / 3 + 3.0**-40, rel=1e-15)
    first = sampling.radical_inverse_base3(np.arange(3**5))
    assert sorted(np.floor(first * 3**5 + 1e-9).astype(int)) == list(range(3**5))  # one point a stratum


def test_hammersley_is_stratified():
    points = sampling.hammersley(256)
    for axis in (0, 1):
        assert sorted(np.floor(points[:, axis] * 256).astype(int)) == list(range(256))


def expected_counts(pdf, edges_mu, edges_phi, total, sub=16):
    """Integrate a solid-angle pdf over (cos theta, phi) bins by midpoint sub-sampling."""
    counts = np.zeros((len(edges_mu) - 1, len(edges_phi) - 1))
    for i in range(len(edges_mu) - 1):
        mu = edges_mu[i] + (np.arange(sub) + 0.5) / sub * (edges_mu[i + 1] - edges_mu[i])
        for j in range(len(edges_phi) - 1):
            phi = edges_phi[j] + (np.arange(sub) + 0.5) / sub * (edges_phi[j + 1] - edges_phi[j])
            m, p = np.meshgrid(mu, phi, indexing="ij")
            s = np.sqrt(1 - m * m)
            d = np.stack([s * np.cos(p), s * np.sin(p), m], -1)
            area = (edges_mu[i + 1] - edges_mu[i]) * (edges_phi[j + 1] - edges_phi[j])
            counts[i, j] = pdf(d).mean() * area * total
    return counts


def chi_square_p(directions, pdf, mu_edges):
    phi = np.mod(np.arctan2(directions[:, 1], directions[:, 0]), 2 * np.pi)
    phi_edges = np.linspace(0, 2 * np.pi, BINS_PHI + 1)
    observed, _, _ = np.histogram2d(directions[:, 2], phi, bins=[mu_edges, phi_edges])
    expected = expected_counts(pdf, mu_edges, phi_edges, len(directions))
    keep = expected > 5  # pool sparse bins, as usual for chi-square
    obs = np.r_[observed[keep], observed[~keep].sum()]
    exp = np.r_[expected[keep], expected[~keep].sum()]
    statistic = np.sum((obs - exp) ** 2 / np.maximum(exp, 1e-12))
    assert abs(exp.sum() - len(directions)) / len(directions) < 2e-3  # the pdf integrates to 1
    return stats.chi2.sf(statistic, keep.sum())


def uniform(seed):
    return np.random.default_rng(seed).random((SAMPLES, 2))


def test_cosine_hemisphere_matches_its_pdf():
    d = sampling.sample_cosine_hemisphere(uniform(1))
    assert chi_square_p(d, sampling.pdf_cosine_hemisphere, np.linspace(0, 1, BINS_THETA + 1)) > SIGNIFICANCE


@pytest.mark.parametrize("alpha", [0.1, 0.5, 1.0])
def test_ggx_ndf_sampling_matches_its_pdf(alpha):
    h = sampling.sample_ggx_ndf(uniform(2), alpha)
    edges = np.sort(np.cos(np.linspace(0, np.pi / 2, BINS_THETA + 1)))
    assert chi_square_p(h, lambda d: sampling.pdf_ggx_ndf(d, alpha), edges) > SIGNIFICANCE


def test_ggx_ndf_pdf_is_d_times_cos():
    h = sampling.sample_ggx_ndf(uniform(3)[:10], 0.3)
    assert np.allclose(sampling.pdf_ggx_ndf(h, 0.3), d_ggx(h[:, 2], 0.3) * h[:, 2])


@pytest.mark.parametrize(
    "alpha_x, alpha_y, theta_v", [(0.3, 0.3, 0.0), (0.3, 0.3, 1.2), (0.6, 0.15, 0.8), (1.0, 1.0, 1.5)]
)
def test_ggx_vndf_sampling_matches_its_pdf(alpha_x, alpha_y, theta_v):
    v = np.array([np.sin(theta_v) * np.cos(0.4), np.sin(theta_v) * np.sin(0.4), np.cos(theta_v)])
    h = sampling.sample_ggx_vndf(uniform(4), v, alpha_x, alpha_y)
    assert np.all(h[:, 2] >= 0) and np.allclose(np.linalg.norm(h, axis=1), 1)
    edges = np.sort(np.cos(np.linspace(0, np.pi / 2, BINS_THETA + 1)))
    assert chi_square_p(h, lambda d: sampling.pdf_ggx_vndf(d, v, alpha_x, alpha_y), edges) > SIGNIFICANCE


def test_a_wrong_pdf_is_caught():
    """The test has power: GGX samples at alpha 0.5 do not pass against the alpha 0.55 pdf."""
    h = sampling.sample_ggx_ndf(uniform(5), 0.5)
    edges = np.sort(np.cos(np.linspace(0, np.pi / 2, BINS_THETA + 1)))
    assert chi_square_p(h, lambda d: sampling.pdf_ggx_ndf(d, 0.55), edges) < 1e-6


def test_reflect():
    v = np.array([0.6, 0.0, 0.8])
    assert np.allclose(sampling.reflect(v, [0, 0, 1]), [-0.6, 0, 0.8])


def test_radical_inverse_reverses_all_32_bits():
    """Written out: the 32 bits of i in reverse order, over 2^32."""
    indices = np.random.default_rng(12).integers(0, 2**32, 2000, dtype=np.uint64)
    expected = [int(f"{int(i):032b}"[::-1], 2) / 2**32 for i in indices]
    assert np.array_equal(sampling.radical_inverse_base2(indices), expected)


def test_float32_inputs_are_computed_in_float64():
    """Kernels compute in float64 whatever their inputs' precision (STYLE: float64 where accuracy needs it)."""
    v = np.array([[0.3, 0.4, 0.866]], np.float32)
    assert sampling.pdf_cosine_hemisphere(v).dtype == np.float64
    assert sampling.smith_g1_ggx(v, 0.5, 0.5).dtype == np.float64
    assert sampling.smith_g1_ggx(v, 0.5, 0.5)[0] == pytest.approx(
        2 / (1 + np.sqrt(1 + 0.25 * (0.3**2 + 0.4**2) / 0.866**2)), rel=1e-7)


@pytest.mark.parametrize("alpha", [0.0, 0.3])
def test_float32_half_vectors_and_roughness_give_the_float64_pdfs(alpha):
    """The same float32 numbers, converted to float64 first or not: the pdfs agree to 1e-12, at
    roughness 0 too (the floor ALPHA_MIN is a float64 1e-7, not float32's nearest), and a grazing
    view (v.z = 0) has pdf 0, not 0/0."""
    rng = np.random.default_rng(21)
    h = rng.normal(size=(50, 3))
    h[:, 2] = np.abs(h[:, 2])
    h32 = (h / np.linalg.norm(h, axis=-1, keepdims=True)).astype(np.float32)
    v32 = np.vstack([h32[25:], [[1.0, 0.0, 0.0]] * 25]).astype(np.float32)
    a32 = np.float32(alpha)
    h64, v64, a64 = h32.astype(np.float64), v32.astype(np.float64), np.float64(a32)
    for got, want in [(sampling.pdf_ggx_ndf(h32, a32), sampling.pdf_ggx_ndf(h64, a64)),
                      (sampling.pdf_ggx_vndf(h32, v32, a32, a32), sampling.pdf_ggx_vndf(h64, v64, a64, a64))]:
        assert got.dtype == np.float64 and np.all(np.isfinite(got))
        assert np.allclose(got, want, rtol=1e-12, atol=0)
    assert np.all(sampling.pdf_ggx_vndf(h32, v32, a32, a32)[25:] == 0)


@pytest.mark.parametrize("alpha", [0.0, 0.3])
def test_float32_random_numbers_give_the_float64_samples(alpha):
    """The same float32 numbers, converted first or not: cosine and GGX samples agree to 1e-12."""
    u32 = np.random.default_rng(23).random((200, 2)).astype(np.float32)
    a32 = np.float32(alpha)
    u64, a64 = u32.astype(np.float64), np.float64(a32)
    v = np.array([0.6, 0.0, 0.8])
    pairs = [(sampling.sample_cosine_hemisphere(u32), sampling.sample_cosine_hemisphere(u64)),
             (sampling.sample_ggx_ndf(u32, a32), sampling.sample_ggx_ndf(u64, a64)),
             (sampling.sample_ggx_vndf(u32, v, a32), sampling.sample_ggx_vndf(u64, v, a64)),
             (sampling.sample_ggx_vndf(u64, v, a32, a32), sampling.sample_ggx_vndf(u64, v, a64, a64))]
    for got, want in pairs:
        assert got.dtype == np.float64 and np.allclose(got, want, rtol=1e-12, atol=0)


@pytest.mark.parametrize("alpha", [0.0, 0.5])
def test_smith_masking_is_zero_on_and_below_the_horizon(alpha):
    """G1 = 0 where v.z <= 0 (Heitz 2014 eq. 43 with its characteristic function chi+(v.z)), smooth
    surfaces too, where the formula alone would give 1."""
    v = np.array([[1.0, 0.0, 0.0], [0.6, 0.0, -0.8], [0.0, 0.0, -1.0]])
    assert np.array_equal(sampling.smith_g1_ggx(v, alpha, alpha), [0.0, 0.0, 0.0])


def test_the_visible_normals_pdf_is_isotropic_without_a_second_roughness():
    rng = np.random.default_rng(22)
    h = rng.normal(size=(20, 3))
    h[:, 2] = np.abs(h[:, 2])
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    v = np.array([0.3, 0.1, 0.9]) / np.linalg.norm([0.3, 0.1, 0.9])
    assert np.array_equal(sampling.pdf_ggx_vndf(h, v, 0.4), sampling.pdf_ggx_vndf(h, v, 0.4, 0.4))


def test_the_half_vector_pdf_near_the_normal_uses_its_tangent_components():
    """h = (1e-5, 0, sqrt(1 - 1e-10)): |n x h|^2 = 1e-10 exactly from h's x, while 1 - NoH^2 keeps
    only six digits of it. At alpha = 1e-5 (alpha^2 = 1e-10), D NoH = alpha^2 NoH / (pi (1e-10 + alpha^2 NoH^2)^2)
    (Walter et al. 2007 eq. 33 and 24), to 1e-9."""
    cos = np.sqrt(1 - 1e-10)
    h = np.array([1e-5, 0.0, cos])
    expected = 1e-10 * cos / (np.pi * (1e-10 + 1e-10 * cos * cos) ** 2)
    assert sampling.pdf_ggx_ndf(h, 1e-5) == pytest.approx(expected, rel=1e-9)


def test_visible_normals_of_a_view_along_the_normal_are_finite():
    """v = n exactly: the orthonormal basis about v has no preferred direction (Heitz 2018, its
    lensq = 0 branch), and the samples are still unit half vectors in the upper hemisphere."""
    u = np.random.default_rng(13).random((500, 2))
    for alpha in (0.05, 0.5, 1.0):
        h = sampling.sample_ggx_vndf(u, np.array([0.0, 0.0, 1.0]), alpha)
        assert np.all(np.isfinite(h)) and np.allclose(np.linalg.norm(h, axis=-1), 1) and np.all(h[:, 2] >= 0)


def test_samplers_take_any_leading_shape():
    """u [..., 2] -> directions [..., 3]: a [4, 5, 2] block gives the [20, 2] rows' samples, reshaped."""
    u = np.random.default_rng(14).random((4, 5, 2))
    for sample in (sampling.sample_cosine_hemisphere, lambda x: sampling.sample_ggx_ndf(x, 0.3),
                   lambda x: sampling.sample_ggx_vndf(x, np.array([0.6, 0.0, 0.8]), 0.3)):
        assert np.array_equal(sample(u), sample(u.reshape(20, 2)).reshape(4, 5, 3))
