"""The scene bake cache: a content key per step (what the step's output depends on), and which
outputs of the last bake (its manifest) are still up to date."""

from __future__ import annotations

import json
from pathlib import Path

from pbrtool import __version__
from pbrtool.ibl.presets import PRESET_WIDTH
from pbrtool.io.manifest import read_manifest
from pbrtool.scene.loading import LoadedScene, sha256
from pbrtool.scene.plan import Plan, Step

__all__ = ["step_keys", "previous_outputs", "is_up_to_date"]


def _environment_key(loaded: LoadedScene) -> str:
    env_path = loaded.environment_path()
    if env_path is None:
        return f"preset:{loaded.scene.environment.path}:{PRESET_WIDTH}"
    return sha256(env_path.read_bytes())


def step_keys(loaded: LoadedScene, plan: Plan) -> dict[str, str]:
    """Content hash of each step's inputs: pbrtool's version, the environment's bytes, the
    materials, the step's parameters and, for previews, every bake they use."""
    scene = loaded.scene
    base = {"version": __version__, "environment": _environment_key(loaded), "rotation": scene.environment.rotation}
    keys = {}
    for step in plan.steps:
        part = dict(base, kind=step.kind, parameters=step.parameters)
        if step.kind in ("prefilter", "preview"):
            part["materials"] = loaded.material_hashes
        if step.kind == "preview":
            part.update(bakes=dict(keys), sun=scene.sun.model_dump() if scene.sun else None,
                        camera=scene.camera.model_dump())
        keys[step.output] = sha256(json.dumps(part, sort_keys=True).encode())
    return keys


def previous_outputs(folder: Path) -> dict[str, dict]:
    """The last bake's manifest entries by file name (none if there is no usable manifest)."""
    manifest = read_manifest(folder)
    if manifest is None:
        return {}
    try:
        return {entry["file"]: entry for entry in manifest["outputs"]}
    except (KeyError, TypeError):
        return {}


def is_up_to_date(step: Step, folder: Path, previous: dict[str, dict], keys: dict[str, str]) -> bool:
    """The step's output exists, has the key its inputs give now, and the bytes the manifest recorded."""
    entry = previous.get(step.output)
    target = Path(folder) / step.output
    return entry is not None and entry.get("key") == keys[step.output] and target.exists() and \
        entry.get("sha256") == sha256(target.read_bytes())
