"""The DFG table against independent references: scipy adaptive quadrature, closed-form limits
and published white-furnace albedos."""

import numpy as np
import pytest

from pbrtool.ibl import dfg
from tests.ibl.dfg_reference import reference_dfg

GOAL = 1e-4  # max absolute error of the default 128^2 bake, every channel
SIZE = 128
CENTERS = (np.arange(SIZE) + 0.5) / SIZE
FIRST, LAST = CENTERS[0], CENTERS[-1]

# texel centers where the integrals are hardest: grazing NoV, smooth and rough extremes, and
# interior texels where the coarse methods were seen to be worst
HARD_TEXELS = [
    (FIRST, FIRST), (FIRST, LAST), (LAST, FIRST), (LAST, LAST),
    (FIRST, CENTERS[2]), (FIRST, CENTERS[6]), (FIRST, CENTERS[24]), (FIRST, CENTERS[36]),
    (CENTERS[1], CENTERS[64]), (CENTERS[3], CENTERS[10]), (CENTERS[18], CENTERS[61]),
    (CENTERS[37], CENTERS[69]), (LAST, CENTERS[37]), (CENTERS[64], CENTERS[64]),
]


@pytest.fixture(scope="module")
def references():
    return np.array([[reference_dfg(nv, r, c) for c in ("x", "y", "cloth")] for nv, r in HARD_TEXELS])


@pytest.mark.slow
def test_default_quadrature_meets_the_goal_at_hard_texels(references):
    nv, r = np.array(HARD_TEXELS).T
    table = dfg.evaluate(nv, r, cloth=True)
    assert np.max(np.abs(table - references)) <= GOAL


@pytest.mark.slow
@pytest.mark.parametrize("factor", [8, 16])
def test_fine_quadrature_is_far_below_the_goal(references, factor):
    """8x the default samples (the estimate_error reference) and 16x: each accurate to 1e-6."""
    nv, r = np.array(HARD_TEXELS).T
    table = dfg.evaluate(nv, r, cloth=True, quality=dfg.DfgQuality("quadrature", factor * dfg.DEFAULT_SAMPLES))
    assert np.max(np.abs(table - references)) <= 1e-6


def test_classic_estimator_is_off_by_more_than_a_percent_at_grazing():
    """Filament cmgen's estimator (1024 Hammersley samples) is > 1e-2 off in the grazing column;
    the reference is the fine quadrature (checked against scipy above)."""
    roughness = CENTERS[::4]
    mc = dfg.evaluate(FIRST, roughness, quality=dfg.DfgQuality("mc", 1024))
    fine = dfg.evaluate(FIRST, roughness, quality=dfg.DfgQuality("quadrature", 16 * dfg.DEFAULT_SAMPLES))
    error = np.abs(mc - fine)
    assert error[roughness > 0.5].max() > 1e-2
    assert error.max() < 0.05


def test_mirror_limit_at_the_smallest_texel():
    """As roughness -> 0: x -> (1 - NoV)^5, y -> 1 (DESIGN.md)."""
    table = dfg.evaluate(CENTERS, FIRST)
    assert np.max(np.abs(table[:, 0] - (1 - CENTERS) ** 5)) <= GOAL
    assert np.max(np.abs(table[:, 1] - 1)) <= GOAL


def test_exact_extremes_are_finite_and_the_mirror_is_exact():
    nv, r = np.meshgrid([0.0, 1e-9, FIRST, LAST, 1.0], [0.0, 1e-9, FIRST, LAST, 1.0])
    for method in dfg.METHODS:
        table = dfg.evaluate(nv, r, cloth=True, quality=dfg.DfgQuality(method, 256))
        assert np.all(np.isfinite(table))
    mirror = dfg.evaluate(np.array([0.0, 0.3, 1.0]), 0.0)
    assert np.allclose(mirror[:, 0], (1 - np.array([0.0, 0.3, 1.0])) ** 5, atol=1e-6)
    assert np.allclose(mirror[:, 1], 1.0, atol=1e-6)


def cosine_weighted_albedo(roughness, count=64):
    """2 int E(mu) mu dmu with f0 = 1 (E = y), by Gauss-Legendre in mu."""
    mu, w = np.polynomial.legendre.leggauss(count)
    mu = 0.5 * (mu + 1)
    w = 0.5 * w
    y = dfg.evaluate(mu, roughness)[:, 1]
    return 2 * np.sum(w * y * mu)


def brute_force_albedo(roughness, samples=2_000_000, seed=7):
    """(1/pi) int int f cos_v cos_l dv dl by uniform sampling of both directions, written out
    from the GGX and Smith (Heitz 2014) formulas: mean and standard error."""
    rng = np.random.default_rng(seed)
    a2 = roughness**4
    u = rng.random((samples, 4))

    def direction(cos_theta, phi):
        s = np.sqrt(1 - cos_theta**2)
        return np.stack([s * np.cos(phi), s * np.sin(phi), cos_theta], -1)

    v = direction(u[:, 0], 2 * np.pi * u[:, 1])
    l = direction(u[:, 2], 2 * np.pi * u[:, 3])
    h = v + l
    n_dot_h = h[:, 2] / np.linalg.norm(h, axis=1)
    d = a2 / (np.pi * (n_dot_h**2 * (a2 - 1) + 1) ** 2)
    lam = lambda mu: 0.5 * (-1 + np.sqrt(1 + a2 * (1 - mu**2) / mu**2))
    f = d / (1 + lam(v[:, 2]) + lam(l[:, 2])) / (4 * v[:, 2] * l[:, 2])
    g = f * v[:, 2] * l[:, 2] * (2 * np.pi) ** 2 / np.pi
    return g.mean(), g.std() / np.sqrt(samples)


@pytest.mark.slow
@pytest.mark.parametrize("roughness", [0.5, 0.75, 1.0])
def test_white_furnace_albedo_matches_brute_force(roughness):
    """The cosine-weighted albedo of the white furnace (DESIGN.md) from the table, against a
    4-D brute-force Monte Carlo. Measured: 0.8823, 0.6563, 0.4092 at r = 0.5, 0.75, 1; DESIGN.md's
    'about 0.882, 0.652, 0.401' are off at 0.75 and 1 by far more than this estimate's noise."""
    mean, error = brute_force_albedo(roughness)
    assert cosine_weighted_albedo(roughness) == pytest.approx(mean, abs=4 * error)


def test_white_furnace_albedo_is_nearly_one_when_smooth():
    # r = 0.25 (alpha 0.0625): the brute force is too noisy there; the loss is known to be ~1 %
    assert 0.985 < cosine_weighted_albedo(0.25) < 0.99
    assert cosine_weighted_albedo(0.02) == pytest.approx(1.0, abs=1e-4)


def test_energy_bounds_over_the_whole_table():
    table = dfg.bake(32, cloth=True)
    x, y, cloth = table[..., 0], table[..., 1], table[..., 2]
    assert np.all(x >= 0) and np.all(x <= y) and np.all(y <= 1 + 1e-9) and np.all(cloth >= 0)
    # specular albedo falls with roughness at normal incidence (energy lost to single scattering)
    assert np.all(np.diff(y[:, -1]) < 0)


def test_methods_agree_as_samples_grow():
    nv, r = np.meshgrid(CENTERS[::16], CENTERS[::16])
    fine = dfg.evaluate(nv, r)
    mc = dfg.evaluate(nv, r, quality=dfg.DfgQuality("mc", 1 << 16))
    assert np.max(np.abs(mc - fine)) < 2e-3


def test_texel_layout_rows_are_roughness_columns_are_nov():
    table = dfg.bake(8)
    assert np.allclose(table[2, 5], dfg.evaluate(5.5 / 8, 2.5 / 8))
    assert dfg.texel_centers(4).tolist() == [0.125, 0.375, 0.625, 0.875]


def test_split_sum_layout():
    table = dfg.bake(4, cloth=True)
    split = dfg.to_layout(table, "split-sum")
    assert np.allclose(split[..., 0], table[..., 1] - table[..., 0])
    assert np.allclose(split[..., 1], table[..., 0])
    assert np.allclose(split[..., 2], table[..., 2])
    with pytest.raises(ValueError):
        dfg.to_layout(table, "karis")


@pytest.mark.slow
@pytest.mark.parametrize("size", [2, 3, 1024])
def test_sizes(size):
    table = dfg.bake(size, quality=dfg.DfgQuality("quadrature", 36))
    assert table.shape == (size, size, 2) and np.all(np.isfinite(table))


@pytest.mark.slow  # the scipy reference fixture takes ~20 s
def test_estimated_error_tracks_the_true_error(references):
    """The estimate printed by bake-dfg is of the right size (it is measured, not assumed)."""
    coarse = dfg.DfgQuality("quadrature", 144)
    table = dfg.bake(32, quality=coarse)
    estimate = dfg.estimate_error(32, table, cloth=False, quality=coarse)
    truth_at_corner = abs(table[0, 0, 1] - reference_dfg(0.5 / 32, 0.5 / 32, "y"))
    assert np.all(estimate > 0) and np.all(estimate < 1e-2)
    assert truth_at_corner <= estimate[1] + 1e-9


@pytest.mark.slow
def test_the_scene_planners_dfg_curve_holds_against_scipy(references):
    """scene/plan.py picks DFG sample counts from DFG_CURVE / DFG_CLOTH_CURVE (measured once over whole
    128^2 tables): at the hard texels the true error of each setting is within its entry, and the
    entries fall as the samples grow."""
    from pbrtool.scene.plan import DFG_CLOTH_CURVE, DFG_CURVE

    nv, r = np.array(HARD_TEXELS).T
    for curve, channels in ((DFG_CURVE, [0, 1]), (DFG_CLOTH_CURVE, [2])):
        assert list(curve.values()) == sorted(curve.values(), reverse=True)
        for samples, claimed in curve.items():
            table = dfg.evaluate(nv, r, cloth=True, quality=dfg.DfgQuality("quadrature", samples))
            error = np.abs(table - references)[:, channels].max()
            assert error <= claimed * 1.05, (samples, error, claimed)


def test_the_estimated_error_of_a_coarse_table_is_its_measured_error():
    """bake-dfg's estimate (the table against 8x the samples at a subset of texels) is what a
    direct comparison with the fine quadrature at those texels gives: here every texel of a 6^2 table."""
    coarse = dfg.DfgQuality("quadrature", 36)
    table = dfg.bake(6, quality=coarse)
    estimate = dfg.estimate_error(6, table, cloth=False, quality=coarse)
    centers = (np.arange(6) + 0.5) / 6
    nv, r = np.meshgrid(centers, centers)
    fine = dfg.evaluate(nv.ravel(), r.ravel(), quality=dfg.DfgQuality("quadrature", 16 * dfg.DEFAULT_SAMPLES))
    truth = np.abs(table.reshape(-1, 2) - fine).max(axis=0)
    assert np.all(np.isfinite(estimate)) and np.allclose(estimate, truth, rtol=0.05)


# two texels for the fast lane (the slow tests above take fourteen): interior, and grazing and rough
FAST_TEXELS = [(0.5, 0.5), (FIRST, 0.7)]


@pytest.fixture(scope="module")
def fast_references():
    """To 1e-6: a hundredth of the smallest tolerance checked against them (1e-4)."""
    return np.array([[reference_dfg(nv, r, c, epsabs=1e-6, epsrel=1e-6) for c in ("x", "y", "cloth")]
                     for nv, r in FAST_TEXELS])


def test_default_quadrature_meets_the_goal_at_two_texels(fast_references):
    nv, r = np.array(FAST_TEXELS).T
    assert np.max(np.abs(dfg.evaluate(nv, r, cloth=True) - fast_references)) <= GOAL


def test_monte_carlo_converges_on_the_reference(fast_references):
    """16384 Hammersley samples: within 2.2e-4 (x, y) and 1.3e-5 (cloth) of scipy here; 1e-3 and 1e-4 allowed."""
    nv, r = np.array(FAST_TEXELS).T
    error = np.abs(dfg.evaluate(nv, r, cloth=True, quality=dfg.DfgQuality("mc", 16384)) - fast_references)
    assert error[:, :2].max() <= 1e-3 and error[:, 2].max() <= 1e-4


def test_bake_reports_every_row_once_and_fills_rows_past_its_first_chunk():
    """A 256 bake goes in chunks of 64 rows: the progress calls add up to 256, row 200 is that roughness."""
    quality = dfg.DfgQuality("quadrature", 64)
    calls = []
    table = dfg.bake(256, quality=quality, progress=calls.append)
    assert sum(calls) == 256 and max(calls) <= 64
    centers = (np.arange(256) + 0.5) / 256
    assert np.array_equal(table[200], dfg.evaluate(centers, centers[200], quality=quality))


def test_out_of_range_inputs_are_read_at_the_range_ends():
    """NoV above 1 is 1; roughness outside [0, 1] is clamped to it."""
    assert np.array_equal(dfg.evaluate(1.5, 0.4), dfg.evaluate(1.0, 0.4))
    assert np.array_equal(dfg.evaluate(0.5, 1.3), dfg.evaluate(0.5, 1.0))
    assert np.array_equal(dfg.evaluate(0.5, -0.2), dfg.evaluate(0.5, 0.0))


def test_default_samples_are_the_goal_counts():
    goal = dfg.GOAL_SAMPLES
    assert dfg.default_samples("quadrature", False) == goal["quadrature"] != goal["quadrature+cloth"]
    assert dfg.default_samples("quadrature", True) == goal["quadrature+cloth"]
    assert dfg.default_samples("mc", False) == dfg.default_samples("mc", True) == goal["mc"] != goal["quadrature"]


def test_a_split_sum_image_reads_back_as_x_and_y():
    """scale = y - x and bias = x (Karis), cloth untouched: x = bias, y = scale + bias."""
    image = np.array([[0.7, 0.2, 0.05], [0.3, 0.1, 0.4]])  # scale, bias, cloth
    assert dfg.from_layout(image, "split-sum") == pytest.approx(np.array([[0.2, 0.9, 0.05], [0.1, 0.4, 0.4]]))
    assert dfg.from_layout(image, "filament") is image


@pytest.mark.parametrize("size, step", [(128, 8), (1009, 64)])  # 256 texels: a grid every ceil(size / 16)
def test_error_texels_are_the_grazing_row_and_column_and_a_grid(size, step):
    rows, columns = dfg.error_texels(size)
    pairs = set(zip(rows.tolist(), columns.tolist(), strict=True))
    grid = {0, 1, size - 1, *range(0, size, step)}
    edges = {(j, 0) for j in range(size)} | {(0, i) for i in range(size)}
    assert {(r, c) for r in grid for c in grid} | edges == pairs


def test_the_estimate_is_the_largest_difference_on_those_texels():
    """estimate_error with given reference values: max |table - reference| per channel over the
    grid every ceil(1009 / 16) = 64, the grazing column and the smoothest row, no other texel."""
    size = 1009
    table = np.random.default_rng(3).uniform(0.0, 0.5, (size, size, 2))
    grid = sorted({0, 1, size - 1, *range(0, size, 64)})
    table[5, 7] = 9.0  # on no measured texel
    rows, columns = dfg.error_texels(size)
    reference = np.full((len(rows), 2), 0.25)
    expected = max(np.abs(table[np.ix_(grid, grid)] - 0.25).max(axis=(0, 1)).max(),
                   np.abs(table[:, 0] - 0.25).max(), np.abs(table[0, :] - 0.25).max())
    error = dfg.estimate_error(size, table, cloth=False, quality=dfg.DfgQuality(), reference=reference)
    assert error.shape == (2,) and error.max() == pytest.approx(expected, rel=1e-15) and error.max() < 1


def test_the_sample_count_sets_the_quadrature_nodes():
    """Four times the samples: each node count doubled (the default shape scaled by sqrt 4)."""
    assert dfg.nodes_for_samples(4 * dfg.DEFAULT_SAMPLES) == tuple(2 * n for n in dfg.DEFAULT_NODES)
    assert dfg.nodes_for_samples(1) == (2, 2, 2, 2)  # each count at least 2
    few = dfg.evaluate(0.3, 0.5, quality=dfg.DfgQuality("quadrature", 16))
    assert np.abs(few - dfg.evaluate(0.3, 0.5)).max() > 1e-6  # 16 samples are not the default's


def test_the_default_cloth_quality_is_its_own_goal_count():
    cloth = dfg.evaluate(0.2, 0.6, cloth=True)
    goal = dfg.DfgQuality("quadrature", dfg.GOAL_SAMPLES["quadrature+cloth"])
    explicit = dfg.evaluate(0.2, 0.6, cloth=True, quality=goal)
    assert np.array_equal(cloth, explicit)


def test_the_error_estimate_has_a_cloth_channel():
    size, quality = 16, dfg.DfgQuality("quadrature", 64)
    table = dfg.bake(size, cloth=True, quality=quality)
    error = dfg.estimate_error(size, table, cloth=True, quality=quality)
    assert error.shape == (3,) and error[2] > 0


@pytest.mark.parametrize("alpha", [0.01, 0.1, 0.5, 1.0])
def test_each_lobes_importance_variable_inverts_its_angle(alpha):
    """z(theta_h) and theta_h(z) of the GGX and Charlie panels are each other's inverse (the panels'
    ends are computed with one, their nodes mapped back with the other)."""
    theta = np.linspace(0.01, 1.5, 50)
    a = np.full_like(theta, alpha)
    assert dfg._ggx_theta(dfg._ggx_variable(theta, a), a) == pytest.approx(theta, abs=1e-9)
    assert dfg._charlie_theta(dfg._charlie_variable(theta, a), a) == pytest.approx(theta, abs=1e-6)


def test_the_reference_quadrature_is_finer_than_the_default_bake():
    """The estimate of a default table compares it with 8x the samples: not with itself (0)."""
    quality = dfg.DfgQuality()
    reference = dfg.reference_quality(quality, cloth=False)
    assert reference.method == "quadrature" and reference.samples == 8 * dfg.DEFAULT_SAMPLES
    assert dfg.estimate_error(8, dfg.bake(8, quality=quality), cloth=False, quality=quality).max() > 1e-7
