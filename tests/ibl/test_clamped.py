"""Clamping where outputs are written (pbrtool.ibl.environment.Clamped): what it changes, what it
counts and what it says."""

import numpy as np

from pbrtool.ibl.environment import Clamped


def test_negative_values_become_0_and_each_texel_is_counted_once():
    clamped = Clamped()
    level = np.ones((2, 3, 3), np.float32)
    level[0, 1] = [-2.0, -1.0, 0.5]  # one texel, two negative channels
    level[1, 2, 2] = -0.25
    level[1, 0] = [0.0, 1.0, 1.0]  # 0 is not negative
    out = clamped.clamp(level)
    assert out.dtype == np.float32 and out.shape == level.shape and out.min() == 0.0
    assert np.array_equal(out[level >= 0], level[level >= 0])
    assert clamped.texels == 2 and clamped.deepest == -2.0
    cube = np.full((6, 2, 2, 3), 0.5, np.float32)
    cube[3, 1, 0, 0] = -7.0
    clamped.clamp(cube)  # counts add up over the arrays, the deepest is the least of them
    assert clamped.texels == 3 and clamped.deepest == -7.0
    assert clamped.phrase() == "3 written texels came out negative and were clamped to 0 (the deepest -7)"
    assert clamped.phrase("pixels").startswith("3 written pixels came out negative")


def test_an_array_with_no_negative_value_is_returned_as_it_is():
    clamped = Clamped()
    level = np.zeros((4, 4, 3), np.float32)
    assert clamped.clamp(level) is level and clamped.clamp(np.zeros((0, 3), np.float32)).size == 0
    assert clamped.texels == 0 and clamped.deepest == 0.0
    assert clamped.phrase() == "no written texel came out negative"
    assert clamped.phrase("pixels") == "no written pixel came out negative"
