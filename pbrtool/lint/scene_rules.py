"""Lint for scene files: the schema, files that are missing, materials that are not usable or
not plausible, and environments whose dynamic range overflows the half floats the scene asks for."""

from __future__ import annotations

from pathlib import Path

from pbrtool.lint.registry import Hit, rule, schema_rule

__all__ = ["is_scene", "scene_hits", "SCENE_RULES"]

@rule("PBR304", "below-baked-range", "warning", "A material reads prefiltered levels the scene's last bake did not compute.")
def _below_baked_range(material, context):
    return ()  # a scene rule: checked in scene_hits, never on a material alone


SCENE_RULES = {
    "scene-schema": schema_rule("PBR300", "scene-schema", "A scene value of the wrong type or out of range."),
    "missing-file": schema_rule("PBR301", "missing-file", "A scene names a file that does not exist."),
    "unusable-material": schema_rule("PBR302", "unusable-material", "A scene's material has schema errors."),
    "below-baked-range": None,  # filled below (a lint rule, not a schema rule)
    "half-overflow": schema_rule("PBR303", "half-overflow", "The environment exceeds 65504 and the scene asks for half floats."),
}


def is_scene(value) -> bool:
    return isinstance(value, dict) and ("environment" in value or "materials" in value)


def scene_hits(path: str, document, material_lint) -> list[tuple[str, Hit, str | None]]:
    """(rule key, hit, severity override) for a scene document; `material_lint(bytes)` lints a
    material file's contents and returns its findings."""
    from pydantic import ValidationError

    from pbrtool.ibl.procedural import PRESETS
    from pbrtool.scene.schema import Scene

    out = []
    try:
        scene = Scene.model_validate(document.value)
    except ValidationError as error:
        for item in error.errors():
            pointer = "/" + "/".join(str(p) for p in item["loc"] if not str(p).startswith(("str", "Material")))
            out.append(("scene-schema", Hit(pointer, f"{pointer}: {item['msg']}", "see the scene format in the README"), None))
        return out
    folder = Path(path).parent if path != "-" else Path.cwd()
    env = scene.environment.path
    env_file = folder / env
    if not env_file.exists() and env not in PRESETS:
        out.append(("missing-file", Hit("/environment/path", f"environment {env!r} not found (looked for {env_file})",
                                        f"give a file relative to the scene, or a preset: {', '.join(PRESETS)}"), None))
    elif env_file.exists() and scene.half:
        from pbrtool.io.environments import EnvironmentFileError, read_environment

        try:
            peak = float(read_environment(env_file).image.max())
        except EnvironmentFileError as problem:
            out.append(("missing-file", Hit("/environment/path", str(problem), "fix or replace the environment"), None))
            peak = 0.0
        if peak > 65504:
            out.append(("half-overflow", Hit("/half", f"the environment peaks at {peak:.4g}, above the half-float "
                                             "maximum 65504; its mirror level would be clamped",
                                             "set \"half\": false (float32 holds a sun)"), None))
    out.extend(_baked_range_hits(folder, scene))
    for index, entry in enumerate(scene.materials):
        if not isinstance(entry, str):
            continue
        file = folder / entry
        if not file.exists():
            out.append(("missing-file", Hit(f"/materials/{index}", f"material {entry!r} not found (looked for {file})",
                                            "fix the path (relative to the scene file)"), None))
            continue
        findings = material_lint(file.read_bytes())
        errors = [f for f in findings if f.severity == "error"]
        if errors:
            first = errors[0]
            out.append(("unusable-material", Hit(f"/materials/{index}",
                                                 f"material {entry!r} has {len(errors)} errors (first: {first.rule} "
                                                 f"at {first.line}:{first.column}: {first.message})",
                                                 f"run pbrtool lint {file}"), None))
    return out


from pbrtool.lint.registry import RULES as _RULES  # noqa: E402

SCENE_RULES["below-baked-range"] = _RULES["PBR304"]


def _baked_range_hits(folder: Path, scene) -> list:
    """Materials whose roughness reads prefiltered levels outside those the output folder's last
    bake computed (its manifest): the bake is stale for them."""
    import json

    from pbrtool.material.derived import environment_lobes
    from pbrtool.material.loading import MaterialError, load_material
    from pbrtool.ibl.prefilter import levels_read
    from pbrtool.scene.plan import LEVELS

    manifest = folder / scene.output / "manifest.json"
    try:
        outputs = json.loads(manifest.read_text())["outputs"]
        computed = set(next(o for o in outputs if o["kind"] == "prefilter")["parameters"]["computed"])
    except (OSError, ValueError, KeyError, StopIteration, TypeError):
        return []
    hits = []
    for index, entry in enumerate(scene.materials):
        try:
            material = load_material((folder / entry).read_bytes()).material if isinstance(entry, str) else entry
        except (OSError, MaterialError):
            continue
        for lobe, roughness in environment_lobes(material):
            missing = sorted(levels_read(roughness, LEVELS) - computed)
            if missing:
                hits.append(("below-baked-range", Hit(
                    f"/materials/{index}",
                    f"{lobe} roughness {roughness:g} reads prefiltered levels {missing}, which the last bake "
                    f"({manifest}) did not compute (it has {sorted(computed)})",
                    "run pbrtool bake on the scene again"), None))
    return hits
