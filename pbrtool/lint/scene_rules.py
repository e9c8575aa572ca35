"""Lint for scene files: the schema, files that are missing, materials that are not usable or
not plausible, and environments whose dynamic range overflows the half floats the scene asks for."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from pydantic import ValidationError

from pbrtool.errors import InputError
from pbrtool.ibl.levels import levels_read
from pbrtool.ibl.presets import PRESET_NAMES
from pbrtool.io.files import read_input
from pbrtool.io.limits import HALF_MAX
from pbrtool.io.manifest import read_manifest
from pbrtool.lazy import environment_reader
from pbrtool.lint.registry import RULES, Hit, rule, schema_rule
from pbrtool.material.derived import environment_lobes
from pbrtool.material.loading import MaterialError, load_material
from pbrtool.scene.plan import LEVELS

if TYPE_CHECKING:
    from pbrtool.scene.schema import Scene

__all__ = ["is_scene", "scene_hits", "SCENE_RULES"]



@rule(
    "PBR304",
    "below-baked-range",
    "warning",
    "A material reads prefiltered levels the scene's last bake did not compute.",
)
def _below_baked_range(material, context):
    return ()  # a scene rule: checked in scene_hits, never on a material alone


SCENE_RULES = {
    "scene-schema": schema_rule("PBR300", "scene-schema", "A scene value of the wrong type or out of range."),
    "missing-file": schema_rule("PBR301", "missing-file", "A scene names a file that does not exist."),
    "unusable-material": schema_rule("PBR302", "unusable-material", "A scene's material has schema errors."),
    "below-baked-range": RULES["PBR304"],
    "half-overflow": schema_rule(
        "PBR303", "half-overflow", "The environment exceeds 65504 and the scene asks for half floats."
    ),
    "unsafe-output": schema_rule(
        "PBR305", "unsafe-output", "An output folder the bake would wreck: a root, home, the scene's folder, or one "
        "holding an input under an output's name."
    ),
}


def is_scene(value) -> bool:
    return isinstance(value, dict) and ("environment" in value or "materials" in value)


def _schema_hits(error: ValidationError) -> list:
    from pbrtool.scene.schema import error_message, error_pointer

    out = []
    for item in error.errors():
        pointer = error_pointer(item["loc"])
        out.append(
            ("scene-schema", Hit(pointer, f"{pointer}: {error_message(item)}", "see the scene format in the README"),
             None)
        )
    return out


def _environment_hits(folder: Path, scene: Scene) -> list:
    env = scene.environment.path
    env_file = folder / env
    if not env_file.exists() and env not in PRESET_NAMES:
        return [
            (
                "missing-file",
                Hit(
                    "/environment/path",
                    f"environment {env!r} not found (looked for {env_file})",
                    f"give a file relative to the scene, or a preset: {', '.join(PRESET_NAMES)}",
                ),
                None,
            )
        ]
    if env_file.exists() and not env_file.is_file():
        what = "a folder" if env_file.is_dir() else "a device, FIFO or socket"
        return [("missing-file", Hit("/environment/path", f"environment {env!r} is {what}, not an image file",
                                     "give an OpenEXR or Radiance HDR file relative to the scene, or a preset"), None)]
    if not (env_file.exists() and scene.half):
        return []
    try:
        peak = float(environment_reader()(env_file).image.max())
    except InputError as problem:
        return [("missing-file", Hit("/environment/path", str(problem), "fix or replace the environment"), None)]
    if peak <= HALF_MAX:
        return []
    return [
        (
            "half-overflow",
            Hit(
                "/half",
                f"the environment peaks at {peak:.4g}, above the half-float "
                "maximum 65504; its mirror level would be clamped",
                "set \"half\": false (float32 holds a sun)",
            ),
            None,
        )
    ]


def _material_file_hits(folder: Path, scene: Scene, material_lint) -> list:
    out = []
    for index, entry in enumerate(scene.materials):
        if not isinstance(entry, str):
            continue
        file = folder / entry
        if not file.exists():
            out.append(
                (
                    "missing-file",
                    Hit(
                        f"/materials/{index}",
                        f"material {entry!r} not found (looked for {file})",
                        "fix the path (relative to the scene file)",
                    ),
                    None,
                )
            )
            continue
        try:
            data = read_input(str(file))
        except OSError as problem:
            out.append(("missing-file", Hit(f"/materials/{index}", f"material {entry!r} cannot be read ({file}: "
                                            f"{problem.strerror or problem})", "name a material JSON file"), None))
            continue
        errors = [f for f in material_lint(data) if f.severity == "error"]
        if errors:
            first = errors[0]
            out.append(
                (
                    "unusable-material",
                    Hit(
                        f"/materials/{index}",
                        f"material {entry!r} has {len(errors)} errors (first: {first.rule} "
                        f"at {first.line}:{first.column}: {first.message})",
                        f"run pbrtool lint {file}",
                    ),
                    None,
                )
            )
    return out


def scene_hits(path: str, document, material_lint) -> list[tuple[str, Hit, str | None]]:
    """(rule key, hit, severity override) for a scene document; `material_lint(bytes)` lints a
    material file's contents and returns its findings."""
    # lazy: the scene models and loading are for scene files; `pbrtool lint` of materials never loads them
    from pbrtool.scene.loading import output_problem
    from pbrtool.scene.schema import Scene

    try:
        scene = Scene.model_validate(document.value)
    except ValidationError as error:
        return _schema_hits(error)
    folder = Path(path).parent if path != "-" else Path.cwd()
    # outside the scene's tree is allowed here: `bake --allow-outside` may be how the scene is baked
    problem = output_problem(folder / "scene.json" if path == "-" else Path(path), scene, allow_outside=True)
    unsafe = [] if problem is None else [("unsafe-output", Hit(problem[0] or "/output", problem[1],
                                                                "give the scene an output folder of its own"), None)]
    return (
        unsafe
        + _environment_hits(folder, scene)
        + _baked_range_hits(folder, scene)
        + _material_file_hits(folder, scene, material_lint)
    )


def _computed_levels(folder: Path, scene: Scene) -> set[int] | None:
    manifest = read_manifest(folder / scene.output)
    try:
        return set(next(o for o in manifest["outputs"] if o["kind"] == "prefilter")["parameters"]["computed"])
    except (KeyError, StopIteration, TypeError):
        return None


def _baked_range_hits(folder: Path, scene: Scene) -> list:
    """Materials whose roughness reads prefiltered levels outside those the output folder's last
    bake computed (its manifest): the bake is stale for them."""
    computed = _computed_levels(folder, scene)
    if computed is None:
        return []
    manifest = folder / scene.output / "manifest.json"
    hits = []
    for index, entry in enumerate(scene.materials):
        try:
            material = load_material((folder / entry).read_bytes()).material if isinstance(entry, str) else entry
        except (OSError, MaterialError):
            continue
        for lobe, roughness in environment_lobes(material):
            missing = sorted(levels_read(roughness, LEVELS) - computed)
            if missing:
                hits.append(
                    (
                        "below-baked-range",
                        Hit(
                            f"/materials/{index}",
                            f"{lobe} roughness {roughness:g} reads prefiltered levels {missing}, which the last bake "
                            f"({manifest}) did not compute (it has {sorted(computed)})",
                            "run pbrtool bake on the scene again",
                        ),
                        None,
                    )
                )
    return hits
