"""Lint rules: values that are possible but physically implausible (Filament.md "Crafting
physically based materials"; numbers in DESIGN.md "Plausibility ranges").

Schema rules (PBR1xx) say a file cannot be used at all; lint rules (PBR2xx) say what to fix.
"""

from __future__ import annotations

import math

from pbrtool.lint.registry import Context, Hit, rule, schema_rule
from pbrtool.material.derived import ROUGHNESS_CLAMP, f0_to_ior, f0_to_reflectance, ior_to_f0, reflectance_to_f0
from pbrtool.material.schema import Material

# Schema layer: one rule per class of impossible input (pbrtool.material.loading.ISSUE_KINDS).
SCHEMA_RULES = {
    "invalid-json": schema_rule("PBR100", "invalid-json", "The file is not a JSON object."),
    "unknown-property": schema_rule("PBR101", "unknown-property", "A key the material model does not have."),
    "wrong-type": schema_rule("PBR102", "wrong-type", "A value of the wrong JSON type."),
    "out-of-range": schema_rule("PBR103", "out-of-range", "A number outside its mathematical domain."),
    "not-finite": schema_rule("PBR104", "not-finite", "NaN or an infinite number."),
    "wrong-length": schema_rule("PBR105", "wrong-length", "An array with the wrong number of components."),
    "invalid-value": schema_rule("PBR106", "invalid-value", "A string that is not one of the allowed forms."),
}

DIELECTRIC_RANGE = {"strict": (50, 240), "tolerant": (30, 240)}  # sRGB 0-255, per channel
METAL_MIN_LUMA = 170  # sRGB 0-255 (67 %)
MIN_REFLECTANCE = 0.35  # f0 = 2 % (water)
REFLECTANCE_TOLERANCE = 0.005
UNIT_TOLERANCE = 1e-3
GAMUT_TOLERANCE = 1e-3  # below a 10-bit code step: the rounding of 3-digit values through a conversion

# Properties each shading model ignores (Filament's material models).
IGNORED_BY_MODEL = {
    "lit": (),
    "cloth": (
        "metallic", "reflectance", "ior", "clearCoat", "clearCoatRoughness",
        "anisotropy", "anisotropyDirection", "sheenRoughness",
    ),
    "unlit": (
        "metallic", "roughness", "reflectance", "ior", "clearCoat", "clearCoatRoughness",
        "anisotropy", "anisotropyDirection", "sheenColor", "sheenRoughness", "ambientOcclusion",
    ),
}


def _srgb8(material: Material) -> tuple[int, int, int]:
    return material.baseColor.srgb8()


def _is_metal(material: Material) -> bool:
    return material.shadingModel == "lit" and material.metallic > 0.5


def _lights(material: Material) -> bool:
    return material.shadingModel != "unlit"


def dielectric_base_color(material: Material, context: Context):
    if not _lights(material) or _is_metal(material):
        return
    low, high = DIELECTRIC_RANGE[context.profile]
    rgb = _srgb8(material)
    if min(rgb) < low:
        yield Hit(
            "/baseColor",
            f"dielectric baseColor {rgb} has a channel darker than {low} sRGB ({context.profile}); "
            "no real non-metal is that dark",
            f"raise every channel to at least {low} sRGB (charcoal is about 50)",
        )
    if max(rgb) > high:
        yield Hit(
            "/baseColor",
            f"dielectric baseColor {rgb} has a channel brighter than {high} sRGB; "
            "no real non-metal reflects that much diffusely",
            f"lower every channel to at most {high} sRGB (fresh snow is about 240)",
        )


def metal_base_color(material: Material, context: Context):
    if not _is_metal(material):
        return
    # Luminosity of the sRGB-encoded color (Rec.709 luma weights on encoded values), which is the
    # quantity Filament's 170-255 sRGB guidance is stated in.
    r, g, b = material.baseColor.srgb()
    luma = 255 * (0.2126 * r + 0.7152 * g + 0.0722 * b)
    if luma < METAL_MIN_LUMA:
        yield Hit(
            "/baseColor",
            f"metal baseColor luminosity is {luma:.0f} sRGB, below {METAL_MIN_LUMA} (67 %); "
            "only oxidized or dirty metal is that dark",
            "use a measured metal f0 (see materials/) or make it a dielectric (metallic 0)",
        )


def metallic_not_binary(material: Material, context: Context):
    if material.shadingModel == "lit" and 0.0 < material.metallic < 1.0:
        yield Hit(
            "/metallic",
            f"metallic is {material.metallic:g}; real surfaces are metal (1) or not (0)",
            "use 0 or 1; values in between only for transitions such as rust or dirt",
        )


def low_reflectance(material: Material, context: Context):
    if material.shadingModel != "lit" or material.metallic >= 1.0:
        return
    if material.ior is not None:
        pointer, f0 = "/ior", ior_to_f0(material.ior)
    elif material.is_set("reflectance"):
        pointer, f0 = "/reflectance", reflectance_to_f0(material.reflectance)
    else:
        return
    if f0 < reflectance_to_f0(MIN_REFLECTANCE) - 1e-12:
        yield Hit(
            pointer,
            f"reflectance {f0_to_reflectance(f0):.3f} (f0 {100 * f0:.2f} %, IOR {f0_to_ior(f0):.3f}) is "
            f"below {MIN_REFLECTANCE} (f0 2 %, water)",
            f"use reflectance >= {MIN_REFLECTANCE}; 0.5 (f0 4 %, IOR 1.5) suits most dielectrics",
        )


def roughness_clamped(material: Material, context: Context):
    clamp = ROUGHNESS_CLAMP[context.target]
    checks = []
    if material.shadingModel != "unlit":
        checks.append(("roughness", material.roughness))
    if material.shadingModel == "lit" and material.clearCoat > 0:
        checks.append(("clearCoatRoughness", material.clearCoatRoughness))
    for name, value in checks:
        if value < clamp:
            yield Hit(
                f"/{name}",
                f"{name} {value:g} is below the {context.target} renderer's clamp; it will be clamped to {clamp}",
                f"set {name} to {clamp} to see what the renderer shows",
            )


def clear_coat_not_binary(material: Material, context: Context):
    if material.shadingModel == "lit" and 0.0 < material.clearCoat < 1.0:
        yield Hit(
            "/clearCoat",
            f"clearCoat is {material.clearCoat:g}; a coat is there (1) or not (0)",
            "use 0 or 1; in between only for a coat that is wearing off",
        )


def ior_reflectance_conflict(material: Material, context: Context):
    if material.ior is None or not material.is_set("reflectance"):
        return
    implied = f0_to_reflectance(ior_to_f0(material.ior))
    if abs(implied - material.reflectance) > REFLECTANCE_TOLERANCE:
        yield Hit(
            "/reflectance",
            f"ior {material.ior:g} means reflectance {implied:.3f}, but reflectance is {material.reflectance:g}; "
            "pbrtool uses ior",
            "remove one of them (keep ior above 2.333, where reflectance cannot reach)",
        )


def reflectance_on_metal(material: Material, context: Context):
    if material.shadingModel != "lit" or material.metallic < 1.0:
        return
    for name in ("reflectance", "ior"):
        if material.is_set(name):
            yield Hit(
                f"/{name}",
                f"{name} is ignored by a pure metal: its f0 is its baseColor",
                f"remove {name}, or set the metal's f0 through baseColor",
            )


def anisotropy_direction(material: Material, context: Context):
    if not material.is_set("anisotropyDirection"):
        return
    x, y, z = material.anisotropyDirection
    length = math.sqrt(x * x + y * y + z * z)
    if length == 0.0:
        yield Hit("/anisotropyDirection", "anisotropyDirection is the zero vector: it has no direction",
                  "use a unit tangent-space vector such as [1, 0, 0]")
        return
    if abs(z) > UNIT_TOLERANCE:
        yield Hit(
            "/anisotropyDirection/2",
            f"anisotropyDirection has z = {z:g}; the direction lies in the tangent plane (z = 0)",
            "set z to 0 and renormalize x, y",
        )
    if abs(length - 1.0) > UNIT_TOLERANCE:
        yield Hit(
            "/anisotropyDirection",
            f"anisotropyDirection has length {length:.4g}, not 1",
            f"use [{x / length:.4g}, {y / length:.4g}, {z / length:.4g}]",
        )


def ignored_by_model(material: Material, context: Context):
    for name in IGNORED_BY_MODEL[material.shadingModel]:
        if material.is_set(name):
            yield Hit(
                f"/{name}",
                f"{name} is ignored by the {material.shadingModel!r} shading model",
                f"remove {name}, or use shadingModel 'lit'",
            )


def unused_property(material: Material, context: Context):
    if material.shadingModel != "lit":
        return
    pairs = (
        ("clearCoatRoughness", material.clearCoat == 0.0, "clearCoat is 0"),
        ("anisotropyDirection", material.anisotropy == 0.0, "anisotropy is 0"),
        ("sheenRoughness", material.sheenColor is None, "there is no sheenColor"),
    )
    for name, off, why in pairs:
        if off and material.is_set(name):
            yield Hit(f"/{name}", f"{name} has no effect: {why}", f"remove {name}, or enable its lobe")


def out_of_gamut(material: Material, context: Context):
    for name in ("baseColor", "sheenColor"):
        color = getattr(material, name)
        if color is None or color.gamut_excess() <= GAMUT_TOLERANCE:
            continue
        written = ", ".join(f"{v:.3f}" for v in color.rec709())
        clamped = ", ".join(f"{v:.3f}" for v in color.linear())
        excess = color.gamut_excess()
        yield Hit(
            f"/{name}",
            f"{name} is linear Rec.709 [{written}], outside [0, 1]: the renderer shades with [{clamped}] (clamped), "
            f"{excess:.3f} away in the furthest channel",
            f"use [{clamped}] to see what the renderer shows, or a renderer working in a wider gamut",
        )


# Registered here rather than by decorators, so that mutation testing (mutmut skips decorated
# functions) reaches the checks themselves.
for _args, _check in (
    (("PBR201", "dielectric-base-color", "warning", "Dielectric baseColor outside 50-240 sRGB (30-240 tolerant)."),
     dielectric_base_color),
    (("PBR202", "metal-base-color", "warning", "Metal baseColor luminosity below 170 sRGB (67 %)."),
     metal_base_color),
    (("PBR203", "metallic-not-binary", "warning", "metallic between 0 and 1."),
     metallic_not_binary),
    (("PBR204", "low-reflectance", "warning", "Dielectric reflectance below 0.35 (f0 2 %, IOR 1.33)."),
     low_reflectance),
    (("PBR205", "roughness-clamped", "info", "Roughness below the renderer's clamp."),
     roughness_clamped),
    (("PBR206", "clear-coat-not-binary", "warning", "clearCoat between 0 and 1."),
     clear_coat_not_binary),
    (("PBR207", "ior-reflectance-conflict", "error", "Both ior and reflectance set, and they disagree."),
     ior_reflectance_conflict),
    (("PBR208", "reflectance-on-metal", "warning", "reflectance or ior set on a pure metal (ignored)."),
     reflectance_on_metal),
    (("PBR209", "anisotropy-direction", "warning", "anisotropyDirection not unit length, or with z != 0."),
     anisotropy_direction),
    (("PBR210", "ignored-by-model", "warning", "A property the shading model ignores."),
     ignored_by_model),
    (("PBR211", "unused-property", "info", "A property whose lobe is switched off."),
     unused_property),
    (("PBR212", "out-of-gamut", "warning", "A linear color outside [0, 1] in Rec.709: the renderer clamps it."),
     out_of_gamut),
):
    rule(*_args)(_check)
