"""glTF 2.0 materials to and from pbrtool's material model, as Filament's gltfio maps them
(libs/gltfio MaterialGenerator and its shader templates; DESIGN.md "glTF materials").

    baseColor  = baseColorFactor.rgb (linear) x baseColorTexture (sRGB-decoded)
    metallic   = metallicFactor (default 1) x metallicRoughnessTexture.b
    roughness  = roughnessFactor (default 1) x metallicRoughnessTexture.g
    emissive   = emissiveFactor x emissiveTexture x KHR_materials_emissive_strength.emissiveStrength
    occlusion  = 1 + occlusionTexture.strength (occlusionTexture.r - 1)
    ior        = KHR_materials_ior.ior
    KHR_materials_specular (factor s, color c; f0_ior from the ior, 0.04 at 1.5):
        f0 = baseColor m + min(f0_ior c, 1) s (1 - m),  f90 = m + s (1 - m)
      pbrtool's model has one dielectric f0 and f90 = 1: the mapping keeps the dielectric f0's
      mean as `reflectance` (f0 = 0.16 r^2) and reports f0 and f90 as gltfio computes them.
    KHR_materials_clearcoat: clearCoat = clearcoatFactor, clearCoatRoughness = clearcoatRoughnessFactor
    KHR_materials_sheen: sheenColor = sheenColorFactor (linear), sheenRoughness = sheenRoughnessFactor
    KHR_materials_unlit: shadingModel "unlit"

Extensions with no place in pbrtool's model (transmission, volume, iridescence, anisotropy,
dispersion, ...) are listed, so that lint can say they were not checked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pbrtool.material.derived import f0_to_ior, f0_to_reflectance, ior_to_f0, reflectance_to_f0
from pbrtool.material.schema import Material

__all__ = ["GltfMaterial", "TextureRef", "map_materials", "to_gltf_material", "MAPPED_EXTENSIONS", "TEXTURE_SLOTS"]

MAPPED_EXTENSIONS = ("KHR_materials_ior", "KHR_materials_specular", "KHR_materials_clearcoat", "KHR_materials_sheen",
                     "KHR_materials_emissive_strength", "KHR_materials_unlit")
# pbrtool texture property -> (where the glTF material keeps it)
TEXTURE_SLOTS = {
    "baseColorTexture": ("pbrMetallicRoughness", "baseColorTexture"),
    "metallicRoughnessTexture": ("pbrMetallicRoughness", "metallicRoughnessTexture"),
    "normalTexture": (None, "normalTexture"),
    "emissiveTexture": (None, "emissiveTexture"),
    "occlusionTexture": (None, "occlusionTexture"),
}


@dataclass(frozen=True)
class TextureRef:
    texture: int  # index into the document's textures
    pointer: str  # JSON pointer of the textureInfo object
    tex_coord: int = 0
    scale: float = 1.0  # normalTexture.scale / occlusionTexture.strength


@dataclass
class GltfMaterial:
    """One glTF material in pbrtool's terms."""

    index: int
    name: str
    values: dict  # a pbrtool material document (only what the glTF gives, plus glTF's defaults that differ)
    pointers: dict[str, str]  # pbrtool property -> the glTF JSON pointer it came from
    textures: dict[str, TextureRef] = field(default_factory=dict)
    unsupported: list[tuple[str, str]] = field(default_factory=list)  # (extension, pointer)
    specular: tuple[tuple[float, float, float], float] | None = None  # gltfio's (f0, f90), with the extension
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5
    base_alpha: float = 1.0
    problems: list[tuple[str, str]] = field(default_factory=list)  # (pointer, message): malformed glTF

    @property
    def pointer(self) -> str:
        return f"/materials/{self.index}"

    def gltf_pointer(self, pbrtool_pointer: str) -> str:
        """A pbrtool pointer ('/baseColor', '/anisotropyDirection/2') in glTF terms."""
        head, _, rest = pbrtool_pointer.lstrip("/").partition("/")
        if rest == "linear" or rest.startswith("linear/"):  # the mapping's color form: glTF's factor itself
            rest = rest.removeprefix("linear").lstrip("/")
        base = self.pointers.get(head, self.pointer)
        return base + ("/" + rest if rest and base != self.pointer else "")


def _dict(value) -> dict:
    return value if isinstance(value, dict) else {}


def _number(value, default):
    return value if isinstance(value, (int, float)) and not isinstance(value, bool) else default


def _texture(material: GltfMaterial, info, pointer: str) -> None:
    if info is None:
        return
    if not isinstance(info, dict) or not isinstance(info.get("index"), int) or isinstance(info.get("index"), bool):
        material.problems.append((pointer, "a textureInfo needs an integer \"index\""))
        return
    key = pointer.rsplit("/", 1)[-1]
    scale = _number(info.get("scale", info.get("strength", 1.0)), 1.0)
    if key == "occlusionTexture" and not 0.0 <= scale <= 1.0:
        material.problems.append((pointer + "/strength", f"occlusionTexture.strength is {scale:g}; glTF keeps it "
                                                         "in [0, 1] (gltfio: occlusion = 1 + strength (texel - 1))"))
    material.textures[key] = TextureRef(info["index"], pointer, int(_number(info.get("texCoord", 0), 0)), float(scale))


def _color(values, count: int):
    if isinstance(values, list) and len(values) == count:
        return values[:3]
    return values  # the schema reports what is wrong with it


def _map_extensions(out: GltfMaterial, extensions: dict, base: str) -> None:
    values, pointers = out.values, out.pointers
    for name in extensions:
        if name not in MAPPED_EXTENSIONS:
            out.unsupported.append((name, f"{base}/extensions/{name}"))
    if "KHR_materials_unlit" in extensions:
        values["shadingModel"] = "unlit"
    ior_ext = _dict(extensions.get("KHR_materials_ior"))
    if "ior" in ior_ext:
        values["ior"], pointers["ior"] = ior_ext["ior"], f"{base}/extensions/KHR_materials_ior/ior"
    strength = _dict(extensions.get("KHR_materials_emissive_strength")).get("emissiveStrength")
    if strength is not None and isinstance(values.get("emissive"), list):
        if _number(strength, None) is not None:
            values["emissive"] = [_number(v, 0.0) * strength for v in values["emissive"]]
    coat = _dict(extensions.get("KHR_materials_clearcoat"))
    for key, prop in (("clearcoatFactor", "clearCoat"), ("clearcoatRoughnessFactor", "clearCoatRoughness")):
        if key in coat:
            values[prop], pointers[prop] = coat[key], f"{base}/extensions/KHR_materials_clearcoat/{key}"
    sheen = _dict(extensions.get("KHR_materials_sheen"))
    if "sheenColorFactor" in sheen and sheen["sheenColorFactor"] != [0, 0, 0]:
        values["sheenColor"] = {"linear": sheen["sheenColorFactor"]}
        pointers["sheenColor"] = f"{base}/extensions/KHR_materials_sheen/sheenColorFactor"
    if "sheenRoughnessFactor" in sheen:
        values["sheenRoughness"] = sheen["sheenRoughnessFactor"]
        pointers["sheenRoughness"] = f"{base}/extensions/KHR_materials_sheen/sheenRoughnessFactor"
    if _dict(extensions.get("KHR_materials_specular")) != {}:  # at its defaults it changes nothing
        _map_specular(out, _dict(extensions["KHR_materials_specular"]), f"{base}/extensions/KHR_materials_specular")


def _map_specular(out: GltfMaterial, specular: dict, pointer: str) -> None:
    """gltfio's f0 and f90 (DESIGN.md "glTF materials"), and the dielectric f0's mean as reflectance."""
    factor = _number(specular.get("specularFactor", 1.0), 1.0)
    color = specular.get("specularColorFactor", [1.0, 1.0, 1.0])
    if not (isinstance(color, list) and len(color) == 3 and all(_number(c, None) is not None for c in color)):
        out.problems.append((pointer + "/specularColorFactor", "specularColorFactor is not three numbers"))
        return
    ior = _number(out.values.get("ior", 1.5), 1.5)
    f0_ior = ior_to_f0(ior) if ior >= 1.0 else 0.04
    dielectric = [min(f0_ior * c, 1.0) * factor for c in color]
    metallic = _number(out.values.get("metallic", 1.0), 1.0)
    base = out.values.get("baseColor", {}).get("linear", [1.0] * 3)
    base = [_number(b, 1.0) for b in base] if isinstance(base, list) and len(base) == 3 else [1.0] * 3
    f0 = tuple(b * metallic + d * (1.0 - metallic) for b, d in zip(base, dielectric, strict=True))
    out.specular = (f0, metallic + factor * (1.0 - metallic))
    mean = sum(dielectric) / 3.0
    out.values["reflectance"] = min(f0_to_reflectance(mean), 1.0)
    out.pointers["reflectance"] = pointer
    if "ior" in out.values:  # the specular extension's f0 already holds the ior's: keep one
        out.values.pop("ior")


def _map_one(index: int, entry: dict) -> GltfMaterial:
    base = f"/materials/{index}"
    name = entry.get("name") if isinstance(entry.get("name"), str) and entry.get("name") else f"material {index}"
    out = GltfMaterial(index, name, {"name": entry["name"]} if name == entry.get("name") else {}, {})
    values, pointers = out.values, out.pointers
    pbr = entry.get("pbrMetallicRoughness", {})
    if not isinstance(pbr, dict):
        out.problems.append((f"{base}/pbrMetallicRoughness", "pbrMetallicRoughness is not an object"))
        pbr = {}
    factor = pbr.get("baseColorFactor", [1.0, 1.0, 1.0, 1.0])
    values["baseColor"] = {"linear": _color(factor, 4)}
    pointers["baseColor"] = f"{base}/pbrMetallicRoughness/baseColorFactor"
    if isinstance(factor, list) and len(factor) == 4:
        out.base_alpha = float(_number(factor[3], 1.0))
    for key, prop in (("metallicFactor", "metallic"), ("roughnessFactor", "roughness")):
        values[prop] = pbr.get(key, 1.0)  # glTF's defaults: a rough metal
        pointers[prop] = f"{base}/pbrMetallicRoughness/{key}"
    if "emissiveFactor" in entry and entry["emissiveFactor"] != [0, 0, 0]:
        values["emissive"], pointers["emissive"] = entry["emissiveFactor"], f"{base}/emissiveFactor"
    for slot, (parent, key) in TEXTURE_SLOTS.items():
        holder = pbr if parent else entry
        _texture(out, holder.get(key), f"{base}/{parent + '/' if parent else ''}{key}")
        if key in out.textures and slot != key:
            out.textures[slot] = out.textures.pop(key)
    mode = entry.get("alphaMode", "OPAQUE")
    out.alpha_mode = mode if mode in ("OPAQUE", "MASK", "BLEND") else "OPAQUE"
    out.alpha_cutoff = float(_number(entry.get("alphaCutoff", 0.5), 0.5))
    extensions = entry.get("extensions", {})
    if not isinstance(extensions, dict):
        out.problems.append((f"{base}/extensions", "extensions is not an object"))
        extensions = {}
    _map_extensions(out, extensions, base)
    if values.get("shadingModel") == "unlit":
        # KHR_materials_unlit draws the base colour alone (gltfio's unlit ubershader too): the
        # emissive goes with the lit properties
        for prop in ("metallic", "roughness", "reflectance", "ior", "clearCoat", "clearCoatRoughness",
                     "sheenColor", "sheenRoughness", "emissive"):
            values.pop(prop, None)
    return out


def map_materials(document: dict) -> list[GltfMaterial]:
    """Every material of a glTF document, in order."""
    entries = document.get("materials", [])
    if not isinstance(entries, list):
        return []
    out = []
    for index, entry in enumerate(entries):
        if isinstance(entry, dict):
            out.append(_map_one(index, entry))
        else:
            broken = GltfMaterial(index, f"material {index}", {}, {})
            broken.problems.append((f"/materials/{index}", "a material is a JSON object"))
            out.append(broken)
    return out


def _write_ior(material: Material, extensions: dict) -> None:
    """The dielectric f0 in the form gltfio 1.53 renders (each case measured in Filament, tests/engine):
    - gltfio's ubershaders take KHR_materials_ior only in the materials made for
      KHR_materials_specular: with the ior alone Filament falls back to a material with no specular
      at all. So the ior travels with the specular extension at its defaults (factor 1, colour
      white), which changes nothing in glTF's model: every other viewer reads the same.
    - with KHR_materials_sheen, only the materials made for KHR_materials_specular draw the sheen
      right (28 % darker without), and any KHR_materials_ior aborts the engine ("uniform named ''
      not found"): the f0 goes into specularColorFactor = f0 / 0.04 at glTF's ior 1.5 instead,
      the same f0 in glTF's model (f0 = ((ior - 1)/(ior + 1))^2 specularColor).
    - with KHR_materials_clearcoat, the materials made for KHR_materials_specular draw a coated
      metal 96 % dark, and the others ignore KHR_materials_ior (the base keeps f0 4 %): the ior is
      written alone, for the viewers that read it, and no specular extension."""
    ior = gltf_ior(material)
    if _has_clear_coat(material):
        if ior is not None:
            extensions["KHR_materials_ior"] = {"ior": ior}
    elif material.sheenColor is not None:
        scale = 1.0 if ior is None else ior_to_f0(ior) / ior_to_f0(1.5)
        extensions["KHR_materials_specular"] = {} if ior is None else {"specularColorFactor": [scale] * 3}
    elif ior is not None:
        extensions["KHR_materials_ior"] = {"ior": ior}
        extensions["KHR_materials_specular"] = {}


def _has_clear_coat(material: Material) -> bool:
    """Whether the material is written with KHR_materials_clearcoat."""
    return material.clearCoat > 0 or material.is_set("clearCoat")


def gltf_ior(material: Material) -> float | None:
    """The KHR_materials_ior value of a material (`ior`, or reflectance's f0 = 0.16 r^2 as an IOR,
    gltfio's f0 = ((ior - 1)/(ior + 1))^2), or None where it is glTF's default 1.5 (f0 4 %).
    Reflectance 0.5 is f0 0.04 exactly, whose IOR rounds to 1.4999999999999998: that is 1.5."""
    if material.ior is not None:
        ior = material.ior
    elif material.is_set("reflectance"):
        ior = f0_to_ior(reflectance_to_f0(material.reflectance))  # r <= 1 keeps f0 < 1
    else:
        return None
    return None if math.isclose(ior, 1.5, rel_tol=1e-12) else ior


def to_gltf_material(material: Material, textures: dict[str, int]) -> tuple[dict, list[str]]:
    """A glTF material object (and its extensionsUsed) for a pbrtool material; `textures` maps
    pbrtool texture properties to glTF texture indices. Inverse of the mapping above for every
    property both formats have."""
    out: dict = {}
    if material.name:
        out["name"] = material.name
    pbr = {"baseColorFactor": [*material.baseColor.rec709(), 1.0],
           "metallicFactor": material.metallic_factor, "roughnessFactor": material.roughness}
    extensions: dict = {}
    if material.shadingModel == "unlit":
        extensions["KHR_materials_unlit"] = {}
    _write_ior(material, extensions)
    if _has_clear_coat(material):
        extensions["KHR_materials_clearcoat"] = {"clearcoatFactor": material.clearCoat,
                                                 "clearcoatRoughnessFactor": material.clearCoatRoughness}
    if material.sheenColor is not None:
        extensions["KHR_materials_sheen"] = {"sheenColorFactor": list(material.sheenColor.rec709()),
                                             "sheenRoughnessFactor": material.sheenRoughness}
    # KHR_materials_unlit draws the base colour alone (gltfio's unlit ubershader, as the extension
    # says): an unlit material's emissive has no glTF form
    emissive = list(material.emissive) if material.shadingModel != "unlit" else [0.0, 0.0, 0.0]
    if max(emissive) > 1.0:  # glTF's emissiveFactor is at most 1: the rest goes to the strength
        strength = max(emissive)
        extensions["KHR_materials_emissive_strength"] = {"emissiveStrength": strength}
        emissive = [e / strength for e in emissive]
    if max(emissive) > 0.0:
        out["emissiveFactor"] = emissive
    for slot, index in textures.items():
        parent, key = TEXTURE_SLOTS[slot]
        (pbr if parent else out)[key] = {"index": index}
    out["pbrMetallicRoughness"] = pbr
    if extensions:
        out["extensions"] = extensions
    return out, sorted(extensions)
