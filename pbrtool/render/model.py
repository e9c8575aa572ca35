"""Filament's surface model for one material, evaluated for pixels (Filament.md "Standard model",
"Clear coat model", "Anisotropic model", "Cloth model").

    lit:   f = [(1 - E(NoV)) diffuseColor Fd + EC(NoV) D V F] S (1 - Fc) + D_c V_Kelemen Fc
           + (sheen) D_Charlie V_Neubelt sheenColor (1 - Fc), S = 1 - max(sheenColor) DFG_cloth(NoV)
    cloth: f = diffuseColor / pi + D_Charlie V_Neubelt sheenColor
with E(NoV) = x + f0 (y - x) and EC = 1 + f0 (1/y - 1) from the DFG table (multiscatter energy
compensation; Kulla and Conty 2017), Fc = F_Schlick(0.04, 1, LoH) clearCoat. The (1 - E) on the
diffuse lobe is what Filament's image-based lighting applies; both integrators use the same f,
so they differ only by how they integrate. Lobes whose weight is zero are not evaluated.
Float64.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from pbrtool.ibl import envmap
from pbrtool.ibl.dfg import DfgQuality, bake_rows
from pbrtool.ibl.dfg import evaluate as dfg_terms
from pbrtool.material.derived import CLEAR_COAT_F0, ShadingInputs
from pbrtool.shading import brdf, vectors

__all__ = ["SurfaceModel", "DfgTable", "tangent_frame"]


@dataclass
class DfgTable:
    """A baked DFG table [N, N, 2|3] (Filament layout) with bilinear lookups at texel centers.

    `DfgTable.on_demand(...)` bakes each scanline when a lookup first reads it: a material
    reads the two rows about its roughness, so a preview of a few materials bakes a few rows
    (the values are those of the whole table's rows)."""

    table: NDArray
    baked: NDArray | None = None  # [N] bool: rows filled so far (None: all)
    quality: DfgQuality | None = None
    row_shift: float = 0.0  # texels the lookup's roughness is moved by (an engine table's rows, off center)

    @classmethod
    def on_demand(cls, size: int, *, cloth: bool, quality: DfgQuality, row_shift: float = 0.0) -> DfgTable:
        return cls(np.zeros((size, size, 3 if cloth else 2)), np.zeros(size, bool), quality, row_shift)

    def lookup(self, n_dot_v: NDArray, roughness: float) -> NDArray:
        size = self.table.shape[0]
        roughness = roughness + self.row_shift / size
        x = np.asarray(n_dot_v, np.float64) * size - 0.5
        y = np.full_like(x, roughness * size - 0.5)
        if self.baked is not None:
            # the two rows envmap.bilinear reads for this roughness
            low = min(int(np.clip(roughness * size - 0.5, 0.0, size - 1)), max(size - 2, 0))
            rows = np.array([r for r in (low, min(low + 1, size - 1)) if not self.baked[r]], np.int64)
            if rows.size:
                self.table[rows] = bake_rows(size, rows, cloth=self.table.shape[-1] == 3, quality=self.quality)
                self.baked[rows] = True
        return envmap.bilinear(self.table, x, y)


def tangent_frame(normal: NDArray) -> tuple[NDArray, NDArray]:
    """Tangent along increasing longitude about +Y (brush strokes circle the sphere), bitangent n x t."""
    up = np.array([0.0, 1.0, 0.0])
    t = vectors.cross(up, normal)
    length = vectors.norm(t, keepdims=True)
    fallback = np.broadcast_to(np.array([1.0, 0.0, 0.0]), t.shape)
    t = np.where(length > 1e-8, t / np.maximum(length, 1e-300), fallback)
    b = vectors.cross(normal, t)
    return t, b


@dataclass
class SurfaceModel:
    """A material's shading inputs and which lobes it has."""

    inputs: ShadingInputs
    dfg: DfgTable
    energy_compensation: bool = True
    diffuse_model: str = "lambert"  # or "burley"
    lobes: tuple[str, ...] = field(default=())
    # per pixel [n, 3], for textured materials: f0 and the diffuse color replace the inputs' constants
    f0_px: NDArray | None = None
    diffuse_px: NDArray | None = None

    def __post_init__(self):
        s = self.inputs
        if not self.lobes:
            lobes = []
            if s.shading_model == "unlit":
                lobes = []
            elif s.shading_model == "cloth":
                lobes = ["diffuse", "sheen"]
            else:
                lobes.append("specular")
                if max(s.diffuse_color) > 0 or (self.diffuse_px is not None and self.diffuse_px.max() > 0):
                    lobes.append("diffuse")
                if s.clear_coat > 0:
                    lobes.append("clearcoat")
                if max(s.sheen_color) > 0:
                    lobes.append("sheen")
            self.lobes = tuple(lobes)
        self.f0 = np.asarray(s.f0) if self.f0_px is None else self.f0_px
        self.diffuse_color = np.asarray(s.diffuse_color) if self.diffuse_px is None else self.diffuse_px

    @property
    def emitted_color(self) -> NDArray:
        """What an unlit material shows: its base color (per pixel where textured)."""
        return np.asarray(self.inputs.base_color) if self.diffuse_px is None else self.diffuse_px

    def take(self, rows) -> SurfaceModel:
        """This model for a subset (or repetition) of its pixels: per-pixel colors are indexed by
        `rows` (a slice or index array); a constant model is returned as it is."""
        if self.f0_px is None and self.diffuse_px is None:
            return self
        return SurfaceModel(self.inputs, self.dfg, self.energy_compensation, self.diffuse_model, self.lobes,
                            None if self.f0_px is None else self.f0_px[rows],
                            None if self.diffuse_px is None else self.diffuse_px[rows])

    @property
    def anisotropic(self) -> bool:
        return self.inputs.anisotropy != 0.0 and "specular" in self.lobes

    def albedo_terms(self, n_dot_v: NDArray) -> tuple[NDArray, NDArray]:
        """E(NoV) [n, 3] and the energy compensation EC(NoV) [n, 3]."""
        return self._albedo_from(n_dot_v, self.dfg.lookup)

    def exact_albedo_terms(self, n_dot_v: NDArray) -> tuple[NDArray, NDArray]:
        """E and EC from the DFG integrals at each NoV by quadrature (not the table): for the
        reference integrator, whose ground truth should not inherit the table's interpolation."""
        return self._albedo_from(n_dot_v, dfg_terms)

    def _albedo_from(self, n_dot_v: NDArray, dfg: Callable[[NDArray, float], NDArray]) -> tuple[NDArray, NDArray]:
        """E = x + f0 (y - x) and EC = 1 + f0 (1/y - 1) (Filament.md "Energy loss in specular
        reflectance") from the DFG terms dfg(NoV, roughness)."""
        if "specular" not in self.lobes:  # no specular lobe: nothing to conserve against
            zeros = np.zeros((len(n_dot_v), 3))
            return zeros, zeros + 1.0
        terms = dfg(n_dot_v, self.inputs.perceptual_roughness)
        x, y = terms[:, :1], terms[:, 1:2]
        e = x + self.f0 * (y - x)
        ec = 1.0 + self.f0 * (1.0 / y - 1.0) if self.energy_compensation else np.ones_like(e)
        return e, ec

    def cloth_albedo(self, n_dot_v: NDArray) -> NDArray:
        return self.dfg.lookup(n_dot_v, self.inputs.perceptual_roughness)[:, 2:3] * self.f0

    def sheen_terms(self, n_dot_v: NDArray) -> tuple[NDArray, NDArray]:
        """Lit sheen (Filament.md "Sheen"): its albedo sheenColor DFG_cloth(NoV, sheenRoughness)
        and the scaling 1 - max(sheenColor) DFG_cloth of the lobes under it."""
        s = self.inputs
        cloth = self.dfg.lookup(n_dot_v, s.sheen_perceptual_roughness)[:, 2:3]
        return cloth * np.asarray(s.sheen_color), 1.0 - max(s.sheen_color) * cloth

    def evaluate(self, n: NDArray, v: NDArray, l: NDArray, albedo: tuple[NDArray, NDArray] | None = None) -> NDArray:
        """f(v, l) <n.l> [n, 3] for unit vectors [n, 3] (zero below the horizon); `albedo` = (E, EC)
        per row when precomputed, else from the DFG table."""
        s = self.inputs
        n_dot_v = np.clip(vectors.dot(n, v), 1e-5, 1.0)
        n_dot_l = np.clip(vectors.dot(n, l), 0.0, 1.0)
        h = v + l
        h /= np.maximum(vectors.norm(h, keepdims=True), 1e-300)
        n_dot_h = np.clip(vectors.dot(n, h), 0.0, 1.0)
        l_dot_h = np.clip(vectors.dot(l, h), 0.0, 1.0)
        out = np.zeros(n.shape[:-1] + (3,))
        if s.shading_model == "unlit":
            return out
        cross_nh = vectors.cross(n, h)
        cross = np.maximum(vectors.dot(cross_nh, cross_nh), 0.0)  # sin^2 of the n-h angle
        if s.shading_model == "cloth":
            d = brdf.d_charlie(n_dot_h, s.alpha, cross)
            vis = brdf.v_neubelt(n_dot_v, n_dot_l)
            out += (d * vis)[:, None] * self.f0
            out += self.diffuse_color / np.pi
            return out * n_dot_l[:, None]
        e, ec = albedo if albedo is not None else self.albedo_terms(n_dot_v)
        if "specular" in self.lobes:
            if self.anisotropic:
                t, b = tangent_frame(n)
                at, ab = brdf.anisotropic_alphas(s.alpha, s.anisotropy)
                d = brdf.d_ggx_anisotropic(n_dot_h, vectors.dot(t, h), vectors.dot(b, h), at, ab)
                vis = brdf.v_smith_ggx_correlated_anisotropic(
                    at, ab, vectors.dot(t, v), vectors.dot(b, v), vectors.dot(t, l), vectors.dot(b, l),
                    n_dot_v, n_dot_l)
            else:
                d = brdf.d_ggx(n_dot_h, s.alpha, cross)
                vis = brdf.v_smith_ggx_correlated(n_dot_v, n_dot_l, s.alpha)
            out += (d * vis)[:, None] * brdf.f_schlick(l_dot_h[:, None], self.f0, 1.0) * ec
        if "diffuse" in self.lobes:
            if self.diffuse_model == "burley":
                fd = brdf.fd_burley(n_dot_v, n_dot_l, l_dot_h, s.alpha)[:, None]
            else:
                fd = 1.0 / np.pi
            out += (1.0 - e) * self.diffuse_color * fd
        if "sheen" in self.lobes:
            _, scaling = self.sheen_terms(n_dot_v)
            sheen = brdf.d_charlie(n_dot_h, s.sheen_alpha, cross) * brdf.v_neubelt(n_dot_v, n_dot_l)
            out = out * scaling + sheen[:, None] * np.asarray(s.sheen_color)
        if "clearcoat" in self.lobes:
            fc = brdf.f_schlick(l_dot_h, CLEAR_COAT_F0, 1.0) * s.clear_coat
            coat = brdf.d_ggx(n_dot_h, s.clear_coat_alpha, cross) * brdf.v_kelemen(l_dot_h) * fc
            out = out * (1.0 - fc)[:, None] + coat[:, None]
        return out * n_dot_l[:, None]
