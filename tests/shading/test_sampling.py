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
    for sample in (sampling.sample_cosine_hemisphere, lambda x: sampling.sample_ggx_ndf(x, 0.3)):
        assert np.array_equal(sample(u), sample(u.reshape(20, 2)).reshape(4, 5, 3))
