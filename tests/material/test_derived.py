import math

import pytest

from pbrtool.material.derived import (
    environment_lobes,
    f0_to_ior,
    f0_to_reflectance,
    ior_to_f0,
    reflectance_to_f0,
    shading_inputs,
    uses_cloth_dfg,
)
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


@pytest.mark.parametrize("text, expected", [
    ('{"roughness": 0.01, "clearCoat": 0.5, "clearCoatRoughness": 0.3}', [("specular", 0.045), ("clear coat", 0.3)]),
    ('{"roughness": 0.6, "clearCoat": 1, "clearCoatRoughness": 0}', [("specular", 0.6), ("clear coat", 0.045)]),
    ('{"roughness": 0.6, "sheenColor": "#202020", "sheenRoughness": 0.02}', [("specular", 0.6), ("sheen", 0.045)]),
    ('{"roughness": 0.6, "sheenColor": "#202020", "sheenRoughness": 0.7}', [("specular", 0.6), ("sheen", 0.7)]),
    ('{"roughness": 0.6, "sheenColor": [0, 0, 0]}', [("specular", 0.6)]),
    ('{"shadingModel": "cloth", "roughness": 0.8, "sheenColor": [0.5, 0.5, 0.5]}', [("specular", 0.8)]),
    ('{"shadingModel": "unlit", "clearCoat": 1}', []),
])
def test_environment_lobes(text, expected):
    """Which lobes read the prefiltered environment, at which (clamped) roughness: written out by hand."""
    assert environment_lobes(load_material(text).material) == expected


@pytest.mark.parametrize("text, cloth", [
    ('{"shadingModel": "cloth"}', True),
    ('{"sheenColor": [0.1, 0, 0]}', True),
    ('{"sheenColor": [0, 0, 0]}', False),
    ('{"shadingModel": "unlit", "sheenColor": [0.1, 0.1, 0.1]}', False),
    ('{}', False),
])
def test_uses_cloth_dfg(text, cloth):
    assert uses_cloth_dfg(load_material(text).material) is cloth


def test_half_metallic_mixes_diffuse_and_f0_linearly():
    """Filament.md "Parameterization": diffuse = (1 - m) base, f0 = 0.16 r^2 (1 - m) + base m."""
    s = inputs('{"baseColor": {"linear": [0.8, 0.4, 0.2]}, "metallic": 0.25, "reflectance": 0.5}')
    assert s.diffuse_color == pytest.approx([0.6, 0.3, 0.15])
    assert s.f0 == pytest.approx([0.04 * 0.75 + 0.2, 0.04 * 0.75 + 0.1, 0.04 * 0.75 + 0.05])
    assert s.f90 == 1.0 and s.dielectric_f0 == pytest.approx(0.04) and s.ior == pytest.approx(1.5)


def test_cloth_specular_is_the_sheen_color_or_the_square_root_of_the_base():
    """Filament.md "Cloth model": no metallic, f0 = sheen color, by default sqrt(base color)."""
    plain = inputs('{"shadingModel": "cloth", "baseColor": {"linear": [0.25, 0.64, 0.09]}, "metallic": 1}')
    assert plain.diffuse_color == pytest.approx([0.25, 0.64, 0.09]) and plain.f0 == pytest.approx([0.5, 0.8, 0.3])
    tinted = inputs('{"shadingModel": "cloth", "baseColor": {"linear": [0.25, 0.64, 0.09]}, '
                    '"sheenColor": {"linear": [0.1, 0.2, 0.3]}}')
    assert tinted.f0 == pytest.approx([0.1, 0.2, 0.3]) and tinted.sheen_color == pytest.approx([0.1, 0.2, 0.3])


def test_every_lobe_gets_its_clamped_roughness_and_alpha():
    s = inputs('{"roughness": 0.3, "clearCoat": 0.7, "clearCoatRoughness": 0.01, "sheenColor": {"linear": [0.5, 0, 0]},'
               ' "sheenRoughness": 0.6, "anisotropy": -0.4, "anisotropyDirection": [0, 1, 0],'
               ' "emissive": [10, 20, 30], "ambientOcclusion": 0.8}')
    assert (s.perceptual_roughness, s.alpha) == pytest.approx((0.3, 0.09))
    coat = (s.clear_coat, s.clear_coat_perceptual_roughness, s.clear_coat_alpha)
    assert coat == pytest.approx((0.7, 0.045, 0.045**2))
    assert (s.sheen_perceptual_roughness, s.sheen_alpha) == pytest.approx((0.6, 0.36))
    assert s.sheen_color == pytest.approx([0.5, 0, 0])
    assert s.anisotropy == -0.4 and s.anisotropy_direction == (0, 1, 0)
    assert s.emissive == (10, 20, 30) and s.ambient_occlusion == 0.8 and s.shading_model == "lit"
    assert s.base_color == pytest.approx([srgb_eotf(1.0)] * 3)
    assert s.to_dict()["clear_coat_alpha"] == pytest.approx(0.045**2) and len(s.to_dict()) == 19


def test_no_sheen_is_black_sheen():
    assert inputs('{}').sheen_color == (0.0, 0.0, 0.0)


def test_reflectance_round_trip():
    for r in (0.0, 0.35, 0.5, 1.0):
        assert f0_to_reflectance(0.16 * r * r) == pytest.approx(r)
