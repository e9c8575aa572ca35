"""The fast integrator: split-sum image-based lighting exactly as a real-time Filament renderer
computes it (Filament.md "Image based lights", "Processing light probes"; Karis 2013).

    specular = E(NoV) EC(NoV) P(r, lod)   lod = (L-1) r (2 - r), r = reflect(-v, n) or the
                                          bent normal's reflection for anisotropy
    diffuse  = (1 - E) diffuseColor SH(n) (Lambert; SH irradiance E(n)/pi)
    clear coat: base x (1 - Fc(NoV)), + Fc(NoV) P(r, clearCoatRoughness)
    sheen (lit): base x (1 - max(sheenColor) DFG_cloth), + sheenColor DFG_cloth P(r, sheenRoughness)
    cloth:   sheenColor DFG_cloth(NoV) P(r, lod) + diffuseColor SH(n)
Float64 arithmetic over pixel arrays.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from pbrtool.ibl import envmap
from pbrtool.ibl.levels import lod_for
from pbrtool.material.derived import CLEAR_COAT_F0
from pbrtool.render.model import SurfaceModel, tangent_frame
from pbrtool.shading import brdf, sh, vectors

__all__ = ["IblLighting", "shade_split_sum", "bent_reflection", "dominant_direction", "filtered_roughness"]


@dataclass
class IblLighting:
    """Prefiltered levels (level k at roughness r_k) and SH irradiance [9, 3]. The levels are
    pbrtool's internal cubes (edge-sampled, read with envmap.cube_lookup), or an engine file's
    GPU faces read as a GPU reads them (`lookup` = gpu_cube.lookup, with `background` the level 0
    resampled to an internal cube for the environment behind the spheres)."""

    levels: list[NDArray]
    roughness: NDArray
    sh_coefficients: NDArray
    lookup: Callable[[NDArray, NDArray], NDArray] = envmap.cube_lookup
    background: NDArray | None = field(default=None)

    def environment_cube(self) -> NDArray:
        """Level 0 as an internal (edge-sampled) cube: the environment itself."""
        return self.levels[0] if self.background is None else self.background

    def prefiltered(self, directions: NDArray, perceptual_roughness: float) -> NDArray:
        """Trilinear lookup at lod = (L-1) r (2 - r) (Filament's mapping; level k holds r_k)."""
        last = len(self.levels) - 1
        lod = lod_for(perceptual_roughness, len(self.levels))
        low = int(np.floor(lod))
        value = self.lookup(self.levels[low], directions).astype(np.float64)
        if lod > low and low < last:  # both levels exist: levels_read() asked for them
            value += (lod - low) * (self.lookup(self.levels[low + 1], directions) - value)
        return value

    def irradiance(self, normals: NDArray) -> NDArray:
        return np.maximum(sh.evaluate(self.sh_coefficients, normals), 0.0)


def _reflect(v: NDArray, n: NDArray) -> NDArray:
    return 2.0 * vectors.dot(v, n, keepdims=True) * n - v


# Filament's material defaults for geometric specular anti-aliasing, which gltfio's ubershaders use:
# the screen-space variance of the normal, and the largest roughness^2 it may add
SPECULAR_AA_VARIANCE = 0.15
SPECULAR_AA_THRESHOLD = 0.2


def filtered_roughness(perceptual_roughness: float, variation: NDArray) -> NDArray:
    """Filament's normalFiltering (shaders common_lighting: Kaplanyan 2016, "Stable specular
    highlights"; Tokuyoshi and Kaplanyan 2019, "Improved Geometric Specular Antialiasing"): the
    lobe widened by how fast the normal turns across a pixel, alpha'^2 = alpha^2 +
    min(2 variance (|dn/dx|^2 + |dn/dy|^2), threshold), before the renderer's roughness clamp."""
    kernel = np.minimum(2.0 * SPECULAR_AA_VARIANCE * np.asarray(variation), SPECULAR_AA_THRESHOLD)
    alpha = perceptual_roughness * perceptual_roughness
    return np.sqrt(np.sqrt(np.clip(alpha * alpha + kernel, 0.0, 1.0)))


def dominant_direction(r: NDArray, n: NDArray, alpha: float) -> NDArray:
    """Filament's specular dominant direction, mix(r, n, alpha^2) (shaders light_indirect.fs
    getSpecularDominantDirection; Lagarde and de Rousiers 2014, "Moving Frostbite to PBR", 4.9.3):
    the reflection bent towards the normal as the lobe widens. Not normalized; a cube lookup
    needs none."""
    return r + (alpha * alpha) * (n - r)


def bent_reflection(model: SurfaceModel, n: NDArray, v: NDArray) -> NDArray:
    """Reflection of v about Filament's bent normal for anisotropy (Filament.md "Anisotropic model", McAuley 2016)."""
    s = model.inputs
    t, b = tangent_frame(n)
    direction = b if s.anisotropy >= 0.0 else t
    anisotropic_tangent = vectors.cross(direction, v)
    anisotropic_normal = vectors.cross(anisotropic_tangent, direction)
    bend = abs(s.anisotropy) * np.clip(5.0 * s.perceptual_roughness, 0.0, 1.0)
    bent = n + bend * (anisotropic_normal - n)
    bent /= np.maximum(vectors.norm(bent, keepdims=True), 1e-300)
    return _reflect(v, bent)


def shade_split_sum(model: SurfaceModel, n: NDArray, v: NDArray, ibl: IblLighting) -> NDArray:
    """Outgoing radiance [n, 3] of the image-based lighting at pixels with normals n, views v."""
    s = model.inputs
    out = np.zeros(n.shape[:-1] + (3,)) + np.asarray(s.emissive)
    if s.shading_model == "unlit":
        return out + model.emitted_color
    n_dot_v = np.clip(vectors.dot(n, v), 1e-5, 1.0)
    r = bent_reflection(model, n, v) if model.anisotropic else _reflect(v, n)
    if s.shading_model == "cloth":
        out += model.cloth_albedo(n_dot_v) * ibl.prefiltered(r, s.perceptual_roughness)
        out += model.diffuse_color * ibl.irradiance(n)
        return out
    e, ec = model.albedo_terms(n_dot_v)
    base = np.zeros_like(out)
    if "specular" in model.lobes:
        base += e * ec * ibl.prefiltered(dominant_direction(r, n, s.alpha), s.perceptual_roughness)
    if "diffuse" in model.lobes:
        base += (1.0 - e) * model.diffuse_color * ibl.irradiance(n)
    if "sheen" in model.lobes:
        albedo, scaling = model.sheen_terms(n_dot_v)
        base = base * scaling + albedo * ibl.prefiltered(_reflect(v, n), s.sheen_perceptual_roughness)
    if "clearcoat" in model.lobes:
        fc = (brdf.f_schlick(n_dot_v, CLEAR_COAT_F0, 1.0) * s.clear_coat)[:, None]
        base = base * (1.0 - fc) + fc * ibl.prefiltered(_reflect(v, n), s.clear_coat_perceptual_roughness)
    return out + base
