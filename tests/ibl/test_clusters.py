"""The cluster pyramid's parts, checked against their definitions (ibl/convolution.py's docstring):
finest clusters hold their texels' power and brightness-weighted first moment, however the map is
chunked and whichever way (dense or sparse) the cells are summed; the geometric bounds hold."""

import numpy as np
import pytest

from pbrtool.ibl import convolution
from pbrtool.ibl.environment import Environment
from tests.common import latlong_directions


def _map() -> Environment:
    """64 x 32 texels: black where x < 0, under 1 elsewhere, one bright band (values differ per channel)."""
    d = latlong_directions(64, 32)
    rng = np.random.default_rng(11)
    image = rng.uniform(0.05, 0.9, size=(32, 64, 3)) * (d[..., :1] >= 0)
    image[10:12] *= 30.0
    return Environment("latlong", image.astype(np.float32))


def _chunked(monkeypatch, rows: int) -> None:
    """Environment.texels in chunks of `rows` rows of the 64-wide map."""
    texels = Environment.texels
    monkeypatch.setattr(Environment, "texels", lambda self, chunk=0: texels(self, chunk=64 * rows))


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
    _chunked(monkeypatch, rows)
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


def test_dense_and_sparse_cells_are_the_same_clusters(monkeypatch):
    env = _map()
    _chunked(monkeypatch, 11)
    dense = convolution._finest_clusters(env, 8)
    monkeypatch.setattr(convolution, "DENSE_CELLS", 0)
    sparse = convolution._finest_clusters(env, 8)
    assert np.array_equal(dense[0], sparse[0])
    assert np.allclose(dense[1], sparse[1], rtol=1e-12, atol=1e-30)
    assert np.allclose(dense[2], sparse[2], rtol=1e-12, atol=0)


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
