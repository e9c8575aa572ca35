"""The accuracy measure the benchmarks and scene bakes report: relative error at random directions."""

import numpy as np
import pytest

from pbrtool.ibl import accuracy, envmap
from pbrtool.ibl.environment import Environment


def test_random_directions_are_seeded_unit_vectors_spread_over_the_sphere():
    d = accuracy.random_directions(20000, seed=3)
    assert d.shape == (20000, 3) and np.allclose(np.linalg.norm(d, axis=1), 1)
    assert np.array_equal(d, accuracy.random_directions(20000, seed=3))
    assert not np.array_equal(d[:10], accuracy.random_directions(10, seed=4))
    assert np.abs(d.mean(axis=0)).max() < 0.02  # uniform: the mean vector is 0 (sd 0.004 here)
    assert np.allclose((d**2).mean(axis=0), 1 / 3, atol=0.01)


def test_relative_error_is_the_worst_channel_over_the_brightest():
    value = np.array([[1.1, 2.0, 0.0], [0.0, 0.0, 0.0]])
    reference = np.array([[1.0, 2.5, 0.2], [0.0, 0.0, 0.0]])
    assert accuracy.relative_error(value, reference).tolist() == pytest.approx([0.5 / 2.5, 0.0])


def test_relative_error_is_per_direction_for_any_leading_shape_and_any_scale():
    """Each direction is divided by its own brightest channel, however faint (cube faces keep their shape)."""
    reference = np.array([[[4.0, 1.0, 1.0], [1e-4, 2e-4, 0.0]], [[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]]])
    value = reference * np.array([1.5, 1.0, 1.0])
    expected = np.array([[2.0 / 4.0, 0.5e-4 / 2e-4], [0.5, 0.5]])
    assert accuracy.relative_error(value, reference) == pytest.approx(expected, rel=1e-12)


def test_level_errors_pool_levels_and_summarize_them():
    errors = accuracy.LevelErrors({1: np.array([0.1, 0.3, 0.2]), 3: np.arange(10.0)}, 10)
    pooled = np.concatenate([[0.1, 0.3, 0.2], np.arange(10.0)])
    assert np.array_equal(errors.pooled(), pooled)
    assert errors.median() == np.median(pooled) and errors.p90() == np.percentile(pooled, 90)
    assert errors.by_level() == {1: (0.2, pytest.approx(0.28)), 3: (4.5, pytest.approx(8.1))}
    empty = accuracy.LevelErrors({}, 0)
    assert empty.pooled().size == 0 and empty.median() == 0.0 and empty.p90() == 0.0


def test_prefilter_errors_of_a_constant_map():
    """Every prefiltered level of a constant map is that constant; one 10 % too bright is 10 % off."""
    env = Environment("latlong", np.full((16, 32, 3), [1.0, 2.0, 4.0], np.float32))
    right = np.full((6, 4, 4, 3), [1.0, 2.0, 4.0])
    levels = [None, right, right * 1.1, None, right * 0.5]
    d = accuracy.random_directions(50, seed=1)
    result = accuracy.prefilter_errors(env, levels, [0, 0.25, 0.5, 0.75, 1.0], d)
    assert sorted(result.errors) == [1, 2, 4] and result.directions == 50
    assert np.allclose(result.errors[1], 0, atol=1e-6)
    assert np.allclose(result.errors[2], 0.1, atol=1e-6)
    assert np.allclose(result.errors[4], 0.5, atol=1e-6)
    only = accuracy.prefilter_errors(env, [right, right * 2, right], [0, 0.5, 1.0], d, only={1})
    assert list(only.errors) == [1] and np.allclose(only.errors[1], 1.0, atol=1e-6)


def test_prefilter_errors_use_the_levels_roughness():
    """A map bright on one side: the level labelled with the wrong roughness is visibly off."""
    d = envmap.latlong_directions(64, 32)
    env = Environment("latlong", (1 + d[..., :1].clip(0)).repeat(3, -1).astype(np.float32))
    probes = accuracy.random_directions(40, seed=2)
    from pbrtool.ibl.brute_force import prefiltered_reference
    cube_d = envmap.cube_directions(8)
    cube_d = cube_d / np.linalg.norm(cube_d, axis=-1, keepdims=True)
    level = prefiltered_reference(cube_d.reshape(-1, 3), env, 0.5**2).reshape(6, 8, 8, 3)
    good = accuracy.prefilter_errors(env, [None, level], [0, 0.5], probes).errors[1]
    wrong = accuracy.prefilter_errors(env, [None, level], [0, 0.1], probes).errors[1]
    assert np.median(good) < 0.01 < np.median(wrong)
