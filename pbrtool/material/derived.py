"""Derived shading inputs: what the renderer gets from a material (DESIGN.md "Material model").

All colors here are linear Rec.709, float64 (these are a handful of numbers per material).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from pbrtool.material.schema import Material

__all__ = [
    "ShadingInputs",
    "shading_inputs",
    "environment_lobes",
    "uses_cloth_dfg",
    "reflectance_to_f0",
    "ior_to_f0",
    "f0_to_ior",
    "f0_to_reflectance",
    "ROUGHNESS_CLAMP",
    "CLEAR_COAT_F0",
]

ROUGHNESS_CLAMP = {"desktop": 0.045, "mobile": 0.089}
CLEAR_COAT_F0 = 0.04  # IOR 1.5 (Filament.md "Clear coat")


def reflectance_to_f0(reflectance: float) -> float:
    """Dielectric f0 = 0.16 reflectance^2 (Filament.md "Reflectance remapping")."""
    return 0.16 * reflectance * reflectance


def f0_to_reflectance(f0: float) -> float:
    """Inverse of reflectance_to_f0 (Filament.md "Reflectance remapping")."""
    return math.sqrt(f0 / 0.16)


def ior_to_f0(ior: float) -> float:
    """Normal-incidence Fresnel reflectance from air, f0 = ((ior - 1)/(ior + 1))^2."""
    return ((ior - 1.0) / (ior + 1.0)) ** 2


def f0_to_ior(f0: float) -> float:
    """Inverse of ior_to_f0: ior = (1 + sqrt f0) / (1 - sqrt f0); infinite for f0 = 1."""
    s = math.sqrt(f0)
    return math.inf if s >= 1.0 else (1.0 + s) / (1.0 - s)


@dataclass(frozen=True)
class ShadingInputs:
    """Linear shading inputs for one material (what Filament's shader computes in `getPixelParams`)."""

    shading_model: str
    base_color: tuple[float, float, float]
    diffuse_color: tuple[float, float, float]
    f0: tuple[float, float, float]
    f90: float
    perceptual_roughness: float
    alpha: float
    dielectric_f0: float
    ior: float
    clear_coat: float
    clear_coat_perceptual_roughness: float
    clear_coat_alpha: float
    anisotropy: float
    anisotropy_direction: tuple[float, float, float]
    sheen_color: tuple[float, float, float]
    sheen_perceptual_roughness: float
    sheen_alpha: float
    emissive: tuple[float, float, float]
    ambient_occlusion: float

    def to_dict(self) -> dict:
        return asdict(self)


def shading_inputs(material: Material, roughness_clamp: float = ROUGHNESS_CLAMP["desktop"]) -> ShadingInputs:
    """Derive linear shading inputs (Filament.md "Parameterization"); `ior` wins over reflectance."""
    base = material.baseColor.linear()
    metallic = material.metallic
    if material.ior is not None:
        dielectric_f0 = ior_to_f0(material.ior)
    else:
        dielectric_f0 = reflectance_to_f0(material.reflectance)
    if material.shadingModel == "cloth":
        # Filament's cloth model: no metallic; specular tint is the sheen color (default sqrt(base)).
        diffuse = base
        f0 = material.sheenColor.linear() if material.sheenColor else tuple(math.sqrt(c) for c in base)
    else:
        diffuse = tuple((1.0 - metallic) * c for c in base)
        f0 = tuple(dielectric_f0 * (1.0 - metallic) + c * metallic for c in base)
    roughness = max(material.roughness, roughness_clamp)
    coat_roughness = max(material.clearCoatRoughness, roughness_clamp)
    sheen_roughness = max(material.sheenRoughness, roughness_clamp)
    sheen = material.sheenColor.linear() if material.sheenColor else (0.0, 0.0, 0.0)
    direction = material.anisotropyDirection
    return ShadingInputs(
        shading_model=material.shadingModel,
        base_color=base,
        diffuse_color=diffuse,
        f0=f0,
        f90=1.0,
        perceptual_roughness=roughness,
        alpha=roughness * roughness,
        dielectric_f0=dielectric_f0,
        ior=f0_to_ior(dielectric_f0),
        clear_coat=material.clearCoat,
        clear_coat_perceptual_roughness=coat_roughness,
        clear_coat_alpha=coat_roughness * coat_roughness,
        anisotropy=material.anisotropy,
        anisotropy_direction=tuple(direction),
        sheen_color=sheen,
        sheen_perceptual_roughness=sheen_roughness,
        sheen_alpha=sheen_roughness * sheen_roughness,
        emissive=tuple(material.emissive),
        ambient_occlusion=material.ambientOcclusion,
    )


def environment_lobes(
    material: Material, roughness_clamp: float = ROUGHNESS_CLAMP["desktop"]
) -> list[tuple[str, float]]:
    """(lobe, perceptual roughness) of each lobe that reads the prefiltered environment, with
    shading_inputs' clamps: specular (cloth: its sheen), clear coat, lit sheen. No color is
    converted, so this runs before colour-science is loaded."""
    if material.shadingModel == "unlit":
        return []
    lobes = [("specular", max(material.roughness, roughness_clamp))]
    if material.clearCoat > 0:
        lobes.append(("clear coat", max(material.clearCoatRoughness, roughness_clamp)))
    sheen = material.sheenColor
    if material.shadingModel == "lit" and sheen is not None and max(sheen.values) > 0:
        lobes.append(("sheen", max(material.sheenRoughness, roughness_clamp)))
    return lobes


def uses_cloth_dfg(material: Material) -> bool:
    """Whether the material reads the DFG table's cloth channel: cloth, or lit with a sheen
    (Filament.md "Cloth model", "Sheen"). No color is converted."""
    return material.shadingModel == "cloth" or any(lobe == "sheen" for lobe, _ in environment_lobes(material))
