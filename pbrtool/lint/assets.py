"""Linting what carries textures: pbrtool materials with texture paths, and glTF assets (.gltf,
.glb) through gltfio's mapping (pbrtool.material.gltf_mapping), texel by texel.

A glTF material is checked as the pbrtool material gltfio makes of it: the same schema and
rules, each finding pointing at the glTF property it came from. Where a texture multiplies a
factor, the constant rules on that factor give way to the texel rules on the product.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from pbrtool.colour_science import colour, start_import
from pbrtool.io.gltf import GltfAsset, GltfError, read_gltf, texture_texels
from pbrtool.io.images import read_texture
from pbrtool.lint.config import LintConfig
from pbrtool.lint.findings import FileReport, Finding
from pbrtool.lint.registry import RULES, Context
from pbrtool.lint.rules import SCHEMA_RULES
from pbrtool.lint.texel_rules import ASSET_RULES, TEXEL_RULE_MASKS, TexelSubject
from pbrtool.lint.texels import TexelInputs, heatmaps, texel_counts
from pbrtool.material.derived import ROUGHNESS_CLAMP
from pbrtool.material.gltf_mapping import GltfMaterial, map_materials
from pbrtool.material.loading import LoadedMaterial, MaterialError, load_material
from pbrtool.material.schema import TEXTURE_PROPERTIES, Material

__all__ = ["lint_gltf", "lint_material_textures", "preload"]


def preload() -> None:
    """colour-science, imported now (the rest of the texture stack is this module's imports)."""
    colour()

# constant rules a texture overrides: (rule, pointer) -> the texture properties that make it per texel
_TEXTURED = {
    ("PBR201", "baseColor"): ("baseColorTexture", "metallicRoughnessTexture"),
    ("PBR202", "baseColor"): ("baseColorTexture", "metallicRoughnessTexture"),
    ("PBR203", "metallic"): ("metallicRoughnessTexture",),
    ("PBR205", "roughness"): ("metallicRoughnessTexture",),
}


class _TextureProblem(Exception):
    pass


def _texture_from_file(path: Path) -> np.ndarray:
    try:
        return read_texture(path)
    except OSError as error:
        raise _TextureProblem(f"{path}: {error.strerror or error}") from None


def _texture_from_gltf(asset: GltfAsset, texture: int) -> np.ndarray:
    try:
        return texture_texels(asset, texture)
    except GltfError as error:
        raise _TextureProblem(error.reason) from None


def _image_extension(asset: GltfAsset, texture) -> str | None:
    """The extension a texture's only image source comes from (KHR_texture_basisu,
    EXT_texture_webp, ...), where it has no core PNG or JPEG source."""
    textures = asset.json.get("textures", [])
    entry = textures[texture] if isinstance(texture, int) and 0 <= texture < len(textures) else None
    if not isinstance(entry, dict) or isinstance(entry.get("source"), int):
        return None
    extensions = entry.get("extensions")
    return next(iter(extensions)) if isinstance(extensions, dict) and extensions else None


def _finding(item, config: LintConfig, position, pointer: str, message: str, fix: str, counts=None) -> Finding:
    line, column = position(pointer)
    return Finding(item.id, item.name, config.severity_of(item) if not item.is_schema else "error", pointer, line,
                   column, message, fix, counts)


def _texel_findings(report: FileReport, inputs: TexelInputs, pointers: dict, position, config: LintConfig,
                    label: str) -> None:
    clamp = ROUGHNESS_CLAMP[config.target]
    counts = texel_counts(inputs, config.profile, clamp)
    subject = TexelSubject(counts, pointers, config.texel_tolerance, clamp)
    context = Context(profile=config.profile, target=config.target)
    for rule_id, mask in TEXEL_RULE_MASKS.items():
        item = RULES[rule_id]
        if not config.enabled(item):
            continue
        for hit in item.check(subject, context):
            x0, y0, x1, y1, _ = counts.region(mask)
            numbers = {"texels": counts.count(mask), "covered": counts.covered,
                       "share": round(counts.share(mask), 6), "region": [x0, y0, x1, y1]}
            report.findings.append(_finding(item, config, position, hit.pointer, hit.message, hit.fix, numbers))
    if config.heatmaps:
        for texture, image in heatmaps(inputs, counts).items():
            report.heatmaps.append((f"{label}_{texture.removesuffix('Texture')}", image))


def _drop_textured(report: FileReport, textured: set[str], pointer_of) -> None:
    """Remove constant findings on factors that a texture multiplies (the texel rules judge those)."""
    drop = {(rule_id, pointer_of("/" + prop)) for (rule_id, prop), slots in _TEXTURED.items()
            if textured.intersection(slots)}
    report.findings = [f for f in report.findings if (f.rule, f.pointer) not in drop]


def _label(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "material"


def lint_material_textures(path: str, loaded: LoadedMaterial, config: LintConfig, report: FileReport) -> None:
    """The texture rules of a pbrtool material with texture paths (relative to its file)."""
    start_import()  # colour-science loads while the textures are read
    material = loaded.material
    folder = Path.cwd() if path == "-" else Path(path).parent
    position = loaded.document.position
    textures = {}
    for name in TEXTURE_PROPERTIES:
        value = getattr(material, name)
        if value is None:
            continue
        try:
            textures[name] = _texture_from_file(folder / value)
        except _TextureProblem as problem:
            report.findings.append(_finding(ASSET_RULES["unreadable-texture"], config, position, f"/{name}",
                                            f"{name}: {problem}", "give the path of a PNG, JPEG, TIFF or EXR "
                                            "image, relative to the material file"))
    _drop_textured(report, set(textures), lambda p: p)
    if "baseColorTexture" in textures or "metallicRoughnessTexture" in textures:
        inputs = TexelInputs(textures.get("baseColorTexture"), textures.get("metallicRoughnessTexture"),
                             base_factor=material.baseColor.linear(), metallic_factor=material.metallic_factor,
                             roughness_factor=material.roughness, alpha_mode="BLEND",
                             shading_model=material.shadingModel)
        pointers = {k: f"/{k}" for k in ("baseColorTexture", "metallicRoughnessTexture") if k in textures}
        _texel_findings(report, inputs, pointers, position, config, _label(Path(path).stem))


def _schema_findings(report: FileReport, mapped: GltfMaterial, error: MaterialError, asset: GltfAsset,
                     config: LintConfig) -> None:
    for issue in error.issues:
        pointer = mapped.gltf_pointer(issue.pointer)
        report.findings.append(_finding(SCHEMA_RULES[issue.kind], config, asset.document.position, pointer,
                                        f"{mapped.name}: {issue.message}", issue.fix))


def _material_rules(report: FileReport, mapped: GltfMaterial, material: Material, asset: GltfAsset,
                    config: LintConfig) -> None:
    context = Context(profile=config.profile, target=config.target)
    for item in RULES.values():
        if item.kind != "material" or not config.enabled(item):
            continue
        for hit in item.check(material, context):
            pointer = mapped.gltf_pointer(hit.pointer)
            report.findings.append(_finding(item, config, asset.document.position, pointer,
                                            f"{mapped.name}: {hit.message}", hit.fix))


def _gltf_textures(report: FileReport, mapped: GltfMaterial, material: Material, asset: GltfAsset,
                   config: LintConfig) -> None:
    textures = {}
    for slot in (*TEXTURE_PROPERTIES, "emissiveTexture"):
        ref = mapped.textures.get(slot)
        if ref is None:
            continue
        extension = _image_extension(asset, ref.texture)
        if extension is not None:  # KTX2 (Basis Universal) or WebP: a valid asset, its texels unread here
            item = ASSET_RULES["unsupported-extension"]
            if config.enabled(item):
                report.findings.append(_finding(item, config, asset.document.position, ref.pointer,
                                                f"{mapped.name}: {slot} is a {extension} image, which pbrtool "
                                                "does not decode: its texels were not checked",
                                                "check a PNG or JPEG export of the texture"))
            continue
        try:
            textures[slot] = _texture_from_gltf(asset, ref.texture)
        except _TextureProblem as problem:
            report.findings.append(_finding(ASSET_RULES["unreadable-texture"], config, asset.document.position,
                                            ref.pointer, f"{mapped.name}: {slot} {ref.texture}: {problem}",
                                            "embed or link a PNG or JPEG image"))
    _drop_textured(report, set(textures), mapped.gltf_pointer)
    if "baseColorTexture" in textures or "metallicRoughnessTexture" in textures:
        inputs = TexelInputs(textures.get("baseColorTexture"), textures.get("metallicRoughnessTexture"),
                             base_factor=material.baseColor.linear(), alpha_factor=mapped.base_alpha,
                             metallic_factor=material.metallic, roughness_factor=material.roughness,
                             alpha_mode=mapped.alpha_mode, alpha_cutoff=mapped.alpha_cutoff,
                             shading_model=material.shadingModel)
        pointers = {k: mapped.textures[k].pointer for k in ("baseColorTexture", "metallicRoughnessTexture")
                    if k in textures}
        _texel_findings(report, inputs, pointers, asset.document.position, config,
                        f"{_label(Path(report.path).stem)}_{mapped.index}_{_label(mapped.name)}")


def lint_gltf(path: str, config: LintConfig) -> FileReport:
    """Every material of a glTF asset, and its textures."""
    report = FileReport(path)
    start_import()  # colour-science loads while the asset is read
    try:
        asset = read_gltf(path)
    except GltfError as error:
        report.findings.append(Finding("PBR107", "invalid-gltf", "error", "", error.line, error.column, error.reason,
                                       "export the asset again as glTF 2.0"))
        return report
    for mapped in map_materials(asset.json):
        for pointer, message in mapped.problems:
            report.findings.append(_finding(ASSET_RULES["invalid-gltf"], config, asset.document.position, pointer,
                                            message, "see the glTF 2.0 specification, section 5.19 (material)"))
        if not mapped.values:
            continue
        try:
            material = load_material(json.dumps(mapped.values)).material
        except MaterialError as error:
            _schema_findings(report, mapped, error, asset, config)
            continue
        _material_rules(report, mapped, material, asset, config)
        item = ASSET_RULES["unsupported-extension"]
        if config.enabled(item):
            for extension, pointer in mapped.unsupported:
                report.findings.append(_finding(item, config, asset.document.position, pointer,
                                                f"{mapped.name}: {extension} is not in pbrtool's material model, "
                                                "so it was not checked", "check it in a viewer that supports it"))
        _gltf_textures(report, mapped, material, asset, config)
    report.findings.sort(key=lambda f: (f.line, f.column, f.rule))
    return report
