"""Loading a look-dev scene: the scene file, the materials it names (files or inline) and its
environment (file or preset), with content hashes for the bake cache."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from pydantic import ValidationError

from pbrtool.errors import InputError
from pbrtool.ibl.presets import PRESET_NAMES
from pbrtool.io.files import read_input
from pbrtool.io.manifest import MANIFEST
from pbrtool.material.derived import ShadingInputs, shading_inputs
from pbrtool.material.jsonpos import JsonSyntaxError, parse_json
from pbrtool.material.loading import MaterialError, load_material
from pbrtool.material.schema import Material
from pbrtool.scene.plan import Plan, make_plan
from pbrtool.scene.schema import Scene, error_message, error_pointer

__all__ = ["SceneError", "LoadedScene", "load_scene", "sha256", "output_problem", "BAKE_OUTPUTS"]


class SceneError(InputError):
    """A scene that cannot be used: the message says which file and why."""


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


@dataclass
class LoadedScene:
    path: Path
    scene: Scene
    names: list[str]
    materials: list[Material]
    material_hashes: list[str]

    @property
    def folder(self) -> Path:
        return self.path.parent

    @property
    def output(self) -> Path:
        return self.folder / self.scene.output

    def inputs(self) -> list[ShadingInputs]:
        return [shading_inputs(m) for m in self.materials]

    def environment_path(self) -> Path | None:
        """The environment file, or None for a preset."""
        candidate = self.folder / self.scene.environment.path
        if candidate.exists() or self.scene.environment.path not in PRESET_NAMES:
            return candidate
        return None

    def plan(self) -> Plan:
        return make_plan(self.names, self.materials, quality=self.scene.quality, accuracy=self.scene.accuracy,
                         sun=self.scene.sun is not None)


def _parse(path: Path):
    try:
        document = parse_json(path.read_bytes())
    except OSError as error:
        raise SceneError(f"{path}: cannot read it: {error.strerror}") from None
    except JsonSyntaxError as error:
        raise SceneError(f"{path}:{error.line}:{error.column}: {error.message}") from None
    try:
        scene = Scene.model_validate(document.value)
    except ValidationError as error:
        first = error.errors()[0]
        pointer = error_pointer(first["loc"])
        line, column = document.position(pointer)
        raise SceneError(f"{path}:{line}:{column}: {pointer}: {error_message(first)}") from None
    return document, scene


def _material_file(path: Path, entry: str) -> tuple[Material, str, str]:
    file = path.parent / entry
    try:
        data = read_input(str(file))
        material = load_material(data).material
    except FileNotFoundError:
        raise SceneError(f"{path}: material {entry!r} not found (looked for {file})") from None
    except OSError as problem:
        raise SceneError(f"{path}: material {entry!r} cannot be read ({file}: {problem.strerror or problem})") from None
    except MaterialError as problem:
        raise SceneError(f"{path}: material {entry!r} is not usable: {problem}; run pbrtool lint {file}") from None
    return material, material.name or file.stem, sha256(data)


# every file a bake may write into its output folder (scene/plan.py's steps, and the manifest)
BAKE_OUTPUTS = ("dfg.exr", "environment_ibl.exr", "environment_sh.json", "preview.exr", "preview.png", MANIFEST)


def output_problem(scene_path: Path, scene: Scene, allow_outside: bool = False) -> tuple[str, str] | None:
    """(JSON pointer, message) when the scene's output folder is unsafe to bake into, else None: the
    scene's own folder, one above it, the home folder or a filesystem root (the bake replaces what
    is in it), or a folder holding an input under the name of a file the bake writes
    (out/environment_ibl.exr as the environment, the scene itself as out/manifest.json); and, unless
    `allow_outside`, a folder outside the scene's own folder tree (`../renders`)."""
    folder = Path(scene_path).parent.resolve()
    output = (folder / scene.output).resolve()
    home = Path.home().resolve()
    if output == folder or output in folder.parents or output == home or output == Path(output.anchor):
        where = "a filesystem root" if output == Path(output.anchor) else (
            "the home folder" if output == home else "the scene's folder or one above it")
        return "/output", (f"{scene.output!r} is {where}; the bake writes and replaces files there, so give it a "
                           "folder of its own, such as \"out\"")
    if not allow_outside and folder not in output.parents:
        return "/output", (f"{scene.output!r} is outside the scene's folder; the bake writes and replaces files "
                           "there: give a folder under the scene's (such as \"out\"), or pass --allow-outside")
    written = {(output / name).resolve() for name in BAKE_OUTPUTS}
    inputs = [("/environment/path", folder / scene.environment.path), ("", Path(scene_path))]
    inputs += [(f"/materials/{i}", folder / m) for i, m in enumerate(scene.materials) if isinstance(m, str)]
    for pointer, file in inputs:
        if file.resolve() in written:
            return pointer, (f"{file.name} in {scene.output!r} is a file the bake writes, and would be replaced; "
                             "move it out of the output folder, or give the scene another output")
    return None


def _check_output(loaded: LoadedScene, document, allow_outside: bool) -> None:
    problem = output_problem(loaded.path, loaded.scene, allow_outside)
    if problem is not None:
        pointer, message = problem
        line, column = document.position(pointer) if pointer else (1, 1)
        raise SceneError(f"{loaded.path}:{line}:{column}: {pointer or 'the scene'}: {message}")


def load_scene(path: Path, allow_outside: bool = False) -> LoadedScene:
    """Parse and validate a scene and the materials it names (SceneError on any problem);
    `allow_outside` lets its output folder lie outside the scene's folder tree."""
    path = Path(path)
    document, scene = _parse(path)
    names, materials, hashes = [], [], []
    for index, entry in enumerate(scene.materials):
        if isinstance(entry, str):
            material, name, digest = _material_file(path, entry)
        else:
            material, name = entry, entry.name or f"material{index}"
            digest = sha256(json.dumps(document.value["materials"][index], sort_keys=True).encode())
        names.append(name)
        materials.append(material)
        hashes.append(digest)
    loaded = LoadedScene(path, scene, names, materials, hashes)
    _check_output(loaded, document, allow_outside)
    env = loaded.environment_path()
    if env is not None and not env.exists():
        raise SceneError(f"{path}: environment {scene.environment.path!r} not found (looked for {env}); "
                         f"give a file relative to the scene or a preset: {', '.join(PRESET_NAMES)}")
    if env is not None and not env.is_file():
        raise SceneError(f"{path}: environment {scene.environment.path!r} is {_what(env)}, not an image file; "
                         "give an OpenEXR or Radiance HDR file (or a preset)")
    return loaded


def _what(path: Path) -> str:
    return "a folder" if path.is_dir() else "a device, FIFO or socket"
