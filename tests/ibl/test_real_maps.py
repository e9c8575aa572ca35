"""The prefilter on captured environment maps (OpenEXR's KernerEnv and StageEnv, in both of
OpenEXR's layouts; smaller copies in tests/data/openexr-images, see downsample.py there), against
the reference of tests/ibl/texel_reference.py (written from the equations, importing no pbrtool
code).
"""


import numpy as np
import OpenImageIO as oiio
import pytest

from pbrtool.ibl import prefilter
from pbrtool.ibl.convolution import ClusterPyramid
from pbrtool.jobs.prefilter import read_source
from tests.common import DATA, unit_vectors
from tests.ibl.texel_reference import cube_texels, latlong_texels, read_pixels, reference, relative_error
from tests.tolerances import PREFILTER_GOALS

MAPS = ["KernerEnvLatLong.exr", "KernerEnvCube.exr", "StageEnvLatLong.exr", "StageEnvCube.exr"]
FACE = 64
LEVELS = 5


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
