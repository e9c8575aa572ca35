"""Lossy maps as the web ships them (tests/data/lossy, see its README): three of drei's presets
from npm's @pmndrs/assets (DWAB, with ringing), and OpenEXR's sample maps made lossy as such maps
are made (Lanczos-3 resize, then DWAA), whose lossless originals give the truth.

Their negative texels are kept signed (pbrtool.io.environments): the prefilter, the SH and the
irradiance are linear in them, and only written values are clamped at 0. The reference is
tests/ibl/texel_reference.py, written from the equations and importing no pbrtool code.
"""

from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from pbrtool.ibl import envmap, prefilter
from pbrtool.ibl.convolution import ClusterPyramid
from pbrtool.ibl.irradiance import irradiance_cube, sh_irradiance
from pbrtool.jobs.prefilter import read_source
from pbrtool.shading import sh
from tests.ibl import texel_reference as reference
from tests.tolerances import PREFILTER_GOALS

LOSSY = Path(__file__).resolve().parents[1] / "data" / "lossy"
PRESETS = ["sky.exr", "park.exr", "studio.exr"]
COPIES = ["KernerEnvLatLong", "StageEnvLatLong", "StageEnvCube"]
LEVELS = 5
FACE = 256  # the prefilter's default face: level k's texels are as far apart as in `pbrtool prefilter MAP`
ROUGHNESS = reference.level_roughness(LEVELS)
# the README's figures for the lossless captured maps (docs/accuracy.md): the 32-pixel irradiance
# cube's worst median and 90th percentile, SH irradiance's worst
IRRADIANCE_CUBE = (0.0030, 0.0085)
SH_IRRADIANCE = (0.1414, 0.9285)


def directions(count: int, seed: int) -> np.ndarray:
    d = np.random.default_rng(seed).normal(size=(count, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def shares(path: Path) -> np.ndarray:
    """Per channel, the negative texels' energy (radiance x solid angle) over the positive ones'."""
    _, omega, radiance = reference.texels_of(path)
    weighted = radiance * omega[:, None]
    return -np.minimum(weighted, 0).sum(axis=0) / np.maximum(weighted, 0).sum(axis=0)


def method_errors(environment, d, references, quality: str) -> dict[int, np.ndarray]:
    """Level -> relative errors of the prefilter at `d` (as it computes a level's texels) against `references`."""
    pyramid = ClusterPyramid.build(environment)
    return {k: reference.relative_error(
        prefilter.prefilter_directions(d, float(ROUGHNESS[k]) ** 2, pyramid, prefilter.PrefilterQuality(quality),
                                       prefilter.level_spacing("cube", FACE >> k)), references[k])
            for k in range(1, LEVELS)}


def median_p90(errors: np.ndarray) -> tuple[float, float]:
    return float(np.median(errors)), float(np.percentile(errors, 90))


@pytest.mark.parametrize(("name", "codec", "low", "high"), [
    ("sky.exr", "dwab", 0.10, 0.14), ("park.exr", "dwab", 0.14, 0.18), ("studio.exr", "dwab", 0.003, 0.008),
    ("KernerEnvLatLong_dwaa.exr", "dwaa", 0.01, 0.03), ("StageEnvLatLong_dwaa.exr", "dwaa", 0.005, 0.02)])
def test_the_maps_are_as_described(name, codec, low, high):
    """The files are lossy and their ringing holds the share of a channel's energy the README says."""
    image = oiio.ImageInput.open(str(LOSSY / name))
    compression = image.spec().get_string_attribute("compression")
    image.close()
    assert compression == codec
    assert low <= shares(LOSSY / name).max() <= high


@pytest.fixture(scope="module", params=PRESETS)
def preset(request):
    path = LOSSY / request.param
    d = directions(400, seed=3)
    texels = reference.texels_of(path)
    references = {k: reference.reference(d, texels, float(ROUGHNESS[k]) ** 2) for k in range(1, LEVELS)}
    environment, replaced = read_source(path)
    assert replaced == 0 and environment.image.min() < 0  # read on defaults, signed
    return request.param, environment, d, references


@pytest.mark.slow
@pytest.mark.parametrize("quality", list(PREFILTER_GOALS))
def test_every_level_meets_the_goals_against_the_signed_brute_force(preset, quality):
    name, environment, d, references = preset
    median_goal, p90_goal = PREFILTER_GOALS[quality]
    for k, errors in method_errors(environment, d, references, quality).items():
        median, p90 = median_p90(errors)
        assert median <= median_goal and p90 <= p90_goal, (name, k, median, p90)


@pytest.mark.slow
def test_clamping_the_input_first_would_miss_the_goals(preset):
    """What the signed filtering avoids: the ringing's negatives set to 0 before filtering add the
    energy they took away, and the rough levels of the maps with a sun drift far off the goals."""
    name, environment, d, references = preset
    clamped = environment.with_image(np.maximum(environment.image, 0))
    worst = max(median_p90(errors)[1] for errors in method_errors(clamped, d, references, "default").values())
    if name == "studio.exr":  # 0.5 % of the energy: clamping hardly matters
        assert worst <= 0.03
    else:
        assert worst > 0.10, (name, worst)


def truth():
    with np.load(LOSSY / "truth.npz") as stored:
        return {key: stored[key].astype(np.float64) for key in stored.files}


@pytest.mark.slow
@pytest.mark.parametrize("name", COPIES)
def test_the_prefilter_of_a_lossy_copy_is_as_close_to_the_original_as_its_brute_force(name):
    """Against the lossless original's brute force, the prefilter of the lossy copy is off by no
    more than the copy's own brute force is, plus the prefilter's goals; clamped first, it is off
    by more at some level."""
    known = truth()
    d = known["directions"]
    path = LOSSY / f"{name}_dwaa.exr"
    texels = reference.texels_of(path)
    environment, _ = read_source(path)
    originals = {k: known[f"{name}_prefilter"][k - 1] for k in range(1, LEVELS)}
    copies = {k: reference.reference(d, texels, float(ROUGHNESS[k]) ** 2) for k in range(1, LEVELS)}
    for quality, (median_goal, p90_goal) in PREFILTER_GOALS.items():
        for k, errors in method_errors(environment, d, originals, quality).items():
            own_median, own_p90 = median_p90(reference.relative_error(copies[k], originals[k]))
            median, p90 = median_p90(errors)
            assert median <= own_median + median_goal and p90 <= own_p90 + p90_goal, (quality, k, median, own_median)
    clamped = environment.with_image(np.maximum(environment.image, 0))
    median_goal, p90_goal = PREFILTER_GOALS["default"]
    missed = []
    for k, errors in method_errors(clamped, d, originals, "default").items():
        own_median, own_p90 = median_p90(reference.relative_error(copies[k], originals[k]))
        median, p90 = median_p90(errors)
        missed.append(median > own_median + median_goal or p90 > own_p90 + p90_goal)
    assert any(missed), name


@pytest.mark.parametrize("name", ["park.exr", "KernerEnvLatLong_dwaa.exr"])
def test_irradiance_is_the_signed_sum_within_the_lossless_figures(name):
    """The 32-pixel irradiance cube and the SH against brute-force E/pi of the signed texels,
    within the figures the README gives for lossless maps; and the SH are the projection of the
    signed texels (Ramamoorthi and Hanrahan 2001: Y_00 = 0.282095, Y_1m = 0.488603 (y, z, x),
    the clamped cosine's A_l = pi, 2 pi / 3, pi / 4), which clamping the input would change."""
    path = LOSSY / name
    environment, _ = read_source(path)
    texels = reference.texels_of(path)
    d = directions(300, seed=5)
    expected = reference.irradiance(d, texels)
    cube = irradiance_cube(environment)
    errors = reference.relative_error(envmap.cube_lookup(cube, d), expected)
    assert np.median(errors) <= IRRADIANCE_CUBE[0] and np.percentile(errors, 90) <= IRRADIANCE_CUBE[1]
    coefficients = sh_irradiance(environment)
    errors = reference.relative_error(sh.evaluate(coefficients, d), expected)
    assert np.median(errors) <= SH_IRRADIANCE[0] and np.percentile(errors, 90) <= SH_IRRADIANCE[1]
    texel_directions, omega, radiance = texels
    x, y, z = texel_directions.T
    basis = np.stack([np.full_like(x, 0.282095), 0.488603 * y, 0.488603 * z, 0.488603 * x], axis=1)
    projected = (basis * omega[:, None]).T @ radiance  # bands 0 and 1
    band = np.array([1.0, 2.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0])[:, None]  # A_l / pi
    at = np.stack([np.full(len(d), 0.282095), 0.488603 * d[:, 1], 0.488603 * d[:, 2], 0.488603 * d[:, 0]], axis=1)
    low_bands = at @ (band * projected)
    ours_low = sh.evaluate(np.concatenate([coefficients[:4], np.zeros((5, 3))]), d)
    assert np.allclose(ours_low, low_bands, rtol=1e-4, atol=1e-6 * np.abs(low_bands).max())
    clamped = sh_irradiance(environment.with_image(np.maximum(environment.image, 0)))
    assert np.abs(clamped[0] - coefficients[0]).max() > 1e-3 * np.abs(coefficients[0]).max()
