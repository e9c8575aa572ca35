"""The prefilter on captured environment maps (OpenEXR's KernerEnv and StageEnv, in both of
OpenEXR's layouts; smaller copies in tests/data/openexr-images, see downsample.py there).

The reference is written here from the equations, importing no pbrtool kernel: the texels'
directions and solid angles follow OpenEXR's envmap formulas, and the GGX lobe is Walter et al.
2007 eq. 33, D(h) = alpha^2 / (pi cos^4(theta_h) (alpha^2 + tan^2(theta_h))^2), times <d.l>,
with cos^2(theta_h) = (1 + d.l) / 2 (n = v = d).
"""

from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from pbrtool.ibl import prefilter
from pbrtool.ibl.convolution import ClusterPyramid
from pbrtool.jobs.prefilter import read_source
from tests.common import DATA, unit_vectors
from tests.tolerances import PREFILTER_GOALS

MAPS = ["KernerEnvLatLong.exr", "KernerEnvCube.exr", "StageEnvLatLong.exr", "StageEnvCube.exr"]
FACE = 64
LEVELS = 5


def read_pixels(path: Path) -> np.ndarray:
    """Level 0 of the file as float RGB, read with OpenImageIO directly."""
    image = oiio.ImageInput.open(str(path))
    spec = image.spec()
    pixels = image.read_image(0, 0, 0, 3, oiio.FLOAT).reshape(spec.height, spec.width, 3)
    image.close()
    return pixels.astype(np.float64)


def latlong_texels(image):
    """OpenEXR LatLongMap: pixel (x, y) at latitude pi (1/2 - y/(H-1)), longitude 2 pi (1/2 - x/(W-1));
    its cell spans half a pixel either way (half cells on the edges)."""
    height, width = image.shape[:2]
    latitude = np.pi * (0.5 - np.arange(height) / (height - 1))
    longitude = 2 * np.pi * (0.5 - np.arange(width) / (width - 1))
    lat, lon = np.meshgrid(latitude, longitude, indexing="ij")
    d = np.stack([np.sin(lon) * np.cos(lat), np.sin(lat), np.cos(lon) * np.cos(lat)], -1)
    half = 0.5 * np.pi / (height - 1)
    band = np.sin(np.minimum(latitude + half, np.pi / 2)) - np.sin(np.maximum(latitude - half, -np.pi / 2))
    column = np.full(width, 2 * np.pi / (width - 1))
    column[[0, -1]] /= 2
    return d.reshape(-1, 3), (band[:, None] * column[None, :]).ravel(), image.reshape(-1, 3)


def cube_texels(image):
    """OpenEXR CubeMap, a 1:6 strip: position (i, j) of face f at a = 2i/(S-1) - 1, b = 2j/(S-1) - 1,
    direction +X (1, a, b), -X (-1, a, b), +Y (a, 1, b), -Y (a, -1, b), +Z (a, b, 1), -Z (a, b, -1),
    stored at the strip's (column, row) of ImfEnvmap's pixelPosition; a cell spans half a texel
    either way, and the solid angle of [x0, x1] x [y0, y1] on a face is the sum over its corners
    of +-atan(x y / sqrt(x^2 + y^2 + 1))."""
    size = image.shape[1]
    last = size - 1
    grid = np.linspace(-1, 1, size)
    j, i = np.meshgrid(np.arange(size), np.arange(size), indexing="ij")
    a, b = grid[i], grid[j]
    lo, hi = np.maximum(grid - 1 / last, -1), np.minimum(grid + 1 / last, 1)

    def corner(x, y):
        return np.arctan(x * y / np.sqrt(x * x + y * y + 1))

    omega = corner(hi[i], hi[j]) - corner(lo[i], hi[j]) - corner(hi[i], lo[j]) + corner(lo[i], lo[j])
    one = np.ones_like(a)
    axes = [(one, a, b), (-one, a, b), (a, one, b), (a, -one, b), (a, b, one), (a, b, -one)]
    place = [(j, last - i), (last - j, last - i), (i, last - j), (i, j), (last - i, last - j), (i, last - j)]
    directions, omegas, radiance = [], [], []
    for face in range(6):
        d = np.stack(axes[face], -1).reshape(-1, 3)
        directions.append(d / np.linalg.norm(d, axis=1, keepdims=True))
        omegas.append(omega.ravel())
        column, row = place[face]
        radiance.append(image[face * size + row.ravel(), column.ravel()])
    return np.concatenate(directions), np.concatenate(omegas), np.concatenate(radiance)


def ggx_lobe(cos_gamma, alpha):
    cos2 = np.clip(0.5 * (1 + cos_gamma), 1e-12, 1)
    tan2 = (1 - cos2) / cos2
    d = alpha**2 / (np.pi * cos2**2 * (alpha**2 + tan2) ** 2)
    return d * np.maximum(cos_gamma, 0)


def reference(directions, texels, alpha):
    texel_directions, omega, radiance = texels
    weights = ggx_lobe(directions @ texel_directions.T, alpha) * omega[None, :]
    return (weights @ radiance) / weights.sum(axis=1, keepdims=True)


def relative_error(value, expected):
    return np.abs(value - expected).max(axis=1) / expected.max(axis=1)


@pytest.fixture(scope="module", params=MAPS)
def real_map(request):
    path = DATA / request.param
    image = read_pixels(path)
    texels = cube_texels(image) if "Cube" in path.name else latlong_texels(image)
    d = unit_vectors(seed=11)
    roughness = prefilter.level_roughness(LEVELS)
    references = {k: reference(d, texels, roughness[k] ** 2) for k in range(1, LEVELS)}
    environment, _ = read_source(path)
    return ClusterPyramid.build(environment), d, references


def test_the_reference_reads_the_maps_as_pbrtool_does():
    """The test's own texel geometry and pbrtool's reader see the same radiance sums."""
    for name in MAPS:
        image = read_pixels(DATA / name)
        _, omega, radiance = cube_texels(image) if "Cube" in name else latlong_texels(image)
        environment, _ = read_source(DATA / name)
        ours = sum((w[:, None] * L).sum(axis=0) for _, w, L in environment.texels())
        assert np.allclose((omega[:, None] * radiance).sum(axis=0), ours, rtol=1e-3)
        assert omega.sum() == pytest.approx(4 * np.pi, rel=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("quality", list(PREFILTER_GOALS))
def test_every_level_meets_the_accuracy_goal(real_map, quality):
    pyramid, d, references = real_map
    median_goal, p90_goal = PREFILTER_GOALS[quality]
    roughness = prefilter.level_roughness(LEVELS)
    for k in range(1, LEVELS):
        spacing = prefilter.level_spacing("cube", FACE >> k)
        value = prefilter.prefilter_directions(d, roughness[k] ** 2, pyramid, prefilter.PrefilterQuality(quality),
                                               spacing)
        error = relative_error(value, references[k])
        assert np.median(error) <= median_goal, (k, np.median(error))
        assert np.percentile(error, 90) <= p90_goal, (k, np.percentile(error, 90))


@pytest.mark.slow
@pytest.mark.parametrize("quality", ["draft", "default", "high"])
def test_the_scene_planners_prefilter_curve_holds_on_the_real_maps(real_map, quality):
    """scene/plan.py reports PREFILTER_CURVE[quality] as the worst level's median error (measured on
    the full-size maps by benchmarks/prefilter_accuracy.py); on these copies it holds too."""
    from pbrtool.scene.plan import PREFILTER_CURVE

    pyramid, d, references = real_map
    roughness = prefilter.level_roughness(LEVELS)
    worst = 0.0
    for k in range(1, LEVELS):
        spacing = prefilter.level_spacing("cube", FACE >> k)
        value = prefilter.prefilter_directions(d, roughness[k] ** 2, pyramid, prefilter.PrefilterQuality(quality),
                                               spacing)
        worst = max(worst, float(np.median(relative_error(value, references[k]))))
    assert worst <= PREFILTER_CURVE[quality], (quality, worst)


@pytest.mark.parametrize("scene", ["Kerner", pytest.param("Stage", marks=pytest.mark.slow)])
def test_the_two_layouts_give_the_same_levels(scene):
    """OpenEXR's lat-long and cube copies of one scene prefilter to the same levels (the mirror
    level 0 excepted: it is the maps themselves, at their own resolutions)."""
    latlong = prefilter.prefilter_levels(read_source(DATA / f"{scene}EnvLatLong.exr")[0], 32, LEVELS)
    cube = prefilter.prefilter_levels(read_source(DATA / f"{scene}EnvCube.exr")[0], 32, LEVELS)
    for k in range(1, LEVELS):
        difference = relative_error(latlong.levels[k].reshape(-1, 3), cube.levels[k].reshape(-1, 3))
        assert np.median(difference) <= 0.005, k
        assert np.percentile(difference, 90) <= 0.02, k


def test_orientation_maps_agree_only_with_the_right_axes():
    """OpenEXR's orientation maps mark the axes; read in both layouts, they agree in every
    direction only as OpenEXR places them: of the 48 signed permutations of the axes, the
    identity matches best, by far."""
    latlong, _ = read_source(DATA / "OrientationLatLong.exr")
    cube, _ = read_source(DATA / "OrientationCube.exr")
    d = unit_vectors(4000, seed=5)
    ours = latlong.lookup(d).mean(axis=1)
    scores = {}
    for permutation in ([0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]):
        for signs in np.ndindex(2, 2, 2):
            flip = np.where(np.array(signs) == 1, -1.0, 1.0)
            other = cube.lookup(d[:, permutation] * flip).mean(axis=1)
            scores[(tuple(permutation), signs)] = np.corrcoef(ours, other)[0, 1]
    best = max(scores, key=scores.get)
    assert best == ((0, 1, 2), (0, 0, 0))
    runner_up = sorted(scores.values())[-2]
    assert scores[best] > 0.8 and scores[best] - runner_up > 0.15


@pytest.mark.parametrize("name", MAPS)
def test_mip_mapped_files_are_read_at_level_0(name):
    """The copies are tiled and mip-mapped like OpenEXR's originals; the reader takes level 0."""
    image = oiio.ImageInput.open(str(DATA / name))
    spec = image.spec()
    assert spec.tile_width > 0 and image.seek_subimage(0, 1)  # a second mip level exists
    image.close()
    environment, _ = read_source(DATA / name)
    texels = environment.texel_count
    assert texels == spec.width * spec.height
