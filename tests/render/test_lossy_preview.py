"""The preview under a lossy map (tests/data/lossy): its reference sampler stays unbiased on signed
texels, and its own prefilter filters them signed, as `pbrtool prefilter` does."""

from pathlib import Path

import numpy as np
import pytest

from pbrtool.ibl import envmap
from pbrtool.jobs.lighting import prefilter_for_preview
from pbrtool.jobs.prefilter import read_source
from pbrtool.render.reference import EnvironmentSampler
from tests.ibl import texel_reference as reference

LOSSY = Path(__file__).resolve().parents[1] / "data" / "lossy"


def test_the_reference_sampler_estimates_a_signed_maps_integral_without_bias():
    """Importance sampling by |L|: the mean of L / pdf over samples is the signed sum of L dw over
    the texels (tests.ibl.texel_reference's solid angles), within 4 standard errors; sampling by
    the signed value would break the CDF where the ringing is."""
    environment, _ = read_source(LOSSY / "park.exr")
    sampler = EnvironmentSampler(environment.image)
    assert np.all(np.diff(sampler.cdf) >= 0)
    _, omega, radiance = reference.texels_of(LOSSY / "park.exr")
    expected = (radiance * omega[:, None]).sum(axis=0)
    rng = np.random.default_rng(4)
    count = 400_000
    d = sampler.sample(rng.random(count), rng.random((count, 2)))
    value, pdf = sampler.lookup(d)
    estimates = value / pdf[:, None]
    mean, error = estimates.mean(axis=0), estimates.std(axis=0) / np.sqrt(count)
    assert np.all(np.abs(mean - expected) <= 4 * error), (mean, expected, error)
    assert np.all(error < 0.01 * np.abs(expected))  # a test that can tell


@pytest.mark.slow
@pytest.mark.parametrize("name", ["park.exr", "sky.exr"])
def test_the_previews_own_prefilter_filters_the_ringing_signed(name):
    """The fast preview's levels (draft quality, as large as a 256-pixel sphere asks) against
    brute force on the signed texels: non-negative where they are stored, closer than the same
    prefilter of the map clamped first at every level, and 3 times closer at the roughest."""
    environment, _ = read_source(LOSSY / name)
    texels = reference.texels_of(LOSSY / name)
    d = np.random.default_rng(3).normal(size=(300, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    roughness = reference.level_roughness(5)
    signed = prefilter_for_preview(environment, 256)
    clamped = prefilter_for_preview(environment.with_image(np.maximum(environment.image, 0)), 256)
    assert all(level.min() >= 0 for level in signed.levels)
    medians = []
    for k in range(1, 5):
        expected = reference.reference(d, texels, roughness[k] ** 2)
        medians.append([np.median(reference.relative_error(envmap.cube_lookup(lighting.levels[k], d), expected))
                        for lighting in (signed, clamped)])
    assert all(ours <= first for ours, first in medians), medians
    assert 3 * medians[-1][0] <= medians[-1][1], medians
