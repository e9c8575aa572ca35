import numpy as np
import pytest

from pbrtool.ibl import dfg
from pbrtool.render.model import DfgTable


def test_dfg_rows_on_demand_are_the_tables_rows():
    quality = dfg.DfgQuality("quadrature", 64)
    whole = DfgTable(dfg.bake(16, cloth=True, quality=quality))
    lazy = DfgTable.on_demand(16, cloth=True, quality=quality)
    n_dot_v = np.linspace(0.0, 1.0, 33)
    for roughness in (0.0, 0.3, 1.0):
        assert np.array_equal(lazy.lookup(n_dot_v, roughness), whole.lookup(n_dot_v, roughness))
    assert np.flatnonzero(lazy.baked).tolist() == [0, 1, 4, 5, 14, 15]  # two rows about each roughness


@pytest.mark.parametrize("size, cloth", [(2, False), (2, True), (16, False)])
def test_rows_on_demand_of_tiny_and_plain_tables(size, cloth):
    """A 2-row table read at roughness 1 needs both its rows; a table without the cloth channel is
    baked as the plain table."""
    quality = dfg.DfgQuality("quadrature", 64)
    whole = DfgTable(dfg.bake(size, cloth=cloth, quality=quality))
    lazy = DfgTable.on_demand(size, cloth=cloth, quality=quality)
    n_dot_v = np.linspace(0.0, 1.0, 9)
    for roughness in (1.0, 0.0, 0.6):
        got = lazy.lookup(n_dot_v, roughness)
        assert got.shape == (9, 3 if cloth else 2)
        assert np.array_equal(got, whole.lookup(n_dot_v, roughness))


def test_the_cloth_model_is_charlie_sheen_over_lambert():
    """Filament.md "Cloth model": f = diffuseColor / pi + D_Charlie V_Neubelt sheenColor, with
    D = (2 + 1/alpha) sin(theta_h)^(1/alpha) / (2 pi) and V = 1 / (4 (NoL + NoV - NoL NoV)),
    written out here; f <n.l> is returned, zero below the horizon."""
    import math

    from pbrtool.material.derived import shading_inputs
    from pbrtool.material.schema import Material
    from pbrtool.render.model import SurfaceModel

    material = Material.model_validate({"shadingModel": "cloth", "baseColor": {"linear": [0.5, 0.3, 0.2]},
                                        "sheenColor": {"linear": [0.2, 0.4, 0.6]}, "roughness": 0.6})
    model = SurfaceModel(shading_inputs(material), DfgTable(dfg.bake(8, cloth=True)))
    assert model.lobes == ("diffuse", "sheen")  # the two terms above, and no specular lobe
    rng = np.random.default_rng(5)
    n = np.tile([0.0, 0.0, 1.0], (40, 1))
    v, l = rng.normal(size=(2, 40, 3))
    v[:, 2], l[:, 2] = np.abs(v[:, 2]) + 0.1, np.abs(l[:, 2]) + 0.1
    l[-1, 2] = -1.0  # below the horizon
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    l /= np.linalg.norm(l, axis=1, keepdims=True)
    got = model.evaluate(n, v, l)
    alpha = 0.36
    for k in range(40):
        nv, nl = v[k, 2], l[k, 2]
        if nl <= 0:
            assert not got[k].any()
            continue
        h = (v[k] + l[k]) / np.linalg.norm(v[k] + l[k])
        d = (2 + 1 / alpha) * (1 - h[2] ** 2) ** (0.5 / alpha) / (2 * math.pi)
        vis = 1 / (4 * (nl + nv - nl * nv))
        f = np.array([0.5, 0.3, 0.2]) / math.pi + d * vis * np.array([0.2, 0.4, 0.6])
        assert got[k] == pytest.approx(f * nl, rel=1e-9)


def test_the_tangent_circles_the_poles_axis():
    """t = (+Y x n) / |+Y x n| = (z, 0, -x) / sqrt(x^2 + z^2), along increasing longitude; b = n x t;
    at the poles, where +Y x n vanishes, t = +X."""
    from pbrtool.render.model import tangent_frame

    n = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.6, 0.0, 0.8], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0],
                  [0.48, 0.6, 0.64]])
    t, b = tangent_frame(n)
    horizontal = np.hypot(n[:, 0], n[:, 2])
    safe = np.where(horizontal > 0, horizontal, 1)
    expected = np.where((horizontal > 0)[:, None], np.stack([n[:, 2], 0 * n[:, 0], -n[:, 0]], 1) / safe[:, None],
                        [1.0, 0.0, 0.0])
    assert np.allclose(t, expected, atol=1e-15)
    assert np.allclose(b, np.cross(n, expected), atol=1e-15)
