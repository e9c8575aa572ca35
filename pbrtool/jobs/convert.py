"""Job: convert a material between pbrtool's JSON and glTF 2.0 (one material on a sphere).

pbrtool JSON -> .gltf / .glb: the material through the inverse of gltfio's mapping
(pbrtool.material.gltf_mapping.to_gltf_material) on a UV sphere any glTF viewer opens; a .gltf
links the textures by relative path, a .glb embeds them. glTF -> pbrtool JSON: the material
gltfio makes of one glTF material (--material NAME or index when the asset has several); its
textures are linked where they are files, and written beside the JSON where they are embedded.

What the formats do not share is said, not dropped in silence: glTF has no anisotropy
direction, cloth model or ambient occlusion constant; pbrtool has no transmission, volume or
f90 below 1.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote

from pbrtool.errors import InputError, UsageError
from pbrtool.io.files import atomic_path, read_input, write_text_atomic
from pbrtool.io.gltf import GltfAsset, GltfError, is_gltf_path, read_gltf, write_sphere_gltf
from pbrtool.material.gltf_mapping import GltfMaterial, map_materials, to_gltf_material
from pbrtool.material.loading import MaterialError, load_material
from pbrtool.material.schema import TEXTURE_PROPERTIES, Material

__all__ = ["convert", "ConvertResult"]

# pbrtool properties glTF cannot hold (a note each when set)
_GLTF_LACKS = {
    "anisotropy": "glTF's KHR_materials_anisotropy is not mapped by gltfio",
    "anisotropyDirection": "glTF's KHR_materials_anisotropy is not mapped by gltfio",
    "ambientOcclusion": "glTF has occlusion only as a texture",
    "description": "glTF materials have no description (it went to extras)",
}


@dataclass
class ConvertResult:
    output: Path
    written: list[Path] = field(default_factory=list)  # the output and any textures written beside it
    notes: list[str] = field(default_factory=list)  # what the target format could not hold


def _relative(file: Path, folder: Path) -> str:
    return Path(os.path.relpath(file.resolve(), folder.resolve())).as_posix()


def _from_json(source: Path, output: Path, result: ConvertResult) -> None:
    try:
        material = load_material(read_input(str(source))).material
    except MaterialError as error:
        raise InputError(f"{source}: cannot convert: " + "; ".join(f"{i.pointer or '/'}: {i.message}"
                                                                    for i in error.issues)) from None
    except OSError as error:
        raise InputError(f"{source}: cannot read it: {error.strerror or error}") from None
    if material.shadingModel == "cloth":
        raise InputError(f"{source}: a cloth material has no glTF form (gltfio has no cloth model); "
                         "use shadingModel 'lit' with a sheenColor")
    textures, images = {}, []
    for name in TEXTURE_PROPERTIES:
        value = getattr(material, name)
        if value is not None:
            file = source.parent / value
            if not file.is_file():
                raise InputError(f"{source}: {name} {value!r} is not a file (paths are relative to the material)")
            textures[name] = len(images)
            images.append((file, _relative(file, output.parent)))
    gltf_material, extensions = to_gltf_material(material, textures)
    if material.description:
        gltf_material["extras"] = {"description": material.description}
    for name, why in _GLTF_LACKS.items():
        if name != "description" and material.is_set(name):
            result.notes.append(f"{name} was not converted: {why}")
    if material.shadingModel == "unlit" and max(material.emissive) > 0:
        result.notes.append("emissive was not converted: glTF's KHR_materials_unlit draws the base colour alone")
    try:
        write_sphere_gltf(output, gltf_material, images, extensions)
    except GltfError as error:
        raise InputError(str(error)) from None
    result.written.append(output)


def _pick(asset: GltfAsset, materials: list[GltfMaterial], wanted: str | None) -> GltfMaterial:
    if not materials:
        raise InputError(f"{asset.path}: the asset has no materials")
    if wanted is None:
        if len(materials) > 1:
            names = ", ".join(repr(m.name) for m in materials)
            raise UsageError(f"{asset.path} has {len(materials)} materials ({names}); choose one with --material")
        return materials[0]
    for material in materials:
        if wanted in (material.name, str(material.index)):
            return material
    raise UsageError(f"{asset.path} has no material {wanted!r}; its materials: "
                     + ", ".join(repr(m.name) for m in materials), option="--material")


def _texture_file(asset: GltfAsset, mapped: GltfMaterial, slot: str, output: Path, result: ConvertResult) -> str:
    """A texture as a path relative to the output: the image file itself where the asset links
    one, else its bytes written beside the output."""
    ref = mapped.textures[slot]
    image_index = asset.texture_image(ref.texture)
    image = asset.json["images"][image_index]
    uri = image.get("uri", "") if isinstance(image, dict) else ""
    if uri and not uri.startswith("data:"):
        return _relative(asset.path.parent / unquote(uri), output.parent)
    data, suffix = asset.image_bytes(image_index)
    target = output.with_name(f"{output.stem}_{slot.removesuffix('Texture')}{suffix}")
    with atomic_path(target) as temporary:
        temporary.write_bytes(data)
    result.written.append(target)
    return target.name


def _from_gltf(source: Path, output: Path, wanted: str | None, result: ConvertResult) -> None:
    try:
        asset = read_gltf(source)
    except GltfError as error:
        raise InputError(str(error)) from None
    mapped = _pick(asset, map_materials(asset.json), wanted)
    if mapped.problems:
        raise InputError(f"{source}: material {mapped.name!r}: " + "; ".join(f"{p}: {m}" for p, m in mapped.problems))
    values = dict(mapped.values)
    try:
        Material.model_validate(values)
    except ValueError:
        try:
            load_material(json.dumps(values))
        except MaterialError as error:
            raise InputError(f"{source}: material {mapped.name!r} cannot be converted: " + "; ".join(
                f"{mapped.gltf_pointer(i.pointer)}: {i.message}" for i in error.issues)) from None
    for slot in TEXTURE_PROPERTIES:
        if slot in mapped.textures:
            try:
                values[slot] = _texture_file(asset, mapped, slot, output, result)
            except GltfError as error:
                raise InputError(str(error)) from None
    for slot in ("emissiveTexture", "occlusionTexture"):
        if slot in mapped.textures:
            result.notes.append(f"{slot} was not converted: pbrtool materials have no {slot}")
    for extension, _ in mapped.unsupported:
        result.notes.append(f"{extension} was not converted: pbrtool's model does not have it")
    if mapped.specular is not None and mapped.specular[1] < 1.0:
        result.notes.append(f"KHR_materials_specular's f90 {mapped.specular[1]:.3f} became 1 (pbrtool's model); its "
                            "f0 became reflectance")
    write_text_atomic(output, json.dumps(values, indent=2) + "\n")
    result.written.insert(0, output)


def convert(source: str | Path, output: str | Path, material: str | None = None) -> ConvertResult:
    """Convert `source` (pbrtool JSON, .gltf or .glb) to `output` (the other kind, by suffix)."""
    source, output = Path(source), Path(output)
    if source.resolve() == output.resolve():
        raise UsageError(f"{output} is the file being converted; write elsewhere", option="-o")
    result = ConvertResult(output)
    if is_gltf_path(source):
        if output.suffix.lower() != ".json":
            raise UsageError(f"{output}: a glTF asset converts to a pbrtool material: name a .json output",
                             option="-o")
        _from_gltf(source, output, material, result)
    else:
        if not is_gltf_path(output):
            raise UsageError(f"{output}: a pbrtool material converts to glTF: name a .gltf or .glb output",
                             option="-o")
        if material is not None:
            raise UsageError("--material chooses among a glTF asset's materials; the source is one material",
                             option="--material")
        _from_json(source, output, result)
    return result
