"""Texel statistics against a direct count: every texel decoded, multiplied and re-encoded with the
IEC 61966-2-1 formulas written out here, then compared with the rules' thresholds one by one."""

import numpy as np
import pytest

from pbrtool.lint.texels import HEAT_BLUE, HEAT_RED, HEAT_YELLOW, TexelInputs, heatmaps, texel_counts, worst_region


def eotf(v):
    v = np.asarray(v, np.float64)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def oetf(v):
    v = np.asarray(v, np.float64)
    return np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.power(np.maximum(v, 0.0031308), 1 / 2.4) - 0.055)


def direct_masks(base, mr, factor=(1, 1, 1), metallic_factor=1.0, roughness_factor=1.0, covered=None,
                 low=50, high=240, clamp=0.045):
    """The rules applied texel by texel (base and mr in the same grid, 8-bit)."""
    if base is not None:
        linear = np.clip(eotf(base[..., :3] / 255.0) * np.asarray(factor), 0, 1)
    else:
        linear = np.broadcast_to(np.clip(np.asarray(factor, float), 0, 1), mr.shape[:2] + (3,))
    encoded = oetf(linear)
    srgb8 = np.rint(encoded * 255)
    shape = linear.shape[:2]
    covered = np.ones(shape, bool) if covered is None else covered
    metallic = mr[..., 2] / 255.0 * metallic_factor if mr is not None else np.full(shape, metallic_factor)
    roughness = mr[..., 1] / 255.0 * roughness_factor if mr is not None else np.full(shape, roughness_factor)
    metal = metallic >= 0.5
    luma = 255 * (0.2126 * encoded[..., 0] + 0.7152 * encoded[..., 1] + 0.0722 * encoded[..., 2])
    out = {
        "dark": covered & ~metal & (srgb8.min(-1) < low),
        "bright": covered & ~metal & (srgb8.max(-1) > high),
        "metal-dark": covered & metal & (luma < 170),
    }
    if mr is not None:
        out["transition"] = covered & (metallic > 0.1) & (metallic < 0.9)
        out["smooth"] = covered & (roughness < clamp)
    return out


def random_textures(seed=0, shape=(96, 128)):
    rng = np.random.default_rng(seed)
    base = rng.integers(0, 256, shape + (4,), dtype=np.uint8)
    mr = rng.integers(0, 256, shape + (3,), dtype=np.uint8)
    mr[: shape[0] // 2, :, 2] = rng.choice([0, 255], size=(shape[0] // 2, shape[1]))  # half pure
    return base, mr


@pytest.mark.parametrize("factor, metallic_factor, roughness_factor", [
    ((1, 1, 1), 1.0, 1.0), ((0.5, 0.8, 0.3), 1.0, 1.0), ((1, 1, 1), 0.7, 0.05), ((0.9, 0.2, 1.0), 0.4, 0.5)])
def test_counts_match_a_direct_count(factor, metallic_factor, roughness_factor):
    base, mr = random_textures()
    counts = texel_counts(TexelInputs(base, mr, base_factor=factor, metallic_factor=metallic_factor,
                                      roughness_factor=roughness_factor, alpha_mode="OPAQUE"))
    expected = direct_masks(base, mr, factor, metallic_factor, roughness_factor)
    assert counts.covered == base.shape[0] * base.shape[1]
    for name, mask in expected.items():
        assert np.array_equal(counts.masks[name], mask), name
    assert sum(mask.any() for mask in expected.values()) >= 3  # most rules are exercised in each case


def test_known_shares_on_a_painted_texture():
    """64 x 64: a 16-column stripe of charcoal (20 sRGB), a 8 x 64 band of snow-white (250), the rest grey."""
    base = np.full((64, 64, 3), 128, np.uint8)
    base[:, :16] = 20
    base[40:48, 16:] = 250
    mr = np.zeros((64, 64, 3), np.uint8)
    mr[..., 1] = 200
    mr[:4, :, 1] = 5  # roughness 0.02: under the clamp
    counts = texel_counts(TexelInputs(base, mr))
    assert counts.share("dark") == pytest.approx(16 / 64)
    assert counts.share("bright") == pytest.approx(8 * 48 / 64 ** 2)
    assert counts.share("smooth") == pytest.approx(4 / 64)
    assert counts.count("transition") == counts.count("metal-dark") == 0
    assert worst_region(counts.masks["dark"])[:4] == (0, 0, 15, 63)
    assert worst_region(counts.masks["bright"])[:4] == (16, 40, 63, 47)


@pytest.mark.parametrize("mode, cutoff, expected", [("OPAQUE", 0.5, 4096), ("MASK", 0.5, 3072), ("MASK", 0.6, 2048),
                                                    ("MASK", 0.8, 1024),
                                                    ("BLEND", 0.5, 3072)])
def test_only_covered_texels_count(mode, cutoff, expected):
    base = np.full((64, 64, 4), 20, np.uint8)  # all too dark
    base[..., 3] = np.repeat([0, 128, 192, 255], 16)[None, :]  # alpha 0, 0.502, 0.753, 1 by column quarter
    counts = texel_counts(TexelInputs(base, None, metallic_factor=0.0, alpha_mode=mode, alpha_cutoff=cutoff))
    assert counts.covered == expected and counts.count("dark") == expected


def test_a_smaller_metallic_texture_is_read_at_the_nearest_texel():
    base = np.full((64, 64, 3), 100, np.uint8)
    mr = np.zeros((2, 2, 3), np.uint8)
    mr[0, 1, 2] = 255  # the top right quarter is metal
    counts = texel_counts(TexelInputs(base, mr))
    expected = np.zeros((64, 64), bool)
    expected[:32, 32:] = True  # luma 100 < 170: dark metal
    assert np.array_equal(counts.masks["metal-dark"], expected)
    assert counts.count("dark") == 0


def test_sixteen_bit_and_float_textures_agree_with_eight_bit():
    base, mr = random_textures(seed=1)
    eight = texel_counts(TexelInputs(base, mr, base_factor=(0.7, 0.9, 1.0), alpha_mode="OPAQUE"))
    wide = texel_counts(TexelInputs(base.astype(np.uint16) * 257, mr.astype(np.uint16) * 257,
                                    base_factor=(0.7, 0.9, 1.0), alpha_mode="OPAQUE"))
    real = texel_counts(TexelInputs(base / np.float32(255), mr / np.float32(255), base_factor=(0.7, 0.9, 1.0),
                                    alpha_mode="OPAQUE"))
    for name in eight.masks:
        assert np.array_equal(eight.masks[name], wide.masks[name]), name
        assert np.array_equal(eight.masks[name], real.masks[name]), name


def test_constant_base_color_with_a_metallic_texture():
    mr = np.zeros((8, 8, 3), np.uint8)
    mr[:, 4:, 2] = 255
    counts = texel_counts(TexelInputs(None, mr, base_factor=(0.3, 0.3, 0.3)))  # linear 0.3: 149 sRGB
    expected = direct_masks(None, mr, (0.3, 0.3, 0.3))
    assert np.array_equal(counts.masks["metal-dark"], expected["metal-dark"]) and counts.count("metal-dark") == 32


def test_heatmap_colors_at_known_texels():
    base = np.full((16, 16, 3), 128, np.uint8)
    base[0, 0] = 10  # too dark
    base[0, 1] = 250  # too bright
    mr = np.zeros((16, 16, 3), np.uint8)
    mr[..., 1] = 200
    mr[5, 5, 2] = 128  # transition, metal: luma 128 is a dark metal too
    mr[6, 6, 1] = 2  # too smooth
    inputs = TexelInputs(base, mr)
    maps = heatmaps(inputs, texel_counts(inputs))
    base_map, mr_map = maps["baseColorTexture"], maps["metallicRoughnessTexture"]
    assert tuple(base_map[0, 0]) == HEAT_RED and tuple(base_map[0, 1]) == HEAT_BLUE
    assert tuple(base_map[5, 5]) == HEAT_RED  # the dark metal
    grey = int(128 / 255 * 127)
    assert tuple(base_map[3, 3]) == (grey, grey, grey)  # an honest texel: the texture, grey, dimmed
    assert tuple(mr_map[5, 5]) == HEAT_YELLOW and tuple(mr_map[6, 6]) == HEAT_RED
    assert tuple(mr_map[3, 3]) == (0, 0, 0)  # metallic 0: black


def test_a_non_square_metallic_texture_is_read_at_the_nearest_texel():
    base = np.full((8, 16, 3), 100, np.uint8)
    mr = np.zeros((2, 4, 3), np.uint8)
    mr[..., 1] = 200  # rough
    mr[1, 3, 2] = 255  # bottom right eighth: metal
    counts = texel_counts(TexelInputs(base, mr))
    expected = np.zeros((8, 16), bool)
    expected[4:, 12:] = True
    assert np.array_equal(counts.masks["metal-dark"], expected)
    maps = heatmaps(TexelInputs(base, mr), counts)
    assert maps["metallicRoughnessTexture"].shape == (8, 16, 3)  # drawn in the base texture's grid
    assert tuple(maps["metallicRoughnessTexture"][7, 15]) == (127, 127, 127)  # metallic 1, dimmed
    assert tuple(maps["metallicRoughnessTexture"][0, 0]) == (0, 0, 0)


def test_float_textures_at_the_thresholds():
    base = np.full((1, 3, 3), 0.5, np.float32)
    base[0, 2] = -0.25  # an EXR may hold negatives: read as 0
    mr = np.zeros((1, 3, 3), np.float32)
    mr[0, 0, 2] = 0.5  # metallic exactly 0.5 is a metal
    counts = texel_counts(TexelInputs(base, mr))
    assert counts.masks["metal-dark"].tolist() == [[True, False, False]]  # luma 128 < 170
    assert counts.masks["dark"].tolist() == [[False, False, True]]


def test_the_backdrop_of_an_rgba_texture_ignores_its_alpha():
    base = np.zeros((2, 2, 4), np.uint8)
    base[..., :3] = 200
    base[..., 3] = 0
    inputs = TexelInputs(base, None, alpha_mode="OPAQUE")
    grey = int(200 / 255 * 127)
    assert tuple(heatmaps(inputs, texel_counts(inputs))["baseColorTexture"][0, 0]) == (grey, grey, grey)


def test_alpha_factor_scales_the_texture_alpha():
    base = np.full((2, 2, 4), 20, np.uint8)
    base[..., 3] = 255
    counts = texel_counts(TexelInputs(base, None, alpha_factor=0.5, alpha_mode="MASK", alpha_cutoff=0.6,
                                      metallic_factor=0.0))
    assert counts.covered == 0  # 1 x 0.5 < 0.6
    counts = texel_counts(TexelInputs(base, None, alpha_factor=0.7, alpha_mode="MASK", alpha_cutoff=0.6,
                                      metallic_factor=0.0))
    assert counts.covered == 4


def test_float_metallic_at_the_transition_edges():
    base = np.full((1, 4, 3), 0.9, np.float32)
    mr = np.zeros((1, 4, 3), np.float32)
    mr[0, :, 1] = 1.0
    mr[0, :, 2] = [0.1, 0.1001, 0.8999, 0.9]
    counts = texel_counts(TexelInputs(base, mr))
    assert counts.masks["transition"].tolist() == [[False, True, True, False]]
