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

8- and 16-bit texels are decoded by table lookup, in bands of rows, so a 4K texture takes a
few hundred milliseconds and its float copies never exist whole.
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


def _decoder(dtype) -> NDArray | None:
    """The sRGB decode of every 8- or 16-bit code (None for float texels)."""
    if dtype == np.uint8:
        return srgb_to_linear(np.arange(256) / 255.0).astype(np.float32)
    if dtype == np.uint16:
        return srgb_to_linear(np.arange(65536) / 65535.0).astype(np.float32)
    return None


def _nearest(rows: NDArray, height: int, width: int, source: NDArray) -> NDArray:
    """`source` read at the nearest texel to the uv of each texel in rows of a height x width grid."""
    r = np.minimum(((rows + 0.5) * source.shape[0] / height).astype(np.int64), source.shape[0] - 1)
    c = np.minimum(((np.arange(width) + 0.5) * source.shape[1] / width).astype(np.int64), source.shape[1] - 1)
    return source[r][:, c]


class _Encoder:
    """Linear -> sRGB-encoded by interpolation in a table of the exact curve (error < 1e-5)."""

    def __init__(self):
        self.grid = np.linspace(0.0, 1.0, _ENCODE_STEPS + 1)
        self.table = np.asarray(linear_to_srgb(self.grid), np.float64)

    def __call__(self, linear: NDArray) -> NDArray:
        return np.interp(linear, self.grid, self.table).astype(np.float32)


def _base_band(inputs: TexelInputs, band: NDArray, decoder, encoder) -> NDArray:
    """The band's base color, sRGB-encoded float32 [h, W, 3], of the clamped linear product."""
    factor = np.asarray(inputs.base_factor, np.float32)
    rgb = band[..., :3]
    if np.all(factor == 1.0):
        return _unit(rgb)
    linear = (decoder[rgb] if decoder is not None else srgb_to_linear(_unit(rgb)).astype(np.float32)) * factor
    return encoder(np.clip(linear, 0.0, 1.0))


def _covered(inputs: TexelInputs, band: NDArray | None, shape) -> NDArray:
    if band is None or band.shape[-1] < 4 or inputs.alpha_mode == "OPAQUE":
        alpha = np.full(shape, inputs.alpha_factor, np.float32)
    else:
        alpha = _unit(band[..., 3]) * inputs.alpha_factor
    if inputs.alpha_mode == "OPAQUE":
        return np.ones(shape, bool)
    if inputs.alpha_mode == "MASK":
        return alpha >= inputs.alpha_cutoff
    return alpha > 0.0


def texel_counts(inputs: TexelInputs, profile: str = "strict", clamp: float = 0.045) -> TexelCounts:
    """Masks of the texels breaking each rule, over the base texture's grid (else the MR one's)."""
    grid = inputs.base if inputs.base is not None else inputs.metallic_roughness
    height, width = grid.shape[:2]
    masks = {name: np.zeros((height, width), bool) for name in MASKS}
    decoder = _decoder(inputs.base.dtype) if inputs.base is not None else None
    encoder = _Encoder()
    low, high = DIELECTRIC_RANGE[profile]
    base_constant = encoder(np.clip(np.asarray(inputs.base_factor, np.float64), 0.0, 1.0))
    covered_total = 0
    for start in range(0, height, BAND_ROWS):
        rows = np.arange(start, min(start + BAND_ROWS, height))
        part = slice(rows[0], rows[-1] + 1)
        base_band = inputs.base[part] if inputs.base is not None else None
        covered = _covered(inputs, base_band, (len(rows), width))
        covered_total += int(covered.sum())
        if inputs.metallic_roughness is not None:
            mr = inputs.metallic_roughness
            mr = mr[part] if mr.shape[:2] == (height, width) else _nearest(rows, height, width, mr)
            metallic = _unit(mr[..., 2]) * inputs.metallic_factor
            roughness = _unit(mr[..., 1]) * inputs.roughness_factor
            if inputs.shading_model == "lit":
                masks["transition"][part] = covered & (metallic > METALLIC_NEAR) & (metallic < 1.0 - METALLIC_NEAR)
            if inputs.shading_model != "unlit":
                masks["smooth"][part] = covered & (roughness < clamp)
        else:
            metallic = np.full((len(rows), width), inputs.metallic_factor, np.float32)
        if inputs.shading_model == "unlit":
            continue
        encoded = (_base_band(inputs, base_band, decoder, encoder) if base_band is not None
                   else np.broadcast_to(base_constant, (len(rows), width, 3)))
        srgb8 = np.rint(encoded * 255.0)
        metal = metallic >= 0.5 if inputs.shading_model == "lit" else np.zeros_like(covered)
        dielectric = covered & ~metal
        masks["dark"][part] = dielectric & (srgb8.min(-1) < low)
        masks["bright"][part] = dielectric & (srgb8.max(-1) > high)
        luma = 255.0 * (0.2126 * encoded[..., 0] + 0.7152 * encoded[..., 1] + 0.0722 * encoded[..., 2])
        masks["metal-dark"][part] = covered & metal & (luma < METAL_MIN_LUMA)
    return TexelCounts((height, width), covered_total, masks)


def worst_region(mask: NDArray) -> tuple[int, int, int, int, int]:
    """(x0, y0, x1, y1, count): the bounding box, inclusive, of the flagged texels in the tile of
    an 8 x 8 grid that holds the most of them, and how many it holds."""
    height, width = mask.shape
    tile_h, tile_w = -(-height // TILES), -(-width // TILES)
    row_starts, col_starts = np.arange(0, height, tile_h), np.arange(0, width, tile_w)
    per_tile = np.add.reduceat(np.add.reduceat(mask.astype(np.int64), row_starts, axis=0), col_starts, axis=1)
    ty, tx = np.unravel_index(int(np.argmax(per_tile)), per_tile.shape)
    y0, x0 = int(row_starts[ty]), int(col_starts[tx])
    tile = mask[y0:y0 + tile_h, x0:x0 + tile_w]
    ys, xs = np.nonzero(tile.any(axis=1))[0], np.nonzero(tile.any(axis=0))[0]
    if not len(ys):
        return (0, 0, 0, 0, 0)
    return (x0 + int(xs[0]), y0 + int(ys[0]), x0 + int(xs[-1]), y0 + int(ys[-1]), int(per_tile[ty, tx]))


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
