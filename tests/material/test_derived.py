import math

import pytest

from pbrtool.material.derived import environment_lobes, f0_to_ior, ior_to_f0, reflectance_to_f0, shading_inputs
from pbrtool.material.loading import load_material


def srgb_eotf(v):
    """IEC 61966-2-1, written out here as the independent reference."""
    return v / 12.92 if v <= 0.04045 else ((v + 0.055) / 1.055) ** 2.4


def inputs(text, **kw):
    return shading_inputs(load_material(text).material, **kw)


def test_reflectance_half_is_four_percent_and_ior_one_point_five():
    assert reflectance_to_f0(0.5) == pytest.approx(0.04)
    assert ior_to_f0(1.5) == pytest.approx(0.04)
    assert f0_to_ior(0.04) == pytest.approx(1.5)
    assert reflectance_to_f0(1.0) == pytest.approx(0.16)
    assert f0_to_ior(0.16) == pytest.approx(2.3333333)  # DESIGN.md: reflectance 1 = IOR 2.333
    assert f0_to_ior(1.0) == math.inf


def test_dielectric_inputs():
    s = inputs('{"baseColor": [0.5, 0.25, 1.0], "roughness": 0.5, "reflectance": 0.35}')
    assert s.diffuse_color == pytest.approx([srgb_eotf(0.5), srgb_eotf(0.25), 1.0])
    assert s.f0 == pytest.approx([0.16 * 0.35**2] * 3)
    assert s.alpha == pytest.approx(0.25)


def test_metal_f0_is_linear_base_color_and_no_diffuse():
    s = inputs('{"baseColor": "#ffd891", "metallic": 1}')
    assert s.f0 == pytest.approx([1.0, srgb_eotf(0xD8 / 255), srgb_eotf(0x91 / 255)])
    assert s.diffuse_color == (0.0, 0.0, 0.0)


def test_ior_wins_over_reflectance_and_goes_above_reflectance_one():
    s = inputs('{"ior": 2.42, "baseColor": [0.5, 0.5, 0.5]}')
    assert s.dielectric_f0 == pytest.approx((1.42 / 3.42) ** 2)
    assert s.dielectric_f0 > reflectance_to_f0(1.0)


def test_roughness_is_clamped_for_shading():
    s = inputs('{"roughness": 0}')
    assert s.perceptual_roughness == 0.045 and s.alpha == pytest.approx(0.045**2)
    assert inputs('{"roughness": 0}', roughness_clamp=0.089).perceptual_roughness == 0.089


def test_linear_colors_pass_through():
    s = inputs('{"baseColor": {"linear": [0.2, 0.3, 0.4]}}')
    assert s.diffuse_color == (0.2, 0.3, 0.4)


@pytest.mark.parametrize("text", [
    '{"roughness": 0.01, "clearCoat": 0.5, "clearCoatRoughness": 0.3}',
    '{"roughness": 0.6, "sheenColor": "#202020", "sheenRoughness": 0.02}',
    '{"roughness": 0.6, "sheenColor": [0, 0, 0]}',
    '{"shadingModel": "cloth", "roughness": 0.8, "sheenColor": [0.5, 0.5, 0.5]}',
    '{"shadingModel": "unlit"}',
])
def test_environment_lobes_are_the_shading_inputs_lobes(text):
    material = load_material(text).material
    s = shading_inputs(material)
    expected = [] if s.shading_model == "unlit" else [("specular", s.perceptual_roughness)]
    if s.clear_coat > 0:
        expected.append(("clear coat", s.clear_coat_perceptual_roughness))
    if s.shading_model == "lit" and max(s.sheen_color) > 0:
        expected.append(("sheen", s.sheen_perceptual_roughness))
    assert environment_lobes(material) == expected
