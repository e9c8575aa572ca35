"""Textured materials on preview spheres: the sphere's uv mapping, texture lookups, tangent-space
normal mapping, and the per-pixel shading inputs (glTF 2.0 specification, section 3.9 "Materials";
DESIGN.md "glTF materials").

The sphere is the one `pbrtool convert` writes (pbrtool.io.gltf.sphere_mesh):

    n = (sin t sin p, cos t, sin t cos p),  u = p / 2 pi,  v = t / pi   (v = 0 at the north pole,
    glTF's uv origin being the image's top left), tangent T = (cos p, 0, -sin p) along increasing
    u, bitangent B = n x T (towards the image's top: glTF normal maps are +Y up).

Per pixel: baseColor = factor x decode_sRGB(texture) (clamped to [0, 1]), metallic = factor x
MR.b, roughness = factor x MR.g, f0 = dielectric f0 (1 - m) + baseColor m, diffuse = baseColor
(1 - m), normal = normalize(T x s + B y s + n z) with (x, y, z) = 2 texel - 1 and s the
normalTexture's scale. Lookups are bilinear, repeating in u and clamped in v (glTF's default
sampler wraps both; a sphere's v never wraps). Roughness varies per pixel in groups: the
pixels are split by roughness rounded to one of ROUGHNESS_STEPS values, each group shaded
with its own lobe widths.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pbrtool.material.color import srgb_to_linear
from pbrtool.material.derived import ROUGHNESS_CLAMP, shading_inputs
from pbrtool.material.schema import Material
from pbrtool.shading import vectors

__all__ = ["SphereTextures", "sphere_uv", "sample", "linear_texels", "perturbed_normals", "texel_groups",
           "ROUGHNESS_STEPS", "TexelGroup"]

ROUGHNESS_STEPS = 64  # roughness groups: a step of 1/63, below what a preview shows


@dataclass
class SphereTextures:
    base: NDArray | None = None  # [H, W, >= 3] linear (decoded) float32
    metallic_roughness: NDArray | None = None  # [H, W, >= 3] float32 in [0, 1]
    normal: NDArray | None = None  # [H, W, >= 3] float32 in [0, 1] (encoded tangent-space normals)
    normal_scale: float = 1.0

    def roughness_values(self, material: Material) -> list[float]:
        """The roughness groups the texture can produce (for planning the prefiltered levels)."""
        if self.metallic_roughness is None:
            return [material.roughness]
        g = np.unique(np.round(self.metallic_roughness[..., 1] * material.roughness * (ROUGHNESS_STEPS - 1)))
        return [float(v) / (ROUGHNESS_STEPS - 1) for v in g]


@dataclass
class TexelGroup:
    rows: NDArray  # indices of the pixels in the group
    material: Material  # the material with the group's roughness
    f0: NDArray  # [k, 3]
    diffuse: NDArray  # [k, 3]


def linear_texels(texels: NDArray, srgb: bool) -> NDArray:
    """float32 texels in [0, 1]; sRGB-decoded (IEC 61966-2-1, via colour-science) when `srgb`,
    by a table over the codes for 8- and 16-bit textures."""
    if texels.dtype in (np.uint8, np.uint16):
        top = 255 if texels.dtype == np.uint8 else 65535
        codes = np.arange(top + 1) / top
        table = (srgb_to_linear(codes) if srgb else codes).astype(np.float32)
        return table[texels]
    values = np.clip(texels.astype(np.float32), 0.0, 1.0)
    return srgb_to_linear(values).astype(np.float32) if srgb else values


def sphere_uv(n: NDArray) -> NDArray:
    """[n, 2] uv of unit normals on the preview sphere (see the module's mapping)."""
    p = np.mod(np.arctan2(n[:, 0], n[:, 2]), 2.0 * np.pi)
    t = np.arccos(np.clip(n[:, 1], -1.0, 1.0))
    return np.stack([p / (2.0 * np.pi), t / np.pi], axis=-1)


def sample(texture: NDArray, uv: NDArray) -> NDArray:
    """Bilinear lookup [n, C] at texel centers, repeating in u, clamped in v."""
    height, width = texture.shape[:2]
    x = uv[:, 0] * width - 0.5
    y = np.clip(uv[:, 1] * height - 0.5, 0.0, height - 1.0)
    x0, y0 = np.floor(x), np.minimum(np.floor(y), max(height - 2, 0))
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x0 = x0.astype(np.int64) % width
    x1 = (x0 + 1) % width
    y0 = y0.astype(np.int64)
    y1 = np.minimum(y0 + 1, height - 1)
    top = texture[y0, x0] * (1.0 - fx) + texture[y0, x1] * fx
    bottom = texture[y1, x0] * (1.0 - fx) + texture[y1, x1] * fx
    return (top * (1.0 - fy) + bottom * fy).astype(np.float64)


def perturbed_normals(n: NDArray, uv: NDArray, textures: SphereTextures) -> NDArray:
    """Normals [n, 3] after the tangent-space normal map (n itself without one)."""
    if textures.normal is None:
        return n
    p = uv[:, 0] * 2.0 * np.pi
    tangent = np.stack([np.cos(p), np.zeros_like(p), -np.sin(p)], axis=-1)
    bitangent = vectors.cross(n, tangent)
    local = 2.0 * sample(textures.normal, uv)[:, :3] - 1.0
    local[:, :2] *= textures.normal_scale
    bent = tangent * local[:, :1] + bitangent * local[:, 1:2] + n * local[:, 2:3]
    length = vectors.norm(bent, keepdims=True)
    return np.where(length > 1e-12, bent / np.maximum(length, 1e-300), n)


def texel_groups(material: Material, textures: SphereTextures, uv: NDArray,
                 roughness_clamp: float = ROUGHNESS_CLAMP["desktop"]) -> list[TexelGroup]:
    """The pixels at `uv` split into groups of one roughness, each with its per-pixel f0 and
    diffuse color (see the module's formulas)."""
    constant = shading_inputs(material, roughness_clamp)
    base = np.broadcast_to(np.asarray(material.baseColor.linear()), (len(uv), 3))
    if textures.base is not None:
        base = np.clip(base * sample(textures.base, uv)[:, :3], 0.0, 1.0)
    metallic = np.full(len(uv), material.metallic_factor)
    roughness = np.full(len(uv), material.roughness)
    if textures.metallic_roughness is not None:
        mr = sample(textures.metallic_roughness, uv)
        metallic, roughness = metallic * mr[:, 2], roughness * mr[:, 1]
    m = metallic[:, None]
    if material.shadingModel == "cloth":
        sheen = material.sheenColor.linear() if material.sheenColor else None
        f0 = np.broadcast_to(np.asarray(sheen), base.shape) if sheen is not None else np.sqrt(base)
        diffuse = base
    elif material.shadingModel == "unlit":
        f0, diffuse = np.zeros_like(base), base
    else:
        f0 = constant.dielectric_f0 * (1.0 - m) + base * m
        diffuse = base * (1.0 - m)
    steps = np.round(np.clip(roughness, 0.0, 1.0) * (ROUGHNESS_STEPS - 1)).astype(np.int64)
    groups = []
    for step in np.unique(steps):
        rows = np.nonzero(steps == step)[0]
        grouped = material.with_changes(roughness=float(step) / (ROUGHNESS_STEPS - 1))
        groups.append(TexelGroup(rows, grouped, np.array(f0[rows]), np.array(diffuse[rows])))
    return groups
