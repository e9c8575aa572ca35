"""The 3-vector helpers give NumPy's own results to the bit (np.sum, np.linalg.norm, np.cross),
and closed forms where NumPy is not the reference."""

import numpy as np
import pytest

from pbrtool.shading import vectors


@pytest.fixture
def pairs():
    rng = np.random.default_rng(7)
    return rng.normal(size=(5, 7, 3)), rng.normal(size=(5, 7, 3))


def test_dot_is_numpy_sum_to_the_bit(pairs):
    a, b = pairs
    assert np.array_equal(vectors.dot(a, b), np.sum(a * b, axis=-1))
    assert np.array_equal(vectors.dot(a, b, keepdims=True), np.sum(a * b, axis=-1, keepdims=True))


def test_dot_broadcasts_one_vector_and_keeps_float32():
    a = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]], np.float32)
    out = vectors.dot(a, np.array([1.0, 0.0, -1.0], np.float32))
    assert out.dtype == np.float32 and out.tolist() == [-2.0, -2.0]


def test_norm_is_numpy_norm_to_the_bit(pairs):
    a, _ = pairs
    assert np.array_equal(vectors.norm(a), np.linalg.norm(a, axis=-1))
    assert np.array_equal(vectors.norm(a, keepdims=True), np.linalg.norm(a, axis=-1, keepdims=True))
    assert vectors.norm(np.array([3.0, 4.0, 12.0])) == 13.0


def test_cross_is_numpy_cross_to_the_bit(pairs):
    a, b = pairs
    assert np.array_equal(vectors.cross(a, b), np.cross(a, b))
    up = np.array([0.0, 1.0, 0.0])
    assert np.array_equal(vectors.cross(up, a), np.cross(up, a))  # broadcast of one vector


def test_cross_of_the_axes_is_right_handed():
    x, y, z = np.eye(3)
    assert vectors.cross(x, y).tolist() == z.tolist()
    assert vectors.cross(y, z).tolist() == x.tolist()
    assert vectors.cross(z, x).tolist() == y.tolist()
    assert vectors.cross(y, x).tolist() == (-z).tolist()


def test_cross_broadcasts_either_side_and_keeps_the_inputs_precision(pairs):
    a, b = pairs
    up = np.array([0.0, 1.0, 0.0])
    assert np.array_equal(vectors.cross(a, up), np.cross(a, up))  # the larger array first
    a32, b32 = a.astype(np.float32), b.astype(np.float32)
    single = vectors.cross(a32, b32)
    assert single.dtype == np.float32 and np.array_equal(single, np.cross(a32, b32))
    assert vectors.cross(a32, b).dtype == np.float64 and vectors.cross(a, b32).dtype == np.float64


def test_largest_is_numpy_max_to_the_bit_nan_and_all(pairs):
    a, _ = pairs
    a[0, 0, 1] = np.nan
    a[1, 2] = [-np.inf, 2.0, np.inf]
    a[2, 3] = [-0.0, 0.0, -1.0]
    for values in (a, a.astype(np.float32), a[..., ::-1].copy()):
        expected = values.max(axis=-1)
        got = vectors.largest(values)
        assert got.dtype == expected.dtype and np.array_equal(got, expected, equal_nan=True)
    assert np.isnan(vectors.largest(a)[0, 0])
