"""Running the rules over one material file's bytes."""

from __future__ import annotations

import json

from pbrtool.lint import rules as _rules  # noqa: F401  (registers the rules)
from pbrtool.lint.config import LintConfig
from pbrtool.lint.findings import FileReport, Finding
from pbrtool.lint.registry import RULES, SEVERITIES, Context
from pbrtool.lint.rules import SCHEMA_RULES
from pbrtool.lint.scene_rules import SCENE_RULES, is_scene, scene_hits
from pbrtool.material.jsonpos import JsonSyntaxError, parse_json
from pbrtool.material.loading import MaterialError, load_material
from pbrtool.material.schema import TEXTURE_PROPERTIES

__all__ = ["Finding", "FileReport", "lint_bytes", "lint_asset", "severity_at_least"]


def severity_at_least(severity: str, threshold: str) -> bool:
    """Whether `severity` reaches `threshold` ('never' is reached by nothing)."""
    return threshold != "never" and SEVERITIES.index(severity) >= SEVERITIES.index(threshold)


def _lint_scene(path: str, document, config: LintConfig, report: FileReport) -> FileReport:
    """A scene file: its own rules, and each inline material through the material rules."""
    hits = scene_hits(path, document, lambda data: lint_bytes("material", data, config).findings)
    for key, hit, _ in hits:
        item = SCENE_RULES[key]
        if not config.enabled(item):
            continue
        line, column = document.position(hit.pointer)
        report.findings.append(Finding(item.id, item.name, config.severity_of(item), hit.pointer, line, column,
                                       hit.message, hit.fix))
    schema_failed = any(key == "scene-schema" for key, _, _ in hits)
    for index, entry in enumerate(document.value.get("materials", []) if not schema_failed else []):
        if isinstance(entry, dict):
            inline = lint_bytes(path, json.dumps(entry).encode(), config)  # textures: relative to the scene
            for f in inline.findings:
                pointer = f"/materials/{index}{f.pointer}"
                line, column = document.position(pointer)
                report.findings.append(Finding(f.rule, f.name, f.severity, pointer, line, column, f.message, f.fix,
                                               f.counts))
    report.findings.sort(key=lambda f: (f.line, f.column, f.rule))
    return report


def lint_asset(path: str, config: LintConfig) -> FileReport:
    """Lint a glTF asset (.gltf or .glb): its materials through gltfio's mapping, and its textures."""
    from pbrtool.lint.assets import lint_gltf  # lazy: NumPy, OpenImageIO, pygltflib

    return lint_gltf(path, config)


def preload_assets() -> None:
    """Import what linting textures and glTF assets needs (before forking workers that share it)."""
    from pbrtool.lint.assets import preload  # lazy: NumPy, OpenImageIO, pygltflib

    preload()


def material_textures(path, loaded, config, report):
    from pbrtool.lint.assets import lint_material_textures  # lazy: NumPy, OpenImageIO

    lint_material_textures(path, loaded, config, report)


def lint_bytes(path: str, data: bytes, config: LintConfig) -> FileReport:
    """Lint one file's contents: schema errors if it cannot be loaded, else every enabled rule."""
    report = FileReport(path)
    try:
        document = parse_json(data)
    except JsonSyntaxError:
        document = None
    if document is not None and is_scene(document.value):
        return _lint_scene(path, document, config, report)
    try:
        loaded = load_material(data)
    except MaterialError as error:
        for issue in error.issues:
            item = SCHEMA_RULES[issue.kind]
            report.findings.append(
                Finding(item.id, item.name, "error", issue.pointer, issue.line, issue.column, issue.message, issue.fix)
            )
        return report
    context = Context(profile=config.profile, target=config.target)
    for item in RULES.values():
        if item.kind != "material" or not config.enabled(item):
            continue
        for hit in item.check(loaded.material, context):
            line, column = loaded.document.position(hit.pointer)
            report.findings.append(
                Finding(item.id, item.name, config.severity_of(item), hit.pointer, line, column, hit.message, hit.fix)
            )
    if any(loaded.material.is_set(name) for name in TEXTURE_PROPERTIES):
        material_textures(path, loaded, config, report)
    report.findings.sort(key=lambda f: (f.line, f.column, f.rule))
    return report
