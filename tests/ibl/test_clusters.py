"""The cluster pyramid's parts, checked against their definitions (ibl/convolution.py's docstring):
finest clusters hold their texels' power and brightness-weighted first moment, however the map is
chunked and whichever way (dense or sparse) the cells are summed; the geometric bounds hold."""

import numpy as np
import pytest

from pbrtool.ibl import convolution
from pbrtool.ibl.environment import Environment, resample_to_cube
from tests.common import latlong_directions, texels_in_chunks, unit_vectors


def _map() -> Environment:
    """64 x 32 texels: black where x < 0, under 1 elsewhere, one bright band (values differ per channel)."""
    d = latlong_directions(64, 32)
    rng = np.random.default_rng(11)
    image = rng.uniform(0.05, 0.9, size=(32, 64, 3)) * (d[..., :1] >= 0)
    image[10:12] *= 30.0
    return Environment("latlong", image.astype(np.float32))


def _expected(env: Environment) -> tuple[np.ndarray, np.ndarray]:
    """Totals over every texel: power (L omega per channel, omega) and first moment (max_c L omega d)."""
    image = env.image.reshape(-1, 3).astype(np.float64)
    omega = env.solid_angles().reshape(-1)
    d = latlong_directions(64, 32).reshape(-1, 3)
    power = np.concatenate([(image * omega[:, None]).sum(0), [omega.sum()]])
    return power, (d * (image.max(axis=1) * omega)[:, None]).sum(0)


@pytest.mark.parametrize("rows", [32, 20, 11])  # one, two and three chunks, cells across their edges
@pytest.mark.parametrize("dense", [True, False])
def test_finest_clusters_hold_their_texels_power_and_moment(monkeypatch, rows, dense):
    env = _map()
    texels_in_chunks(monkeypatch, 64 * rows)  # rows of the 64-wide map
    if not dense:
        monkeypatch.setattr(convolution, "DENSE_CELLS", 0)
    cells, moment, power = convolution._finest_clusters(env, 8)
    expected_power, expected_moment = _expected(env)
    assert len(np.unique(cells)) == len(cells)  # each cell once, however many chunks it spans
    assert power.sum(axis=0) == pytest.approx(expected_power, rel=1e-12)
    assert power[:, 3].sum() == pytest.approx(4 * np.pi, rel=1e-9)
    # the dark half adds nothing to the moment: it points into x > 0
    assert moment.sum(axis=0) == pytest.approx(expected_moment, rel=1e-9, abs=1e-12)
    dark = power[:, :3].sum(axis=1) == 0
    assert dark.sum() > 20 and np.abs(moment[dark]).max() < 1e-28  # black cells keep only a token weight


@pytest.mark.parametrize("face", [8, 32])  # every cell holds texels; cells finer than the texels, many empty
def test_dense_and_sparse_cells_are_the_same_clusters(monkeypatch, face):
    env = _map()
    texels_in_chunks(monkeypatch, 64 * 11)
    dense = convolution._finest_clusters(env, face)
    monkeypatch.setattr(convolution, "DENSE_CELLS", 0)
    sparse = convolution._finest_clusters(env, face)
    assert face == 8 or len(sparse[0]) < 0.5 * 6 * face * face  # the empty cells are left out of both
    assert np.array_equal(dense[0], sparse[0])
    assert np.allclose(dense[1], sparse[1], rtol=1e-12, atol=1e-30)
    assert np.allclose(dense[2], sparse[2], rtol=1e-12, atol=0)


@pytest.mark.parametrize("dense", [True, False])
def test_workers_sum_the_finest_cells_to_the_bit_of_this_process(monkeypatch, dense):
    """_finest_clusters with a sharing_pool's workers summing the texel chunks, on a grid held
    whole or (DENSE_CELLS 0) as non-empty cells only: this process's sums, to the bit."""
    from pbrtool.workers import sharing_pool

    env = _map()
    texels_in_chunks(monkeypatch, 64 * 7)
    if not dense:
        monkeypatch.setattr(convolution, "DENSE_CELLS", 0)
    alone = convolution._finest_clusters(env, 16)
    with sharing_pool(2, env) as pool:
        shared = convolution._finest_clusters(env, 16, pool)
    assert all(a.tobytes() == b.tobytes() for a, b in zip(alone, shared, strict=True))


@pytest.mark.parametrize("grid", [4, 8, 16, 64])
def test_cell_radius_bounds_the_center_to_corner_angle_tightly(grid):
    """The largest angle from a cube cell's center to its corners, by brute force over every cell of a face."""
    c = (np.arange(grid) + 0.5) / grid * 2 - 1
    a, b = np.meshgrid(c, c)
    centre = np.stack([a, b, np.ones_like(a)], -1)
    centre /= np.linalg.norm(centre, axis=-1, keepdims=True)
    largest = 0.0
    for da in (-1, 1):
        for db in (-1, 1):
            corner = np.stack([a + da / grid, b + db / grid, np.ones_like(a)], -1)
            corner /= np.linalg.norm(corner, axis=-1, keepdims=True)
            largest = max(largest, float(np.arccos(np.clip((centre * corner).sum(-1), -1, 1)).max()))
    assert largest <= convolution._cell_radius(grid) <= 1.05 * largest


@pytest.mark.parametrize("chord", [0.0, 0.1, 1.0, np.sqrt(2.0), 1.9, 2.0])
def test_chord_angle_is_the_angle_a_chord_subtends(chord):
    # |d - l|^2 = 2 - 2 cos(gamma)
    assert convolution._chord_angle(chord) == pytest.approx(np.arccos(1 - chord**2 / 2), abs=1e-9)


def test_a_chord_past_the_diameter_is_the_opposite_direction():
    assert convolution._chord_angle(2.5) == pytest.approx(np.pi, abs=1e-12)


# The kernel and its bands as the module docstring defines them, written out here in float64:
# K(u) / (alpha^2 / pi) = (1 - u/2) / (alpha^2 + (1 - alpha^2) u/4)^2 with u = |d - l|^2 = 2 - 2 cos,
# phi_R = 1 for chords up to R/2, a cubic smoothstep in u down to 0 at chord R.

def _phi(cosine, radius):
    u = 2.0 - 2.0 * np.asarray(cosine, np.float64)
    if radius >= 2.0:
        return np.ones_like(u)
    u0, u1 = radius**2 / 4, radius**2
    s = np.clip((u1 - u) / (u1 - u0), 0.0, 1.0)
    return 3 * s**2 - 2 * s**3


def _kernel(cosine, alpha, inner, outer):
    c = np.asarray(cosine, np.float64)
    u = 2.0 - 2.0 * c
    band = _phi(c, outer) - (_phi(c, inner) if inner > 0 else 0.0)
    return np.maximum(c, 0.0) / (alpha**2 + (1 - alpha**2) * u / 4) ** 2 * band


COSINES = np.linspace(-0.2, 1.0, 2001).astype(np.float32)  # the kernels take float32 cosines
# float32 arithmetic: near c = 1 a product of ~1/(u1 - u0) with c loses ~1e-4 of the taper's range
TAPER_FLOAT32 = 3e-4


@pytest.mark.parametrize("radius", [0.05, 0.3, 1.0, 1.9])
def test_taper_is_the_smoothstep_in_the_squared_chord(radius):
    got = convolution._taper(COSINES.copy(), radius)
    assert got == pytest.approx(_phi(COSINES, radius), abs=TAPER_FLOAT32)


@pytest.mark.parametrize(("alpha", "inner", "outer"), [(0.05, 0.0, 0.2), (0.05, 0.2, 0.4), (0.3, 0.6, 2.0),
                                                       (0.8, 0.0, 2.0), (1.0, 0.5, 1.0)])
def test_kernel_weights_are_the_banded_ggx_kernel(alpha, inner, outer):
    expected = _kernel(COSINES, alpha, inner, outer)
    got = convolution.kernel_weights(COSINES.copy(), alpha, inner, outer)
    assert got == pytest.approx(expected, rel=1e-4, abs=TAPER_FLOAT32 * expected.max())


def _mass(alpha, inner, outer):
    """int K (phi_outer - phi_inner) dl / int K dl over the sphere, by scipy in the angle gamma."""
    from scipy import integrate

    def integral(band):
        f = lambda g: (_kernel(np.cos(g), alpha, 0.0, 2.0) * band(np.cos(g)) * np.sin(g)).item()  # noqa: E731
        knots = [2 * np.arcsin(min(r, 2.0) / 2) for r in (inner / 2, inner, outer / 2, outer) if 0 < r < 2]
        return integrate.quad(f, 0.0, np.pi / 2, points=sorted(knots) or None, limit=400, epsabs=0, epsrel=1e-11)[0]

    band = integral(lambda c: _phi(c, outer) - (_phi(c, inner) if inner > 0 else 0.0))
    return band / integral(lambda c: np.ones_like(c))


@pytest.mark.parametrize(("alpha", "inner", "outer"), [(0.05, 0.0, 0.2), (0.05, 0.2, 0.4), (0.3, 0.6, 2.0),
                                                       (0.3, 0.0, 2.0), (0.6, 0.3, 1.2)])
def test_band_mass_is_the_bands_share_of_the_lobe(alpha, inner, outer):
    # 256 Gauss-Legendre nodes over a smoothstep that is only once differentiable: ~2e-6
    assert convolution.band_mass(alpha, inner, outer) == pytest.approx(_mass(alpha, inner, outer), abs=1e-5)


def test_band_masses_of_a_partition_sum_to_one():
    radii = [0.0, 0.1, 0.2, 0.4, 0.8, 1.6, 2.0]
    total = sum(convolution.band_mass(0.2, a, b) for a, b in zip(radii, radii[1:], strict=False))
    assert total == pytest.approx(1.0, abs=1e-9)


def _random_map() -> Environment:
    return Environment("latlong", np.random.default_rng(3).uniform(0.1, 1.0, (64, 128, 3)).astype(np.float32))


@pytest.mark.parametrize("alpha", [0.05, 0.3, 0.8])
@pytest.mark.parametrize("pairs", [None, 5000])  # the default matrix products, and many small ones
def test_each_band_sums_its_clusters_with_the_banded_kernel(monkeypatch, alpha, pairs):
    """band_sum against the sum over every cluster of its level (no tiles, no table), per direction."""
    if pairs:
        monkeypatch.setattr(convolution, "PAIRS_PER_CHUNK", pairs)
    pyramid = convolution.ClusterPyramid.build(_random_map())
    d = unit_vectors(300, seed=1)
    for band in convolution.plan_bands(alpha, pyramid, convolution.ConvolutionQuality(), 2 / 32):
        got = convolution.band_sum(d, alpha, band, 4)
        clusters = band.clusters
        expected = _kernel(d @ clusters.directions.astype(np.float64).T, alpha, band.inner, band.outer) @ \
            clusters.power.astype(np.float64)
        assert np.abs(got - expected).max() <= 5e-4 * np.abs(expected).max()
        assert got[:, 3] == pytest.approx(expected[:, 3], rel=1e-3)


def test_a_level_merged_from_finer_cells_is_the_level_binned_directly():
    """Clusters of grid 8 made by merging grid 16's, or 32's, are those made from the texels at grid 8."""
    env = _random_map()
    direct = convolution.ClusterPyramid.build(env, finest=8).levels[0]
    for finest in (16, 32):
        merged = next(level for level in convolution.ClusterPyramid.build(env, finest=finest).levels
                      if level.face == 8)
        assert np.array_equal(merged.starts, direct.starts) and merged.bucket_grid == direct.bucket_grid
        assert np.allclose(merged.directions, direct.directions, atol=1e-6)
        assert np.allclose(merged.power, direct.power, rtol=1e-5, atol=0)


def test_levels_are_sorted_into_their_buckets():
    """Bucket b holds clusters starts[b]:starts[b + 1], each of them in cube cell b of the bucket grid."""
    for level in convolution.ClusterPyramid.build(_random_map()).levels:
        g = level.bucket_grid
        assert level.starts[0] == 0 and level.starts[-1] == len(level.directions) == len(level.power)
        assert len(level.starts) == 6 * g * g + 1
        cell = convolution._cells(level.directions.astype(np.float64), g)
        assert np.array_equal(cell, np.repeat(np.arange(6 * g * g), np.diff(level.starts)))


@pytest.mark.parametrize("shape", [(8, 16), (70, 100), (64, 128), (512, 1024), (6 * 48, 48)])
def test_source_face_is_the_coarsest_power_of_two_with_cells_no_larger_than_texels(shape):
    env = Environment("latlong", np.ones((*shape, 3), np.float32))
    face, n = convolution.source_face(env), shape[0] * shape[1]
    assert face >= 4 and face & (face - 1) == 0
    assert 6 * face * face >= n and (face == 4 or 6 * (face // 2) ** 2 < n)


@pytest.mark.parametrize("spacing", [2 / 8, 2 / 64, 2 / 1000, 1e-5, *np.geomspace(1e-3, 0.1, 13)])
@pytest.mark.parametrize("inner", [0.0, 0.01, 0.1, 0.5, 1.5])
def test_evaluation_face_is_the_finest_power_of_two_grid_at_least_twice_as_coarse(spacing, inner):
    """(convolution._evaluation_face's contract) a band is evaluated on an edge-sampled cube of
    F + 1 points a side (steps of 2 / F) only where its inner taper spans `oversample` such steps or
    more; F is then the finest power of two whose step is at least ~twice (1.9x) the output's, at most 4096."""
    quality = convolution.ConvolutionQuality()
    face = convolution._evaluation_face(inner, quality, spacing)
    if inner == 0 or 0.5 * inner / quality.oversample < 1.9 * spacing:
        assert face == 0
        return
    f = face - 1
    assert f >= 4 and f & (f - 1) == 0 and f <= 4096
    assert 2 / f >= 1.9 * spacing or f == 4
    assert f == 4096 or 2 / (2 * f) < 1.9 * spacing


def _pairs(band, level, spacing):
    """Texel pairs a band sums with a level: its evaluation points (an edge-sampled cube of
    band.face, or the output's 6 (2/spacing + 1)^2) x the level's clusters x the share of the
    sphere within its reach (chord^2 / 4)."""
    points = 6.0 * band.face**2 if band.face else 6.0 * (2.0 / spacing + 1.0) ** 2
    return points * len(level.power) * min(band.outer, 2.0) ** 2 / 4.0


@pytest.fixture(scope="module")
def big_pyramid():
    env = Environment("latlong", np.random.default_rng(3).uniform(0.1, 1.0, (256, 512, 3)).astype(np.float32))
    return convolution.ClusterPyramid.build(env)


@pytest.mark.parametrize("alpha", [0.005, 0.02, 0.05, 0.1, 0.4, 1.0])  # 0.005: R_0 is 4 finest widths
@pytest.mark.parametrize("spacing", [2 / 64, 2 / 128])
@pytest.mark.parametrize("budget", [0.0, *np.geomspace(1e5, 1e9, 21), np.inf])
def test_bands_follow_the_plan_in_plan_bands_docstring(big_pyramid, alpha, spacing, budget):
    """Bands tile chords [0, 2] from R_0 = max(core alpha, 4 finest widths), doubling; each uses clusters
    no wider than its scale / ratio x COARSER and, at budget 0, no finer than its scale / ratio needs;
    a finer level is taken only while it costs at most the pair budget."""
    quality = convolution.ConvolutionQuality(pair_budget=budget)
    levels = big_pyramid.levels
    bands = convolution.plan_bands(alpha, big_pyramid, quality, spacing)
    plain = convolution.plan_bands(alpha, big_pyramid, convolution.ConvolutionQuality(pair_budget=0.0), spacing)
    r0 = max(quality.core * alpha, 4.0 * levels[0].width)
    assert bands[0].inner == 0.0 and bands[-1].outer == 2.0
    for k, band in enumerate(bands):
        nominal = r0 * 2.0**k
        assert band.inner == (0.0 if k == 0 else nominal / 2)
        assert (band.outer == nominal < np.sqrt(2.0)) if band is not bands[-1] else nominal >= np.sqrt(2.0)
        assert band.face == convolution._evaluation_face(band.inner, quality, spacing)
        scale = band.inner / 2 if band.inner > 0 else min(alpha, nominal / 2)
        if band is bands[-1]:
            scale = min(scale, convolution.HORIZON_SCALE)
        needed = scale / quality.ratio
        base = plain[k].clusters
        assert base.width <= needed * convolution.COARSER * 1.0001 or base is levels[0]
        coarser = levels.index(base) + 1
        assert coarser == len(levels) or levels[coarser].width > needed * 1.0001
        chosen = levels.index(band.clusters)
        assert chosen <= levels.index(base)
        if np.isinf(budget):
            assert chosen == 0
        elif chosen < levels.index(base):
            assert _pairs(band, band.clusters, spacing) <= budget
        if chosen > 0:  # the refinement stopped where one more level would cost more than the budget
            assert _pairs(band, levels[chosen - 1], spacing) > budget


def test_kernel_weights_default_to_the_whole_kernel():
    assert convolution.kernel_weights(COSINES.copy(), 0.3) == pytest.approx(
        _kernel(COSINES, 0.3, 0.0, 2.0), rel=1e-4, abs=1e-6)


def test_levels_halve_from_the_finest_down_to_face_4():
    pyramid = convolution.ClusterPyramid.build(_random_map())
    faces = [level.face for level in pyramid.levels]
    assert faces == [64, 32, 16, 8, 4] and all(isinstance(face, int) for face in faces)


def test_level_for_is_the_coarsest_level_no_wider_than_asked():
    pyramid = convolution.ClusterPyramid.build(_random_map())
    widths = [level.width for level in pyramid.levels]  # 2/64 ... 2/4
    for width in [1e-3, *widths, *(w * 1.5 for w in widths), 10.0]:
        allowed = [level for level in pyramid.levels if level.width <= width]
        expected = allowed[-1] if allowed else pyramid.levels[0]
        assert pyramid.level_for(width) is expected


def test_a_map_smaller_than_a_16_cube_is_resampled_to_one_and_a_map_that_size_is_not():
    tiny = Environment("latlong", np.random.default_rng(4).uniform(0.1, 1.0, (8, 16, 3)).astype(np.float32))
    finest = convolution.ClusterPyramid.build(tiny).levels[0]
    cube = convolution.ClusterPyramid.build(Environment("cube", resample_to_cube(tiny, 16))).levels[0]
    assert finest.face == cube.face == 16
    assert np.array_equal(finest.directions, cube.directions) and np.array_equal(finest.power, cube.power)
    power = (tiny.image.reshape(-1, 3) * tiny.solid_angles().reshape(-1, 1)).sum(0)
    assert finest.power[:, :3].sum(0) == pytest.approx(power, rel=1e-3)  # resampled area-correctly (3e-4 here)
    exact = Environment("latlong", np.ones((32, 48, 3), np.float32))  # 1536 texels: clustered as they are
    assert len(convolution.ClusterPyramid.build(exact).levels[0].power) < 6 * 16 * 16


def _same_level(a, b) -> bool:
    return (a.face == b.face and a.directions.tobytes() == b.directions.tobytes()
            and a.power.tobytes() == b.power.tobytes() and a.starts.tobytes() == b.starts.tobytes())


def test_a_lazy_pyramid_bins_the_level_asked_for_and_merges_only_the_coarser_ones(big_pyramid):
    """LazyPyramid: a level asked for first is binned from the texels and holds the same clusters
    as the pyramid's level merged down from the finest (to rounding: the sums' order differs);
    the coarser levels are built with it, nothing finer until asked."""
    env = Environment("latlong", np.random.default_rng(3).uniform(0.1, 1.0, (256, 512, 3)).astype(np.float32))
    lazy = convolution.LazyPyramid(env)
    assert lazy.faces == big_pyramid.faces and lazy.finest_width == big_pyramid.finest_width and not lazy.built
    assert lazy.finest_built is None
    middle = big_pyramid.faces[1]
    for face in (middle, 8):
        binned, merged = lazy.level(face), big_pyramid.level(face)
        assert binned.face == face and np.array_equal(binned.starts, merged.starts)
        assert np.allclose(binned.power, merged.power, rtol=1e-5, atol=0)
        assert np.allclose(binned.directions, merged.directions, rtol=0, atol=1e-6)
        assert set(lazy.built) == set(big_pyramid.faces[1:])  # the asked face and every coarser one
    assert lazy.level(big_pyramid.faces[0]).face == big_pyramid.faces[0]
    assert lazy.finest_built is lazy.built[big_pyramid.faces[0]]


@pytest.mark.parametrize("alpha", [0.005, 0.05, 0.4])
@pytest.mark.parametrize("budget", [0.0, 1e6, 3e7, 1e9, np.inf])
def test_a_lazy_pyramid_plans_the_bands_the_eager_one_does(big_pyramid, alpha, budget):
    """plan_bands on a LazyPyramid picks the same cluster faces and bands as on the whole pyramid
    (a level it skips has at least its coarser neighbour's clusters, so it would cost too much)."""
    env = Environment("latlong", np.random.default_rng(3).uniform(0.1, 1.0, (256, 512, 3)).astype(np.float32))
    quality = convolution.ConvolutionQuality(pair_budget=budget)
    lazy = convolution.LazyPyramid(env)
    eager = convolution.plan_bands(alpha, big_pyramid, quality, 2 / 64)
    planned = convolution.plan_bands(alpha, lazy, quality, 2 / 64)
    assert [(b.clusters.face, b.inner, b.outer, b.face) for b in planned] == \
        [(b.clusters.face, b.inner, b.outer, b.face) for b in eager]
    assert all(len(b.clusters.power) == len(big_pyramid.level(b.clusters.face).power) for b in planned)
    if np.isinf(budget):
        assert max(lazy.built) == big_pyramid.faces[0]
    if budget == 0.0:  # no level finer than the bands use is summed
        assert max(lazy.built) == max(b.clusters.face for b in planned)
        assert alpha < 0.01 or max(lazy.built) < big_pyramid.faces[0]


@pytest.mark.parametrize("dense", [True, False])
def test_a_finer_level_built_later_is_binned_alone(monkeypatch, big_pyramid, dense):
    """Asking a LazyPyramid for a finer level than it holds bins that level alone: the coarser
    ones it has are not merged again (from every cell's sums, or, on grids of more cells than
    DENSE_CELLS, from the non-empty ones)."""
    env = Environment("latlong", np.random.default_rng(3).uniform(0.1, 1.0, (256, 512, 3)).astype(np.float32))
    if not dense:
        monkeypatch.setattr(convolution, "DENSE_CELLS", 6 * 4 * 4)  # faces above 4 are too many cells
    made = []  # the levels made from every cell's sums (dense), or else from the non-empty cells'
    name = "_dense_level" if dense else "_level"
    level = getattr(convolution, name)
    monkeypatch.setattr(convolution, name, lambda face, *rest: made.append(face) or level(face, *rest))
    lazy = convolution.LazyPyramid(env)
    lazy.level(big_pyramid.faces[1])
    assert made == big_pyramid.faces[1:]
    lazy.level(big_pyramid.faces[0])
    assert made == big_pyramid.faces[1:] + big_pyramid.faces[:1]


def _dark_half_map() -> Environment:
    """Random texels, black where x < 0 (cells with power 0 and a token moment), and a bright spot."""
    image = np.random.default_rng(5).uniform(0.0, 2.0, (128, 256, 3)).astype(np.float32)
    image[:, 64:192] = 0.0
    image[40, 10] = 5e4
    return Environment("latlong", image)


@pytest.mark.parametrize("finest", [64, 32, 16])
def test_every_cells_sums_halved_make_the_levels_the_non_empty_cells_merge_into(monkeypatch, finest):
    """The pyramid built from every cell's sums (halved grid to grid, bucketed by cell: grids up to
    DENSE_CELLS) is the one built from the non-empty cells (merged by _merge, bucketed by sorting
    the centroids), to the bit, level after level."""
    env = _dark_half_map()
    texels_in_chunks(monkeypatch, 256 * 40)  # several chunks
    dense = convolution.LazyPyramid(env, finest)
    dense.level(finest)
    monkeypatch.setattr(convolution, "DENSE_CELLS", 0)
    sparse = convolution.LazyPyramid(env, finest)
    sparse.level(finest)
    assert sorted(dense.built) == sorted(sparse.built) == sorted(dense.faces)
    for face in dense.faces:
        assert _same_level(dense.built[face], sparse.built[face]), face
        assert dense.built[face].bucket_grid == sparse.built[face].bucket_grid


@pytest.mark.parametrize("ratio", [3.0, 4.0])
@pytest.mark.parametrize("red_gain", [1.0, 2.0**100])  # 2^100: only red's power passes 2^64
def test_a_level_from_every_cells_sums_is_the_level_from_the_non_empty_ones(ratio, red_gain):
    """_dense_level of a grid's sums equals _level of its non-empty cells' sums, whether the bucket
    grid divides the face (cells moved in blocks) or not (ratio 3: sorted as _level sorts), and
    whichever channel holds the peak that decides the float32 scaling."""
    env = _dark_half_map()
    for face in (128, 16, 8, 4):
        sums = convolution._dense_finest(env, face)
        sums[3] *= red_gain
        used = np.flatnonzero(sums[6] > 0)
        assert face != 128 or len(used) < 0.5 * sums.shape[1]  # cells finer than the texels: many are empty
        got = convolution._dense_level(face, sums, ratio)
        assert _same_level(got, convolution._level(face, sums[:3, used].T, sums[3:, used].T, ratio))


@pytest.mark.parametrize("peak", [0.0, 1.0, 1000.0, 2.0**64, 2.0**64 * 1.5, 2.0**65, 3.0**64, 2.0**100, 3.0e38])
def test_power_scale_brings_a_peak_past_2_64_to_at_most_2_64_by_a_power_of_two(peak):
    """_power_scale (its docstring): 1 for peaks up to 2^64; above, the power of two that puts the
    peak in (2^63, 2^64] (exact scaling, so that P = power / solid angle is unchanged)."""
    scale = convolution._power_scale(peak)
    if peak <= 2.0**64:
        assert scale == 1.0
    else:
        mantissa, _ = np.frexp(scale)
        assert mantissa == 0.5 and 2.0**63 < peak * scale <= 2.0**64


def test_halving_adds_the_four_children_of_each_cell():
    """_halve against an explicit loop over the coarse grid's cells (face, row, column)."""
    face = 8
    sums = np.random.default_rng(2).normal(size=(3, 6 * face * face))  # channel by channel
    got = convolution._halve(sums, face)
    half = face // 2
    assert got.shape == (3, 6 * half * half)
    for f in range(6):
        for row in range(half):
            for column in range(half):
                children = [(f * face + 2 * row + dr) * face + 2 * column + dc for dr in (0, 1) for dc in (0, 1)]
                assert np.array_equal(got[:, (f * half + row) * half + column], ((sums[:, children[0]] + sums[
                    :, children[1]]) + sums[:, children[2]]) + sums[:, children[3]])


@pytest.mark.parametrize("finest", [7, 10, 12])  # faces that do not halve down to 4 by powers of two
def test_a_pyramid_of_any_finest_face_holds_the_whole_map_at_every_level(finest):
    """Every level holds the map's power and solid angle (4 pi), whatever the finest face; faces
    halve (rounding down) while above 4."""
    env = _dark_half_map()
    pyramid = convolution.LazyPyramid(env, finest)
    pyramid.level(finest)
    assert sorted(pyramid.built, reverse=True) == pyramid.faces == {7: [7, 3], 10: [10, 5, 2], 12: [12, 6, 3]}[finest]
    omega = env.solid_angles()
    expected = np.concatenate([(env.image * omega[..., None]).reshape(-1, 3).sum(0), [omega.sum()]])
    for level in pyramid.built.values():
        assert level.power.astype(np.float64).sum(0) == pytest.approx(expected, rel=1e-5)


def test_workers_of_a_map_resampled_to_a_cube_do_not_sum_the_original(monkeypatch):
    """A map under MIN_TEXELS is clustered from its 16-face cube; workers forked with the original
    map do not sum its texels for it (the pieces mode of large maps): the same pyramid as alone."""
    from pbrtool.workers import sharing_pool

    tiny = Environment("latlong", np.random.default_rng(4).uniform(0.1, 1.0, (8, 16, 3)).astype(np.float32))
    alone = convolution.LazyPyramid(tiny)
    alone.level(16)
    with sharing_pool(2, tiny) as pool:
        shared = convolution.LazyPyramid(tiny)
        shared.pool = pool
        shared.level(16)
    assert all(_same_level(alone.built[face], shared.built[face]) for face in alone.faces)


def test_a_finer_level_is_not_built_when_its_coarser_neighbour_already_costs_too_much(big_pyramid):
    """The first band's level L at budget 0; at a budget under L's own pair count the plan keeps L
    and never builds the level finer than L (it has at least L's clusters, so it would cost more)."""
    env = Environment("latlong", np.random.default_rng(3).uniform(0.1, 1.0, (256, 512, 3)).astype(np.float32))
    spacing, alpha = 2 / 64, 0.05
    first = convolution.plan_bands(alpha, big_pyramid, convolution.ConvolutionQuality(pair_budget=0.0), spacing)[0]
    finer = big_pyramid.faces[big_pyramid.faces.index(first.clusters.face) - 1]
    budget = 0.75 * _pairs(first, first.clusters, spacing)
    lazy = convolution.LazyPyramid(env)
    planned = convolution.plan_bands(alpha, lazy, convolution.ConvolutionQuality(pair_budget=budget), spacing)
    assert planned[0].clusters.face == first.clusters.face and first.clusters.face != big_pyramid.faces[0]
    assert finer not in lazy.built


def test_bands_evaluated_on_coarser_cubes_add_up_to_the_brute_force_prefilter():
    """convolve() at an output spacing where some bands are evaluated on a coarser cube and read
    bilinearly: the sum of every band is the GGX prefilter summed over every texel (the lobe
    written out here: D(h) <d.l> with cos^2 theta_h = (1 + d.l) / 2, Walter et al. 2007 eq. 33)."""
    env = _map()
    alpha, spacing = 0.2, 2.0 / 63  # a 64-texel face's spacing
    quality = convolution.ConvolutionQuality()
    pyramid = convolution.ClusterPyramid.build(env)
    bands = convolution.plan_bands(alpha, pyramid, quality, spacing)
    assert any(band.face for band in bands) and any(not band.face for band in bands)
    d = unit_vectors(150, seed=5)
    got = convolution.convolve(d, alpha, pyramid, quality, spacing, bands=bands)
    texels = latlong_directions(64, 32).reshape(-1, 3)
    omega = env.solid_angles().reshape(-1)
    cosine = np.clip(d @ texels.T, -1.0, 1.0)
    cos2 = 0.5 * (1.0 + cosine)
    lobe = alpha**2 / (np.pi * (cos2 * (alpha**2 - 1.0) + 1.0) ** 2) * np.maximum(cosine, 0.0) * omega
    expected = lobe @ env.image.reshape(-1, 3).astype(np.float64) / lobe.sum(axis=1, keepdims=True)
    relative = np.abs(got - expected) / np.maximum(expected, 1e-3 * expected.max())
    assert np.median(relative) < 2e-3 and relative.max() < 2e-2  # measured: 5e-4 and 9e-3
