"""Texel statistics: which texels of a textured material break Filament's rules, how many, where.

Per texel, in the texture's own grid (the base color texture's where there is one; the
metallic-roughness texture is read at the nearest texel of the same uv):

    baseColor = baseColorFactor x decode_sRGB(baseColorTexture)   (IEC 61966-2-1, via colour-science)
    metallic  = metallicFactor x MR.b,  roughness = roughnessFactor x MR.g  (linear, glTF's layout)

and the rules are those the constant-material rules apply (Filament.md "Crafting physically
based materials"), counted over the texels the alpha covers (OPAQUE: all; MASK: alpha >= the
cutoff; BLEND and pbrtool files: alpha > 0), each texel weighing the same:

    dark        a dielectric (metallic < 0.5) channel below 50 sRGB (30 tolerant)
    bright      a dielectric channel above 240 sRGB
    metal-dark  a metal (metallic >= 0.5) whose luma of the encoded color is below 170 sRGB
    transition  metallic neither within 0.1 of 0 nor of 1
    smooth      roughness below the renderer's clamp (0.045 desktop, 0.089 mobile)

8- and 16-bit texels go through tables over their codes (one decode and encode per code, not
per texel), in bands of rows, so a 4K texture takes a few hundred milliseconds and no float copy
of it exists whole.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from pbrtool.lint.rules import DIELECTRIC_RANGE, METAL_MIN_LUMA
from pbrtool.lint.texel_rules import METALLIC_NEAR
from pbrtool.material.color import linear_to_srgb, srgb_to_linear

__all__ = ["TexelInputs", "TexelCounts", "texel_counts", "worst_region", "heatmaps", "MASKS"]

MASKS = ("dark", "bright", "metal-dark", "transition", "smooth")
BAND_ROWS = 256
TILES = 8  # the worst region is searched in an 8 x 8 grid of tiles
_ENCODE_STEPS = 4096


@dataclass
class TexelInputs:
    base: NDArray | None  # [H, W, C >= 3] sRGB-encoded texels (uint8, uint16 or float in [0, 1])
    metallic_roughness: NDArray | None  # [H, W, C >= 3] linear (G roughness, B metallic)
    base_factor: tuple[float, float, float] = (1.0, 1.0, 1.0)  # linear
    alpha_factor: float = 1.0
    metallic_factor: float = 1.0
    roughness_factor: float = 1.0
    alpha_mode: str = "BLEND"  # OPAQUE | MASK | BLEND
    alpha_cutoff: float = 0.5
    shading_model: str = "lit"


@dataclass
class TexelCounts:
    shape: tuple[int, int]  # the grid the masks are in (H, W)
    covered: int
    masks: dict[str, NDArray] = field(default_factory=dict)  # name -> bool [H, W]

    def count(self, name: str) -> int:
        return int(self.masks[name].sum()) if name in self.masks else 0

    def share(self, name: str) -> float:
        return self.count(name) / self.covered if self.covered else 0.0

    def region(self, name: str) -> tuple[int, int, int, int, int]:
        return worst_region(self.masks[name])


def _unit(values: NDArray) -> NDArray:
    """Texels as float32 in [0, 1] by their type's range."""
    if values.dtype == np.uint8:
        return values.astype(np.float32) / 255.0
    if values.dtype == np.uint16:
        return values.astype(np.float32) / 65535.0
    return np.clip(values.astype(np.float32), 0.0, 1.0)


def _codes(dtype) -> NDArray | None:
    """Every code of an 8- or 16-bit channel as a value in [0, 1] (None for float texels)."""
    if dtype == np.uint8:
        return np.arange(256) / 255.0
    if dtype == np.uint16:
        return np.arange(65536) / 65535.0
    return None


def _nearest(rows: NDArray, height: int, width: int, source: NDArray) -> NDArray:
    """`source` read at the nearest texel to the uv of each texel in rows of a height x width grid."""
    r = np.minimum(((rows + 0.5) * source.shape[0] / height).astype(np.int64), source.shape[0] - 1)
    c = np.minimum(((np.arange(width) + 0.5) * source.shape[1] / width).astype(np.int64), source.shape[1] - 1)
    return source[r][:, c]


def _encoded(values: NDArray, factor: float) -> NDArray:
    """sRGB-encoded values of factor x decode(values) (values sRGB-encoded in [0, 1]), clamped."""
    if factor == 1.0:
        return np.asarray(values, np.float64)
    return np.asarray(linear_to_srgb(np.clip(factor * srgb_to_linear(values), 0.0, 1.0)), np.float64)


class _BaseTables:
    """Per channel, over a texel's codes: its 0-255 sRGB value and its share of the luma (Rec.709
    weights on encoded values, as the constant rule), of factor x the decoded texel. Both grow
    with the code, so "a channel below 50 sRGB" is "a code below some code": the masks compare
    codes. Float texels go through the same functions value by value."""

    WEIGHTS = (0.2126, 0.7152, 0.0722)

    def __init__(self, dtype, factor, low: int, high: int):
        self.factor = [float(f) for f in factor]
        self.low, self.high = low, high
        codes = _codes(dtype)
        self.tables = codes is not None
        if self.tables:
            encoded = [_encoded(codes, f) for f in self.factor]
            srgb8 = [np.rint(255.0 * e) for e in encoded]
            # dark: code < first code reaching `low`; bright: code > last code not above `high`
            self.dark_below = [int(np.searchsorted(v, low, side="left")) for v in srgb8]
            self.bright_above = [int(np.searchsorted(v, high, side="right")) - 1 for v in srgb8]
            self.luma_tables = [(255.0 * w * e).astype(np.float32) for w, e in zip(self.WEIGHTS, encoded, strict=True)]

    def dark_bright(self, band: NDArray) -> tuple[NDArray, NDArray]:
        """[h, W] bool: some channel darker than `low`, some channel brighter than `high`."""
        if self.tables:
            channels = [band[..., c] for c in range(3)]
            dark = (channels[0] < self.dark_below[0]) | (channels[1] < self.dark_below[1]) | (
                channels[2] < self.dark_below[2])
            bright = (channels[0] > self.bright_above[0]) | (channels[1] > self.bright_above[1]) | (
                channels[2] > self.bright_above[2])
            return dark, bright
        srgb8 = np.stack([np.rint(255.0 * _encoded(_unit(band[..., c]), self.factor[c])) for c in range(3)], -1)
        return srgb8.min(-1) < self.low, srgb8.max(-1) > self.high

    def luma(self, band: NDArray) -> NDArray:
        """[h, W] float32 luma (0-255) of the encoded color."""
        if self.tables:
            return sum(np.take(self.luma_tables[c], band[..., c]) for c in range(3))
        encoded = [_encoded(_unit(band[..., c]), self.factor[c]) for c in range(3)]
        return sum(255.0 * w * e for w, e in zip(self.WEIGHTS, encoded, strict=True)).astype(np.float32)


def _covered(inputs: TexelInputs, band: NDArray | None, shape) -> NDArray:
    if inputs.alpha_mode == "OPAQUE":
        return np.ones(shape, bool)
    if band is None or band.shape[-1] < 4:
        alpha = np.full(shape, inputs.alpha_factor, np.float32)
    else:
        alpha = _unit(band[..., 3]) * inputs.alpha_factor
    if inputs.alpha_mode == "MASK":
        return alpha >= inputs.alpha_cutoff
    return alpha > 0.0


def _metallic_roughness(inputs: TexelInputs, part, rows, height, width, clamp: float) -> dict[str, NDArray]:
    """Per texel of the band: metal (metallic >= 0.5), transition and smooth, as bool [h, W]."""
    mr = inputs.metallic_roughness
    mr = mr[part] if mr.shape[:2] == (height, width) else _nearest(rows, height, width, mr)
    codes = _codes(mr.dtype)
    if codes is None:
        metallic = _unit(mr[..., 2]) * inputs.metallic_factor
        roughness = _unit(mr[..., 1]) * inputs.roughness_factor
        return {"metal": metallic >= 0.5, "transition": (metallic > METALLIC_NEAR) & (metallic < 1 - METALLIC_NEAR),
                "smooth": roughness < clamp}
    # factor x code / max grows with the code: each flag is a range of codes
    metallic, roughness = codes * inputs.metallic_factor, codes * inputs.roughness_factor
    first_metal = int(np.searchsorted(metallic, 0.5, side="left"))
    first_transition = int(np.searchsorted(metallic, METALLIC_NEAR, side="right"))
    end_transition = int(np.searchsorted(metallic, 1.0 - METALLIC_NEAR, side="left"))
    end_smooth = int(np.searchsorted(roughness, clamp, side="left"))
    b, g = mr[..., 2], mr[..., 1]
    return {"metal": b >= first_metal, "transition": (b >= first_transition) & (b < end_transition),
            "smooth": g < end_smooth}


def texel_counts(inputs: TexelInputs, profile: str = "strict", clamp: float = 0.045) -> TexelCounts:
    """Masks of the texels breaking each rule, over the base texture's grid (else the MR one's)."""
    grid = inputs.base if inputs.base is not None else inputs.metallic_roughness
    height, width = grid.shape[:2]
    masks = {name: np.zeros((height, width), bool) for name in MASKS}
    low, high = DIELECTRIC_RANGE[profile]
    constant = np.ones((1, 1, 3), np.float32)
    tables = _BaseTables(inputs.base.dtype if inputs.base is not None else constant.dtype,
                         inputs.base_factor, low, high)
    covered_total = 0
    lit = inputs.shading_model == "lit"
    for start in range(0, height, BAND_ROWS):
        rows = np.arange(start, min(start + BAND_ROWS, height))
        part = slice(int(rows[0]), int(rows[-1]) + 1)
        base_band = inputs.base[part] if inputs.base is not None else None
        covered = _covered(inputs, base_band, (len(rows), width))
        covered_total += int(np.count_nonzero(covered))
        if inputs.metallic_roughness is not None:
            flags = _metallic_roughness(inputs, part, rows, height, width, clamp)
            if lit:
                masks["transition"][part] = covered & flags["transition"]
            if inputs.shading_model != "unlit":
                masks["smooth"][part] = covered & flags["smooth"]
            metal = flags["metal"] if lit else np.zeros_like(covered)
        else:
            metal = np.full_like(covered, lit and inputs.metallic_factor >= 0.5)
        if inputs.shading_model == "unlit":
            continue
        texels = base_band if base_band is not None else constant
        dark, bright = tables.dark_bright(texels)
        dielectric = covered & ~metal
        masks["dark"][part] = dielectric & dark
        masks["bright"][part] = dielectric & bright
        metals = covered & metal
        if metals.any():
            masks["metal-dark"][part] = metals & (tables.luma(texels) < METAL_MIN_LUMA)
    return TexelCounts((height, width), covered_total, masks)


def worst_region(mask: NDArray) -> tuple[int, int, int, int, int]:
    """(x0, y0, x1, y1, count): the worst region of the flagged texels. The texture is cut into an
    8 x 8 grid of tiles; from the tile holding the most flagged texels, the region grows over
    edge-sharing tiles holding at least half as many; it is the bounding box (inclusive) of the
    flagged texels in those tiles, and `count` how many they hold."""
    height, width = mask.shape
    tile_h, tile_w = -(-height // TILES), -(-width // TILES)
    tiles = {(ty, tx): (slice(ty * tile_h, (ty + 1) * tile_h), slice(tx * tile_w, (tx + 1) * tile_w))
             for ty in range(-(-height // tile_h)) for tx in range(-(-width // tile_w))}
    per_tile = {key: int(np.count_nonzero(mask[rows, cols])) for key, (rows, cols) in tiles.items()}
    start = max(per_tile, key=lambda key: (per_tile[key], -key[0], -key[1]))
    if per_tile[start] == 0:
        return (0, 0, 0, 0, 0)
    region, frontier = {start}, [start]
    while frontier:
        ty, tx = frontier.pop()
        for near in ((ty - 1, tx), (ty + 1, tx), (ty, tx - 1), (ty, tx + 1)):
            if near in per_tile and near not in region and 2 * per_tile[near] >= per_tile[start]:
                region.add(near)
                frontier.append(near)
    x0 = y0 = 1 << 62
    x1 = y1 = -1
    for key in region:
        rows, cols = tiles[key]
        ys, xs = np.nonzero(mask[rows, cols].any(axis=1))[0], np.nonzero(mask[rows, cols].any(axis=0))[0]
        if len(ys):
            y0, y1 = min(y0, rows.start + int(ys[0])), max(y1, rows.start + int(ys[-1]))
            x0, x1 = min(x0, cols.start + int(xs[0])), max(x1, cols.start + int(xs[-1]))
    return (x0, y0, x1, y1, sum(per_tile[key] for key in region))


HEAT_RED = (255, 0, 0)  # too dark, or too low (roughness under the clamp)
HEAT_BLUE = (0, 64, 255)  # too bright
HEAT_YELLOW = (255, 220, 0)  # not a pure metal


def _backdrop(texels: NDArray, channel: int | None) -> NDArray:
    """The texture, grey and dimmed to half, as uint8 [H, W, 3]."""
    values = _unit(texels[..., :3])
    grey = values[..., channel] if channel is not None else values.mean(-1)
    return np.repeat((grey * 127.0).astype(np.uint8)[..., None], 3, axis=-1)


def heatmaps(inputs: TexelInputs, counts: TexelCounts) -> dict[str, NDArray]:
    """Overlays in the convention of Unity's and Substance's PBR validators: for the base color
    texture, red where too dark (dielectric or metal), blue where too bright; for the
    metallic-roughness texture, yellow where not a pure metal, red where smoother than the clamp.
    uint8 [H, W, 3] by texture property, in the grid of the masks."""
    out = {}
    height, width = counts.shape
    if inputs.base is not None:
        image = _backdrop(inputs.base, None)
        image[counts.masks["dark"] | counts.masks["metal-dark"]] = HEAT_RED
        image[counts.masks["bright"]] = HEAT_BLUE
        out["baseColorTexture"] = image
    if inputs.metallic_roughness is not None:
        mr = inputs.metallic_roughness
        if mr.shape[:2] != (height, width):
            mr = _nearest(np.arange(height), height, width, mr)
        image = _backdrop(mr, 2)
        image[counts.masks["transition"]] = HEAT_YELLOW
        image[counts.masks["smooth"]] = HEAT_RED
        out["metallicRoughnessTexture"] = image
    return out
