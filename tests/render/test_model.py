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


def test_the_anisotropic_lobe_is_filaments_d_and_v_in_the_tangent_frame():
    """Filament.md "Anisotropic model", written out here: at = alpha (1 + a), ab = alpha (1 - a),
    D = 1 / (pi at ab (ToH^2/at^2 + BoH^2/ab^2 + NoH^2)^2),
    V = 0.5 / (NoL |(at ToV, ab BoV, NoV)| + NoV |(at ToL, ab BoL, NoL)|), F Schlick; at n = +Z the
    tangent is +X and the bitangent +Y (tangent_frame). A metal without energy compensation: f = D V F."""
    from pbrtool.material.derived import shading_inputs
    from pbrtool.material.schema import Material
    from pbrtool.render.model import SurfaceModel

    f0 = np.array([0.9, 0.6, 0.3])
    material = Material.model_validate({"metallic": 1, "baseColor": {"linear": f0.tolist()}, "roughness": 0.5,
                                        "anisotropy": 0.6})
    model = SurfaceModel(shading_inputs(material), DfgTable(dfg.bake(8)), energy_compensation=False)
    assert model.anisotropic
    rng = np.random.default_rng(6)
    v, l = rng.normal(size=(2, 30, 3))
    v[:, 2], l[:, 2] = np.abs(v[:, 2]) + 0.2, np.abs(l[:, 2]) + 0.2
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    l /= np.linalg.norm(l, axis=1, keepdims=True)
    got = model.evaluate(np.tile([0.0, 0.0, 1.0], (30, 1)), v, l)
    at, ab = 0.25 * 1.6, 0.25 * 0.4
    for k in range(30):
        h = (v[k] + l[k]) / np.linalg.norm(v[k] + l[k])
        d = 1 / (np.pi * at * ab * (h[0] ** 2 / at**2 + h[1] ** 2 / ab**2 + h[2] ** 2) ** 2)
        vis = 0.5 / (l[k, 2] * np.linalg.norm([at * v[k, 0], ab * v[k, 1], v[k, 2]])
                     + v[k, 2] * np.linalg.norm([at * l[k, 0], ab * l[k, 1], l[k, 2]]))
        fresnel = f0 + (1 - f0) * (1 - l[k] @ h) ** 5
        assert got[k] == pytest.approx(d * vis * fresnel * l[k, 2], rel=1e-9)


def test_a_view_below_the_shading_horizon_is_shaded_as_grazing():
    """Normal maps can tilt n away from the viewer: NoV < 0 is taken as NoV = 1e-5 (grazing) in
    V_SmithGGXCorrelated = 0.5 / (NoL sqrt(NoV^2 (1 - a2) + a2) + NoV sqrt(NoL^2 (1 - a2) + a2)),
    with D_GGX = a2 / (pi (NoH^2 (a2 - 1) + 1)^2) and F Schlick at the half vector, written out here."""
    from pbrtool.material.derived import shading_inputs
    from pbrtool.material.schema import Material
    from pbrtool.render.model import SurfaceModel

    f0 = np.array([0.9, 0.6, 0.3])
    material = Material.model_validate({"metallic": 1, "baseColor": {"linear": f0.tolist()}, "roughness": 0.5})
    model = SurfaceModel(shading_inputs(material), DfgTable(dfg.bake(8)), energy_compensation=False)
    v = np.array([[0.0, np.sqrt(1 - 0.1**2), -0.1]])
    l = np.array([[0.0, -0.6, 0.8]])
    got = model.evaluate(np.array([[0.0, 0.0, 1.0]]), v, l)[0]
    a2 = 0.25**2
    h = (v[0] + l[0]) / np.linalg.norm(v[0] + l[0])
    nv, nl = 1e-5, 0.8
    d = a2 / (np.pi * (h[2] ** 2 * (a2 - 1) + 1) ** 2)
    vis = 0.5 / (nl * np.sqrt(nv**2 * (1 - a2) + a2) + nv * np.sqrt(nl**2 * (1 - a2) + a2))
    assert got == pytest.approx(d * vis * (f0 + (1 - f0) * (1 - l[0] @ h) ** 5) * nl, rel=1e-9)


def test_sheen_on_a_lit_material_adds_its_albedo_and_scales_what_is_under_it():
    """Filament.md "Sheen": albedo sheenColor DFG_cloth(NoV, sheenRoughness) and the layers below
    scaled by 1 - max(sheenColor) DFG_cloth, with DFG_cloth from the scipy reference in tests/ (the
    table's bilinear reads are within 2e-3 of it at 64 texels)."""
    from pbrtool.material.derived import shading_inputs
    from pbrtool.material.schema import Material
    from pbrtool.render.model import SurfaceModel
    from tests.ibl.dfg_reference import reference_dfg

    material = Material.model_validate({"baseColor": [0.5] * 3, "sheenColor": {"linear": [0.3, 0.5, 0.1]},
                                        "sheenRoughness": 0.6})
    model = SurfaceModel(shading_inputs(material), DfgTable(dfg.bake(64, cloth=True)))
    n_dot_v = np.array([0.5])
    albedo, scaling = model.sheen_terms(n_dot_v)
    cloth = np.array([reference_dfg(nv, 0.6, "cloth", epsabs=1e-6) for nv in n_dot_v])[:, None]
    assert np.abs(albedo - cloth * [0.3, 0.5, 0.1]).max() < 2e-3
    assert np.abs(scaling - (1 - 0.5 * cloth)).max() < 2e-3
    assert cloth.min() > 0.05  # large enough to tell 1 - 0.5 c from 1 + 0.5 c or 2 - 0.5 c


def test_taking_pixels_indexes_whichever_colours_are_per_pixel():
    from pbrtool.material.derived import shading_inputs
    from pbrtool.material.schema import Material
    from pbrtool.render.model import SurfaceModel

    inputs = shading_inputs(Material.model_validate({"baseColor": [0.5] * 3}))
    table = DfgTable(dfg.bake(4))
    colours = np.arange(12.0).reshape(4, 3)
    rows = np.array([2, 0, 2])
    for f0_px, diffuse_px in ((colours, None), (None, colours), (colours, colours + 1)):
        model = SurfaceModel(inputs, table, False, "burley", ("diffuse",), f0_px=f0_px, diffuse_px=diffuse_px)
        taken = model.take(rows)
        assert (taken.dfg, taken.energy_compensation, taken.diffuse_model, taken.lobes) == (
            table, False, "burley", ("diffuse",))
        assert (taken.f0_px is None) is (f0_px is None) and (taken.diffuse_px is None) is (diffuse_px is None)
        if f0_px is not None:
            assert np.array_equal(taken.f0, f0_px[rows])
        if diffuse_px is not None:
            assert np.array_equal(taken.diffuse_color, diffuse_px[rows])
    constant = SurfaceModel(inputs, table)
    assert constant.take(rows) is constant


@pytest.mark.parametrize("material", [
    {"metallic": 1, "baseColor": [0.9, 0.6, 0.3], "roughness": 0},
    {"baseColor": [0.5, 0.5, 0.5], "roughness": 0.5, "clearCoat": 1, "clearCoatRoughness": 0},
    {"baseColor": [0.5, 0.5, 0.5], "roughness": 0, "sheenColor": [0.5, 0.5, 0.5], "sheenRoughness": 0},
])
def test_float32_directions_at_a_smooth_peak_give_the_float64_result(material):
    """Half vectors within 0.006 rad of n, at the smallest roughness (alpha = 0.045^2, alpha^2 = 4e-6):
    1 - NoH^2 in float32 is round-off of the size of alpha^2 there, |n x h|^2 is not (Filament.md),
    so float32 normals and directions (normal maps') give the float64 BRDF to 1e-4."""
    from pbrtool.material.derived import shading_inputs
    from pbrtool.material.schema import Material
    from pbrtool.render.model import SurfaceModel

    model = SurfaceModel(shading_inputs(Material.model_validate(material)), DfgTable(dfg.bake(8, cloth=True)))
    offsets = np.linspace(-0.006, 0.006, 25)
    n = np.tile([0.0, 0.0, 1.0], (25, 1))
    v = np.tile([np.sin(0.3), 0.0, np.cos(0.3)], (25, 1))
    l = np.stack([-np.sin(0.3 + 2 * offsets), np.zeros(25), np.cos(0.3 + 2 * offsets)], axis=-1)
    exact = model.evaluate(n, v, l)
    single = model.evaluate(n.astype(np.float32), v.astype(np.float32), l.astype(np.float32))
    assert np.allclose(single, exact, rtol=1e-4, atol=0)


def test_an_unlit_surface_reflects_nothing():
    """Unlit materials show their emission only (Filament's unlit model): f(v, l) = 0."""
    from pbrtool.material.derived import shading_inputs
    from pbrtool.material.schema import Material
    from pbrtool.render.model import SurfaceModel

    material = Material.model_validate({"shadingModel": "unlit", "baseColor": [0.8, 0.8, 0.8]})
    model = SurfaceModel(shading_inputs(material), DfgTable(dfg.bake(8)))
    n = np.tile([0.0, 0.0, 1.0], (3, 1))
    v = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [0.0, 0.6, 0.8]])
    assert np.array_equal(model.evaluate(n, v, v[::-1]), np.zeros((3, 3)))


def test_the_clear_coat_layer_is_filaments_at_oblique_half_vectors():
    """Filament.md 'Clear coat', written out here: f = f_base (1 - Fc) + Dc Vc Fc, Fc = clearCoat
    (0.04 + 0.96 (1 - LoH)^5), Dc GGX at alpha_c = 0.6^2, Vc = 1 / (4 LoH^2); the base is the same
    material without the coat. LoH down to 0.2, where (1 - LoH)^5 is a third."""
    from pbrtool.material.derived import shading_inputs
    from pbrtool.material.schema import Material
    from pbrtool.render.model import SurfaceModel

    common = {"baseColor": [0.5, 0.4, 0.3], "roughness": 0.5}
    table = DfgTable(dfg.bake(8))
    coated = SurfaceModel(shading_inputs(Material.model_validate({**common, "clearCoat": 0.7,
                                                                  "clearCoatRoughness": 0.6})), table)
    base = SurfaceModel(shading_inputs(Material.model_validate(common)), table)
    angles = np.radians([5.0, 30.0, 60.0, 78.0])
    n = np.tile([0.0, 0.0, 1.0], (4, 1))
    v = np.stack([np.sin(angles), np.zeros(4), np.cos(angles)], axis=-1)
    l = np.stack([-np.sin(angles + 0.1), np.zeros(4), np.cos(angles + 0.1)], axis=-1)
    h = (v + l) / np.linalg.norm(v + l, axis=-1, keepdims=True)
    loh, noh, nol = np.sum(l * h, -1), h[:, 2], l[:, 2]
    fc = 0.7 * (0.04 + 0.96 * (1 - loh) ** 5)
    alpha = 0.36
    dc = alpha**2 / (np.pi * (noh**2 * (alpha**2 - 1) + 1) ** 2)
    expected = base.evaluate(n, v, l) * (1 - fc)[:, None] + (dc / (4 * loh**2) * fc * nol)[:, None]
    assert loh.min() < 0.25
    assert np.allclose(coated.evaluate(n, v, l), expected, rtol=1e-9, atol=0)


@pytest.mark.parametrize("anisotropy, roughness", [(0.6, 0.1), (-0.6, 0.1), (0.8, 0.5), (-0.3, 0.7)])
def test_the_bent_reflection_is_filaments(anisotropy, roughness):
    """Filament.md "Anisotropic model" (McAuley 2016), written out here at n = +Z (tangent +X,
    bitangent +Y): direction = bitangent for anisotropy >= 0, else tangent; the anisotropic normal
    (direction x v) x direction; bend = |anisotropy| saturate(5 roughness); bent = normalize(mix(n,
    anisotropic normal, bend)); r = reflect(-v, bent) = 2 (bent.v) bent - v."""
    from pbrtool.material.derived import shading_inputs
    from pbrtool.material.schema import Material
    from pbrtool.render.model import SurfaceModel
    from pbrtool.render.split_sum import bent_reflection

    material = Material.model_validate({"metallic": 1, "roughness": roughness, "anisotropy": anisotropy})
    model = SurfaceModel(shading_inputs(material), DfgTable(dfg.bake(8)))
    rng = np.random.default_rng(31)
    v = rng.normal(size=(6, 3))
    v[:, 2] = np.abs(v[:, 2]) + 0.1
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    n = np.tile([0.0, 0.0, 1.0], (6, 1))
    direction = np.array([0.0, 1.0, 0.0]) if anisotropy >= 0 else np.array([1.0, 0.0, 0.0])
    bend = abs(anisotropy) * min(max(5 * roughness, 0.0), 1.0)
    expected = []
    for view in v:
        normal = np.cross(np.cross(direction, view), direction)
        bent = (1 - bend) * np.array([0.0, 0.0, 1.0]) + bend * normal
        bent /= np.linalg.norm(bent)
        expected.append(2 * (bent @ view) * bent - view)
    assert np.allclose(bent_reflection(model, n, v), expected, rtol=0, atol=1e-12)
