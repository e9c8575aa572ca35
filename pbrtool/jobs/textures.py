"""Job helpers: the materials a preview draws, with their textures, from pbrtool files and glTF
assets (.gltf, .glb; every material, or those named)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from pbrtool.errors import InputError, UsageError
from pbrtool.io.files import read_input
from pbrtool.io.gltf import GltfError, is_gltf_path, read_gltf, texture_texels
from pbrtool.io.images import read_texture
from pbrtool.material.gltf_mapping import map_materials
from pbrtool.material.loading import MaterialError, load_material
from pbrtool.material.schema import Material
from pbrtool.render.textured import SphereTextures, linear_texels

__all__ = ["SphereSource", "load_sphere_sources", "read_material_file"]

SphereSource = tuple[str, Material, SphereTextures | None]  # label, material, textures


# texture property -> (SphereTextures field, sRGB-encoded?)
SLOTS = {"baseColorTexture": ("base", True), "metallicRoughnessTexture": ("metallic_roughness", False),
         "normalTexture": ("normal", False)}


def read_material_file(path: str) -> tuple[str, Material]:
    """(name, material) of a pbrtool material file; InputError naming the file and its problems."""
    try:
        material = load_material(read_input(path)).material
    except MaterialError as problem:
        details = "; ".join(f"{i.line}:{i.column} {i.message}" for i in problem.issues)
        raise InputError(f"{path}: not a usable material ({details}); run pbrtool lint {path}") from None
    except OSError as problem:
        raise InputError(f"{path}: cannot read it: {problem.strerror or problem}") from None
    return (Path(path).stem if path != "-" else "stdin"), material


def _json_source(path: str) -> SphereSource:
    name, material = read_material_file(path)
    folder = Path.cwd() if path == "-" else Path(path).parent
    textures = None
    for key, (slot, srgb) in SLOTS.items():
        value = getattr(material, key)
        if value is None:
            continue
        try:
            texels = read_texture(folder / value)
        except OSError as error:
            raise InputError(f"{path}: {key} {folder / value}: {error.strerror or error}") from None
        textures = textures or SphereTextures()
        setattr(textures, slot, linear_texels(texels, srgb))
    return name, material, textures


def _gltf_sources(path: str, wanted: set[str], found: set[str]) -> list[SphereSource]:
    try:
        asset = read_gltf(path)
    except GltfError as error:
        raise InputError(str(error)) from None
    out = []
    for mapped in map_materials(asset.json):
        if wanted and not {mapped.name, str(mapped.index)} & wanted:
            continue
        found.update({mapped.name, str(mapped.index)} & wanted)
        try:
            material = load_material(json.dumps(mapped.values)).material
        except MaterialError as problem:
            details = "; ".join(f"{mapped.gltf_pointer(i.pointer)}: {i.message}" for i in problem.issues)
            raise InputError(f"{path}: material {mapped.name!r} is not usable ({details}); run pbrtool lint "
                             f"{path}") from None
        textures = None
        for key, (slot, srgb) in SLOTS.items():
            ref = mapped.textures.get(key)
            if ref is None:
                continue
            textures = textures or SphereTextures()
            try:
                setattr(textures, slot, linear_texels(texture_texels(asset, ref.texture), srgb))
            except GltfError as error:
                raise InputError(f"{error} ({mapped.name}'s {key})") from None
            if key == "normalTexture":
                textures.normal_scale = ref.scale
        out.append((mapped.name, material, textures))
    return out


def load_sphere_sources(paths: Sequence[Path | str], names: Sequence[str] = ()) -> list[SphereSource]:
    """Each material of the files in order, with its textures; `names` picks glTF materials
    (by name or index; UsageError for a name no asset has)."""
    wanted, found, sources = set(names), set(), []
    for path in map(str, paths):
        if path != "-" and is_gltf_path(path):
            sources.extend(_gltf_sources(path, wanted, found))
        else:
            sources.append(_json_source(path))
    missing = wanted - found
    if missing:
        raise UsageError(f"no glTF material named {', '.join(sorted(map(repr, missing)))} in the files given",
                         option="--material")
    return sources
