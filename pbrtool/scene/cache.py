"""The scene bake cache: for each step, the inputs its output depends on (and only those), a
content key over them, and which outputs of the last bake (its manifest) are still up to date.

What each step reads: the DFG table its parameters; the prefiltered environment and the SH the
environment (its bytes, or the preset and its size), its rotation and the step's parameters (the
prefilter: face, levels, the levels it computes, samples, and half floats); the preview all of
that, the materials, the sun and the camera. So a material edit that reads the same prefiltered
levels redoes only the preview.
"""

from __future__ import annotations

import json
from pathlib import Path

from pbrtool import __version__
from pbrtool.ibl.presets import PRESET_WIDTH
from pbrtool.io.manifest import read_manifest
from pbrtool.scene.loading import LoadedScene, sha256
from pbrtool.scene.plan import Plan, Step

__all__ = ["step_inputs", "step_keys", "previous_outputs", "is_up_to_date", "step_status"]


def _environment_key(loaded: LoadedScene) -> str:
    env_path = loaded.environment_path()
    if env_path is None:
        return f"preset:{loaded.scene.environment.path}:{PRESET_WIDTH}"
    return sha256(env_path.read_bytes())


def _digest(value) -> str:
    return sha256(json.dumps(value, sort_keys=True).encode())[:16]


def step_inputs(loaded: LoadedScene, plan: Plan) -> dict[str, dict[str, str]]:
    """For each step's output, a digest of each input it reads, by name."""
    scene = loaded.scene
    environment = {"environment": _digest(_environment_key(loaded)), "rotation": _digest(scene.environment.rotation)}
    if scene.environment.scale != 1.0:  # (absent at 1, so that bakes from before the setting stay valid)
        environment["scale"] = _digest(scene.environment.scale)
    inputs: dict[str, dict[str, str]] = {}
    for step in plan.steps:
        part = {"pbrtool version": _digest(__version__), "parameters": _digest(step.parameters)}
        if step.kind in ("prefilter", "sh", "preview"):
            part.update(environment)
        if step.kind == "prefilter":
            part["half floats"] = _digest(scene.half)
        if step.kind == "preview":
            part.update({"materials": _digest(loaded.material_hashes),
                         "sun": _digest(scene.sun.model_dump() if scene.sun else None),
                         "camera": _digest(scene.camera.model_dump()),
                         "bakes": _digest({o: _digest(v) for o, v in inputs.items()})})
        inputs[step.output] = part
    return inputs


def step_keys(loaded: LoadedScene, plan: Plan) -> dict[str, str]:
    """Content key of each step: a hash of exactly the inputs it reads."""
    return {output: sha256(json.dumps(part, sort_keys=True).encode())
            for output, part in step_inputs(loaded, plan).items()}


def previous_outputs(folder: Path) -> dict[str, dict]:
    """The last bake's manifest entries by file name (none if there is no usable manifest)."""
    manifest = read_manifest(folder)
    if manifest is None:
        return {}
    try:
        return {entry["file"]: entry for entry in manifest["outputs"] if isinstance(entry, dict)}
    except (KeyError, TypeError):
        return {}


def is_up_to_date(step: Step, folder: Path, previous: dict[str, dict], keys: dict[str, str]) -> bool:
    """The step's output exists, has the key its inputs give now, and the bytes the manifest recorded."""
    entry = previous.get(step.output)
    target = Path(folder) / step.output
    return entry is not None and entry.get("key") == keys[step.output] and target.is_file() and \
        entry.get("sha256") == sha256(target.read_bytes())


def step_status(loaded: LoadedScene, plan: Plan) -> dict[str, tuple[str, str]]:
    """For each step's output: ("up to date", "") or ("compute", why), against the last bake."""
    folder = loaded.output
    previous = previous_outputs(folder)
    inputs = step_inputs(loaded, plan)
    keys = step_keys(loaded, plan)
    status = {}
    for step in plan.steps:
        entry = previous.get(step.output)
        target = folder / step.output
        if entry is None or not target.is_file():
            status[step.output] = ("compute", "no output yet")
        elif is_up_to_date(step, folder, previous, keys):
            status[step.output] = ("up to date", "")
        elif entry.get("key") == keys[step.output]:
            status[step.output] = ("compute", "the file changed since the last bake")
        else:
            before = entry.get("inputs") or {}
            changed = [name for name, digest in inputs[step.output].items() if before.get(name) != digest]
            status[step.output] = ("compute", (", ".join(changed) or "its inputs") + " changed")
    return status
