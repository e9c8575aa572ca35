"""Textured spheres: the uv mapping and glTF's tangent-space convention worked out by hand,
a uniform texture shading exactly as the constant it stands for, a Lambert sphere under a white
furnace showing its texture's albedo, and textured pixels through both integrators."""

import numpy as np
import pytest

from pbrtool.ibl import dfg, procedural
from pbrtool.ibl.environment import Environment
from pbrtool.ibl.irradiance import sh_irradiance
from pbrtool.ibl.prefilter import prefilter_levels
from pbrtool.material.derived import shading_inputs
from pbrtool.material.schema import Material
from pbrtool.render.camera import intersect_unit_sphere, primary_rays
from pbrtool.render.model import DfgTable
from pbrtool.render.preview import PreviewSettings, render_preview
from pbrtool.render.split_sum import IblLighting
from pbrtool.render.textured import (
    ROUGHNESS_STEPS,
    SphereTextures,
    linear_texels,
    perturbed_normals,
    sample,
    sphere_uv,
    texel_groups,
)

DFG = DfgTable(dfg.bake(32, cloth=True))
STUDIO = procedural.studio(64, 32)


def lighting(image):
    env = Environment("latlong", image)
    result = prefilter_levels(env, 16, 5)
    return IblLighting(result.levels, result.roughness, sh_irradiance(env))


def render(materials, textured, mode="fast", image=STUDIO, cell=24, spp=16, progress=None, **settings):
    settings = PreviewSettings(cell=cell, columns=len(materials), mode=mode, spp=spp, **settings)
    ibl = lighting(image) if mode == "fast" else None
    return render_preview([shading_inputs(m) for m in materials], settings, image, DFG, ibl, textured=textured,
                          progress=progress)


def test_uv_of_known_normals():
    # n = (sin t sin p, cos t, sin t cos p), u = p / 2pi, v = t / pi: +z is (0, 0.5), +x (0.25, 0.5), +y the pole
    n = np.array([[0, 0, 1.0], [1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0], [-1.0, 0, 0]])
    assert sphere_uv(n) == pytest.approx(np.array([[0, 0.5], [0.25, 0.5], [0.5, 0.5], [0, 0], [0.75, 0.5]]))


def test_normal_map_follows_gltf_tangent_space():
    n = np.array([[0.0, 0.0, 1.0]])
    uv = sphere_uv(n)
    # +X of the map is the tangent (increasing u, here +x); +Y is towards the image's top, the north pole
    for encoded, expected in (((1.0, 0.5, 0.5), (1, 0, 0)), ((0.5, 1.0, 0.5), (0, 1, 0)), ((0.5, 0.5, 1.0), (0, 0, 1))):
        texture = np.full((4, 8, 3), encoded, np.float32)
        assert perturbed_normals(n, uv, SphereTextures(normal=texture))[0] == pytest.approx(expected, abs=1e-6)
    half = np.full((4, 8, 3), (0.75, 0.5, 0.5), np.float32)  # (0.5, 0, 0) before normalizing, with z = 0
    tilted = perturbed_normals(n, uv, SphereTextures(normal=half, normal_scale=1.0))[0]
    assert tilted == pytest.approx((1, 0, 0), abs=1e-6)


def test_the_maps_x_is_the_direction_of_increasing_u_all_round_the_sphere():
    """n = (sin t sin p, cos t, sin t cos p): the tangent dn/dp / |dn/dp| = (cos p, 0, -sin p), at
    every longitude (at p = 0 the sign of its z does not show)."""
    p = np.radians([0.0, 50.0, 130.0, 200.0, 290.0])
    t = np.radians([90.0, 60.0, 120.0, 80.0, 30.0])
    n = np.stack([np.sin(t) * np.sin(p), np.cos(t), np.sin(t) * np.cos(p)], axis=-1)
    texture = np.full((4, 8, 3), (1.0, 0.5, 0.5), np.float32)
    got = perturbed_normals(n, sphere_uv(n), SphereTextures(normal=texture))
    assert got == pytest.approx(np.stack([np.cos(p), np.zeros(5), -np.sin(p)], axis=-1), abs=1e-6)


@pytest.mark.parametrize("srgb", [False, True])
def test_texels_of_every_type_come_out_float32_in_unit_range(srgb):
    """8- and 16-bit codes over 255 and 65535, floats clamped to [0, 1]; the sRGB curve of
    IEC 61966-2-1 (c <= 0.04045: c / 12.92, else ((c + 0.055) / 1.055)^2.4) when asked."""
    def decode(c):
        c = np.asarray(c, np.float64)
        return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4) if srgb else c

    cases = [(np.array([0, 51, 255], np.uint8), decode([0.0, 0.2, 1.0])),
             (np.array([0, 32768, 65535], np.uint16), decode([0.0, 32768 / 65535, 1.0])),
             (np.array([-0.5, 0.25, 2.0], np.float64), decode([0.0, 0.25, 1.0])),
             (np.array([0.25], np.float16), decode([0.25]))]
    for texels, expected in cases:
        got = linear_texels(texels, srgb)
        assert got.dtype == np.float32 and np.allclose(got, expected, rtol=1e-6, atol=1e-7), texels.dtype


def test_bilinear_lookup_wraps_in_u_and_clamps_in_v():
    texture = np.arange(8, dtype=np.float32).reshape(2, 4, 1)  # rows [0 1 2 3], [4 5 6 7]
    uv = np.array([[0.0, 0.25], [1.0 / 8, 0.25], [0.5, 1.0], [0.5, 0.0]])
    # u = 0 lies halfway between the last and the first texel of the row (it wraps)
    assert sample(texture, uv)[:, 0] == pytest.approx([1.5, 0.0, 5.5, 1.5])


def test_bilinear_lookup_between_rows():
    texture = np.arange(3, dtype=np.float32).reshape(3, 1, 1)  # rows 0, 1, 2
    # v = 0.75 is y = 1.75: between rows 1 and 2
    assert sample(texture, np.array([[0.5, 0.75], [0.5, 0.5]]))[:, 0] == pytest.approx([1.75, 1.0])


def test_bilinear_lookup_between_uneven_rows_and_at_the_bottom():
    """Rows 0, 1, 5, 2 (not a line, so no extrapolation passes for interpolation): v = 0.6 is
    y = 1.9, 1 + 0.9 (5 - 1) = 4.6; v = 0.9 is past the last centre, the last row, 2."""
    texture = np.array([0.0, 1.0, 5.0, 2.0], np.float32).reshape(4, 1, 1)
    assert sample(texture, np.array([[0.5, 0.6], [0.5, 0.9], [0.5, 1.0]]))[:, 0] == pytest.approx([4.6, 2.0, 2.0])


def test_normals_a_rounding_past_the_poles_have_finite_uv():
    """A normalised vector's y can come out 1 + 2e-16: v is 0 (or 1 at the south pole), not NaN."""
    n = np.array([[0.0, 1.0 + 2e-16, 0.0], [0.0, -1.0 - 2e-16, 0.0]])
    assert sphere_uv(n)[:, 1] == pytest.approx([0.0, 1.0])


def test_an_rgba_base_texture_uses_its_rgb():
    material = Material.model_validate({"baseColor": {"linear": [0.5, 0.5, 0.5]}})
    rgba = np.full((2, 2, 4), (0.5, 1.0, 0.25, 0.1), np.float32)
    (group,) = texel_groups(material, SphereTextures(base=rgba), np.array([[0.25, 0.5]]))
    assert group.diffuse[0] == pytest.approx([0.25, 0.5, 0.125])


def test_float_texels_are_clamped_and_decoded_only_when_srgb():
    values = np.array([[[-0.5, 0.5, 2.0]]], np.float32)
    assert linear_texels(values, srgb=False)[0, 0] == pytest.approx([0.0, 0.5, 1.0])
    assert linear_texels(values, srgb=True)[0, 0] == pytest.approx([0.0, ((0.5 + 0.055) / 1.055) ** 2.4, 1.0])


def test_cloth_and_unlit_groups():
    uv = np.array([[0.5, 0.5]])
    base = SphereTextures(base=np.full((2, 2, 3), 0.25, np.float32))
    (cloth,) = texel_groups(Material.model_validate({"shadingModel": "cloth", "baseColor": {"linear": [1, 1, 1]}}),
                            base, uv)
    assert cloth.f0[0] == pytest.approx([0.5] * 3) and cloth.diffuse[0] == pytest.approx([0.25] * 3)  # sqrt(base)
    sheen = Material.model_validate({"shadingModel": "cloth", "baseColor": {"linear": [1, 1, 1]},
                                     "sheenColor": {"linear": [0.1, 0.2, 0.3]}})
    assert texel_groups(sheen, base, uv)[0].f0[0] == pytest.approx([0.1, 0.2, 0.3])
    (unlit,) = texel_groups(Material.model_validate({"shadingModel": "unlit"}), base, uv)
    assert unlit.f0[0] == pytest.approx([0, 0, 0]) and unlit.diffuse[0] == pytest.approx([0.25] * 3)


def test_srgb_decoding_of_eight_bit_texels():
    codes = np.array([[[0, 128, 255]]], np.uint8)
    expected = [0.0, ((128 / 255 + 0.055) / 1.055) ** 2.4, 1.0]  # IEC 61966-2-1
    assert linear_texels(codes, srgb=True)[0, 0] == pytest.approx(expected, abs=1e-6)
    assert linear_texels(codes, srgb=False)[0, 0] == pytest.approx([0, 128 / 255, 1], abs=1e-6)


@pytest.mark.parametrize("mode", ["fast", "reference"])
def test_a_uniform_texture_shades_as_its_constant(mode):
    """baseColor 0.5 x a texture of 0.6, metallic 1 x 0.25, roughness 32/63 x 1 is the constant
    material (0.3, 0.25, 32/63): the same pixels, the same samples."""
    step = 32 / (ROUGHNESS_STEPS - 1)
    textured = Material.model_validate({"baseColor": {"linear": [0.5, 0.5, 0.5]}, "metallic": 1.0, "roughness": step})
    constant = Material.model_validate({"baseColor": {"linear": [0.3, 0.3, 0.3]}, "metallic": 0.25, "roughness": step})
    mr = np.zeros((4, 4, 3), np.float32)
    mr[..., 1], mr[..., 2] = 1.0, 0.25
    textures = SphereTextures(base=np.full((4, 4, 3), 0.6, np.float32), metallic_roughness=mr)
    got = render([textured], {0: (textured, textures)}, mode).radiance
    want = render([constant], {}, mode).radiance
    if mode == "fast":
        assert np.allclose(got, want, rtol=1e-5, atol=1e-6)
    else:  # the groups' seeds differ from the constant sphere's: equal within the noise
        mask = np.any(want > 0, axis=-1)
        assert abs(got[mask].mean() - want[mask].mean()) < 0.02 * want[mask].mean()


@pytest.mark.parametrize("mode", ["fast", "reference"])
def test_an_unlit_sphere_shows_its_texture_where_the_uv_says(mode):
    """An unlit sphere emits its base color: the texture's left half (u < 0.5, 0.2) and right half
    (0.8), at the pixels whose uv (worked out from their normals) falls there."""
    white = procedural.uniform(32, 16)
    material = Material.model_validate({"shadingModel": "unlit", "baseColor": {"linear": [1, 1, 1]}})
    base = np.full((8, 16, 3), 0.2, np.float32)
    base[:, 8:] = 0.8
    image = render([material], {0: (material, SphereTextures(base=base))}, mode, image=white, cell=32).radiance
    hits = intersect_unit_sphere(*primary_rays(32, 32))
    u = sphere_uv(hits.normal)[:, 0]
    radiance = image[hits.mask][:, 1]
    texel = 1 / 16  # away from the seams, where the bilinear lookup blends the halves
    left = (u > texel) & (u < 0.5 - texel)
    right = (u > 0.5 + texel) & (u < 1 - texel)
    assert left.sum() > 50 and right.sum() > 50
    assert radiance[left] == pytest.approx(0.2, rel=1e-6) and radiance[right] == pytest.approx(0.8, rel=1e-6)


def test_roughness_groups_are_the_rounded_texel_roughness():
    material = Material.model_validate({"roughness": 1.0})
    mr = np.zeros((1, 4, 3), np.float32)
    mr[0, :, 1] = [0.0, 0.25, 0.5, 1.0]
    uv = np.array([[(i + 0.5) / 4, 0.5] for i in range(4)])
    groups = texel_groups(material, SphereTextures(metallic_roughness=mr), uv)
    got = [(float(g.material.roughness), list(g.rows)) for g in groups]
    expected = [(round(r * 63) / 63, [i]) for i, r in enumerate([0.0, 0.25, 0.5, 1.0])]
    assert [rows for _, rows in got] == [rows for _, rows in expected]
    assert [r for r, _ in got] == pytest.approx([r for r, _ in expected])


def _uniform_dielectric():
    """baseColor 0.5 x a texture of 0.6, roughness 40/63: the constant dielectric (0.3, 40/63)."""
    step = 40 / (ROUGHNESS_STEPS - 1)
    textured = Material.model_validate({"baseColor": {"linear": [0.5, 0.5, 0.5]}, "roughness": step})
    constant = Material.model_validate({"baseColor": {"linear": [0.3, 0.3, 0.3]}, "roughness": step})
    mr = np.zeros((4, 4, 3), np.float32)
    mr[..., 1] = 1.0
    return textured, constant, SphereTextures(base=np.full((4, 4, 3), 0.6, np.float32), metallic_roughness=mr)


def test_textured_spheres_follow_the_diffuse_model_and_energy_compensation():
    """Burley diffuse without energy compensation, under a sun (whose direct light takes the diffuse
    model) and the studio: the uniform texture still shades as its constant."""
    from pbrtool.render.sun import Sun

    textured, constant, textures = _uniform_dielectric()
    sun = Sun(np.array([0.48, 0.6, 0.64]), 2.0, np.array([1.0, 1.0, 1.0]))
    options = {"diffuse_model": "burley", "energy_compensation": False, "sun": sun}
    got = render([textured], {0: (textured, textures)}, **options).radiance
    want = render([constant], {}, **options).radiance
    assert np.allclose(got, want, rtol=1e-5, atol=1e-6)
    for option in ("diffuse_model", "energy_compensation"):  # each option changes the picture
        other = {**options, option: {"diffuse_model": "lambert", "energy_compensation": True}[option]}
        assert not np.allclose(want, render([constant], {}, **other).radiance, rtol=1e-4)


def test_textured_spheres_in_reference_mode_report_their_noise_the_same_every_time():
    textured, _, textures = _uniform_dielectric()
    calls = []
    first = render([textured], {0: (textured, textures)}, "reference", spp=4, progress=calls.append)
    again = render([textured], {0: (textured, textures)}, "reference", spp=4)
    error = first.standard_error[first.sphere_mask]
    assert np.isfinite(error).all() and (error > 0).mean() > 0.9
    assert first.radiance.tobytes() == again.radiance.tobytes()
    assert first.standard_error.tobytes() == again.standard_error.tobytes()
    plain = []
    render([textured], {}, "reference", spp=4, progress=plain.append)
    assert sum(calls) == pytest.approx(sum(plain))  # the same total of work reported
    assert render([textured], {0: (textured, textures)}).standard_error is None  # fast mode has none


def test_a_flat_normal_map_leaves_the_sphere_as_it_is():
    """Every texel (0.5, 0.5, 1) encodes the unperturbed normal (0, 0, 1) in tangent space."""
    textured, constant, textures = _uniform_dielectric()
    flat = SphereTextures(base=textures.base, metallic_roughness=textures.metallic_roughness,
                          normal=np.full((4, 8, 3), (0.5, 0.5, 1.0), np.float32))
    got = render([textured], {0: (textured, flat)}).radiance
    assert np.allclose(got, render([constant], {}).radiance, rtol=1e-5, atol=1e-6)


def test_normal_maps_scale_their_xy_ignore_alpha_and_keep_n_where_they_are_flat():
    """glTF normalTexture: n' = normalize((x s, y s, z)) in the tangent frame (scale s); a texel
    (0.5, 0.5, 0.5) encodes the zero vector, which leaves n as it is; an RGBA map's alpha is unused."""
    n = np.array([[0.0, 0.0, 1.0]])
    uv = sphere_uv(n)
    texture = np.full((4, 8, 4), (1.0, 0.5, 0.5 + 0.5 / np.sqrt(2), 0.2), np.float32)  # (1, 0, 0.707) and alpha
    got = perturbed_normals(n, uv, SphereTextures(normal=texture, normal_scale=0.5))[0]
    expected = np.array([0.5, 0.0, 1 / np.sqrt(2)])
    assert got == pytest.approx(expected / np.linalg.norm(expected), abs=1e-6)
    flat = np.full((4, 8, 3), 0.5, np.float32)
    assert np.array_equal(perturbed_normals(n, uv, SphereTextures(normal=flat)), n)


def test_the_roughness_groups_are_the_textures_quantised_roughness():
    """Roughness = G x the material's roughness (glTF metallicRoughnessTexture), on a grid of
    ROUGHNESS_STEPS values over [0, 1]; without a texture, the material's own roughness."""
    material = Material.model_validate({"roughness": 0.8})
    assert SphereTextures().roughness_values(material) == [0.8]
    texture = np.zeros((2, 3, 3), np.float32)
    texture[..., 1] = [[0.0, 0.5, 1.0], [1.0, 0.5, 0.5]]
    texture[..., 2] = 0.9  # blue is metallic, not roughness
    grid = ROUGHNESS_STEPS - 1
    expected = [round(r * grid) / grid for r in (0.0, 0.4, 0.8)]
    assert SphereTextures(metallic_roughness=texture).roughness_values(material) == pytest.approx(expected)
    rough = Material.model_validate({"roughness": 1.0})
    assert SphereTextures(metallic_roughness=np.ones((1, 1, 3), np.float32)).roughness_values(rough) == [1.0]
