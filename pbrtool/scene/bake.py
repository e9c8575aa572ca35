"""Loading a scene and running its plan: bakes, previews and a manifest, skipping outputs whose
inputs have not changed (content hashes of every input and parameter)."""

from __future__ import annotations

import functools
import hashlib
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pbrtool import __version__
from pbrtool.material.derived import ShadingInputs, shading_inputs
from pbrtool.material.loading import MaterialError, load_material
from pbrtool.material.schema import Material
from pbrtool.scene.plan import FACE, Plan, make_plan
from pbrtool.scene.schema import Scene

__all__ = ["SceneError", "LoadedScene", "load_scene", "bake_scene", "MANIFEST"]

MANIFEST = "manifest.json"
PRESET_WIDTH = 1024


class SceneError(ValueError):
    """A scene that cannot be used: the message says which file and why."""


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
        from pbrtool.ibl.procedural import PRESETS

        candidate = self.folder / self.scene.environment.path
        if candidate.exists() or self.scene.environment.path not in PRESETS:
            return candidate
        return None

    def plan(self) -> Plan:
        return make_plan(self.names, self.materials, quality=self.scene.quality, accuracy=self.scene.accuracy,
                         sun=self.scene.sun is not None)


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def load_scene(path: Path) -> LoadedScene:
    """Parse and validate a scene and the materials it names (SceneError on any problem)."""
    from pbrtool.material.jsonpos import JsonSyntaxError, parse_json
    from pydantic import ValidationError

    path = Path(path)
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
        pointer = "/" + "/".join(str(p) for p in first["loc"])
        line, column = document.position(pointer)
        raise SceneError(f"{path}:{line}:{column}: {pointer}: {first['msg']}") from None
    names, materials, hashes = [], [], []
    for index, entry in enumerate(scene.materials):
        if isinstance(entry, str):
            file = path.parent / entry
            try:
                data = file.read_bytes()
                material = load_material(data).material
            except OSError:
                raise SceneError(f"{path}: material {entry!r} not found (looked for {file})") from None
            except MaterialError as problem:
                raise SceneError(f"{path}: material {entry!r} is not usable: {problem}; run pbrtool lint {file}") from None
            names.append(material.name or file.stem)
            hashes.append(_sha256(data))
        else:
            material = entry
            names.append(material.name or f"material{index}")
            hashes.append(_sha256(json.dumps(document.value["materials"][index], sort_keys=True).encode()))
        materials.append(material)
    loaded = LoadedScene(path, scene, names, materials, hashes)
    env = loaded.environment_path()
    if env is not None and not env.exists():
        raise SceneError(f"{path}: environment {scene.environment.path!r} not found (looked for {env}); "
                         "give a file relative to the scene or a preset: studio, sky, white")
    return loaded


def _environment_key(loaded: LoadedScene) -> str:
    env_path = loaded.environment_path()
    if env_path is None:
        return f"preset:{loaded.scene.environment.path}:{PRESET_WIDTH}"
    return _sha256(env_path.read_bytes())


def _environment(loaded: LoadedScene) -> np.ndarray:
    """The lat-long radiance of the scene's environment (file or preset)."""
    from pbrtool.cli.scene_inputs import load_environment

    env_path = loaded.environment_path()
    return load_environment(str(env_path if env_path is not None else loaded.scene.environment.path))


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
        keys[step.output] = _sha256(json.dumps(part, sort_keys=True).encode())
    return keys


MEASURE_TEXELS = 1 << 20  # maps up to this size get a brute-force check of every computed level
MEASURE_DIRECTIONS = 24


def _measure_prefilter(env, result, computed, expected) -> dict:
    """Median and 90th-percentile relative error of the computed levels against brute force at
    random directions (bilinear lookups of the written cubes), for maps small enough; otherwise
    the benchmark curve's figure."""
    from pbrtool.ibl import envmap
    from pbrtool.ibl.brute_force import prefiltered_reference

    if env.texel_count > MEASURE_TEXELS:
        return {"median_relative": expected, "measured": False,
                "source": "benchmarks/prefilter_accuracy.py curve on the sky-plus-sun map"}
    rng = np.random.default_rng(0)
    d = rng.normal(size=(MEASURE_DIRECTIONS, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    errors = []
    for k in sorted(computed):
        if k == 0:
            continue
        alpha = float(result.roughness[k]) ** 2
        reference = prefiltered_reference(d, env, alpha)
        value = envmap.cube_lookup(result.levels[k], d)
        errors.append(np.abs(value - reference).max(axis=1) / np.maximum(reference.max(axis=1), 1e-12))
    if not errors:
        return {"measured": True, "median_relative": 0.0, "p90_relative": 0.0}
    errors = np.concatenate(errors)
    return {"measured": True, "median_relative": float(np.median(errors)),
            "p90_relative": float(np.percentile(errors, 90)), "directions": MEASURE_DIRECTIONS,
            "note": "includes the texel grid's bilinear interpolation, as a renderer samples it"}


def bake_scene(loaded: LoadedScene, *, force: bool = False, log=lambda message: None) -> dict:
    """Run the plan into the output folder; return the manifest (also written as manifest.json)."""
    from pbrtool.ibl import envmap
    from pbrtool.ibl.dfg import DfgQuality, bake, estimate_error
    from pbrtool.ibl.environment import Environment
    from pbrtool.ibl.irradiance import sh_irradiance
    from pbrtool.ibl.prefilter import PrefilterQuality, prefilter_levels
    from pbrtool.io.environments import write_environment_levels
    from pbrtool.io.files import write_text_atomic
    from pbrtool.io.images import read_image, write_exr, write_png
    from pbrtool.render.model import DfgTable
    from pbrtool.render.preview import PreviewSettings, Sun, render_preview
    from pbrtool.render.split_sum import IblLighting
    from pbrtool.render.tonemap import auto_ev100, exposure_from_ev100, to_srgb8
    from pbrtool.shading.sh import BASIS

    scene = loaded.scene
    out = loaded.output
    out.mkdir(parents=True, exist_ok=True)
    manifest_path = out / MANIFEST
    previous = {}
    if manifest_path.exists() and not force:
        try:
            previous = {e["file"]: e for e in json.loads(manifest_path.read_text())["outputs"]}
        except (ValueError, KeyError, TypeError):
            previous = {}
    plan = loaded.plan()
    keys = step_keys(loaded, plan)

    def up_to_date(step):
        entry = previous.get(step.output)
        target = out / step.output
        return entry is not None and entry.get("key") == keys[step.output] and target.exists() and \
            entry.get("sha256") == _sha256(target.read_bytes())

    if all(up_to_date(step) for step in plan.steps):
        log("up to date: nothing to do")
        return json.loads(manifest_path.read_text())
    image = _environment(loaded)
    env = Environment("latlong", image, rotation=scene.environment.rotation)
    command = f"pbrtool bake {loaded.path.name}"
    entries, state = [], {}

    @functools.cache
    def environment_sh():  # projected once, for the prefiltered file's header and the sh step
        return sh_irradiance(env)

    for step in plan.steps:
        key = keys[step.output]
        target = out / step.output
        if up_to_date(step):
            entries.append(previous[step.output])
            log(f"up to date: {step.output}")
            if step.kind == "dfg":
                state["dfg"] = read_image(target)[0].astype(np.float64)
            elif step.kind == "sh":
                state["sh"] = np.asarray(json.loads(target.read_text())["coefficients"])
            elif step.kind == "prefilter":
                from pbrtool.cli.scene_inputs import read_ibl

                state["ibl"] = read_ibl(target).levels
            continue
        start = time.perf_counter()
        error = None
        if step.kind == "dfg":
            quality = DfgQuality("quadrature", step.parameters["samples"])
            table = bake(step.parameters["size"], cloth=step.parameters["cloth"], quality=quality)
            measured = estimate_error(step.parameters["size"], table, cloth=step.parameters["cloth"], quality=quality)
            error = {"max_abs": float(measured.max()), "measured": True}
            write_exr(target, table, channels=["R", "G", "B"][: table.shape[-1]],
                      attributes={"pbrtool:version": __version__, "pbrtool:command": command, "pbrtool:table": "dfg", "pbrtool:layout": "filament",
                                  "pbrtool:samples": step.parameters["samples"], "pbrtool:size": step.parameters["size"],
                                  "pbrtool:estimatedMaxError": [float(e) for e in measured]})
            state["dfg"] = table
        elif step.kind == "prefilter":
            computed = set(step.parameters["computed"])
            result = prefilter_levels(env, FACE, step.parameters["levels"], needed=computed,
                                      quality=PrefilterQuality(samples=step.parameters["samples"]))
            levels = list(result.levels)
            for k, level in enumerate(levels):  # levels nobody reads: the nearest computed one, resampled
                if level is None:
                    nearest = min(computed, key=lambda c: abs(c - k))
                    w = max(FACE >> k, 1)
                    d = envmap.cube_directions(w).reshape(-1, 3)
                    d /= np.linalg.norm(d, axis=-1, keepdims=True)
                    levels[k] = envmap.cube_lookup(result.levels[nearest], d).reshape(6, w, w, 3).astype(np.float32)
            state["ibl"] = levels
            files = [envmap.cube_to_image(level) for level in levels]
            chain = max(files[0].shape[:2]).bit_length()
            roughness = [float(r) for r in result.roughness]
            write_environment_levels(target, files, "cube", half=scene.half, clamp=scene.half, attributes={
                "pbrtool:version": __version__, "pbrtool:command": command, "pbrtool:levels": step.parameters["levels"], "pbrtool:layout": "cube",
                "pbrtool:roughness": roughness + [1.0] * (chain - len(roughness)),
                "pbrtool:computedLevels": sorted(computed), "pbrtool:samples": step.parameters["samples"],
                "pbrtool:lights": result.lights, "pbrtool:sh": environment_sh().ravel()})
            error = _measure_prefilter(env, result, computed, step.expected_error)
        elif step.kind == "sh":
            coefficients = environment_sh()
            state["sh"] = coefficients
            write_text_atomic(target, json.dumps({
                "pbrtool": {"version": __version__},
                "convention": "diffuse = diffuseColor * sum_i c_i Y_i(n); E(n)/pi (Ramamoorthi and Hanrahan 2001)",
                "basis": [{"index": i, "l": l, "m": m, "Y": f} for i, (l, m, f) in enumerate(BASIS)],
                "coefficients": [[round(float(v), 9) for v in row] for row in coefficients]}, indent=2) + "\n")
        elif step.kind == "preview":
            from pbrtool.cli.scene_inputs import sun_color
            from pbrtool.ibl.dfg import bake as bake_table

            inputs = loaded.inputs()
            table = DfgTable(state["dfg"] if "dfg" in state else bake_table(64))
            levels = state.get("ibl") or [np.zeros((6, 4, 4, 3), np.float32)] * 5
            from pbrtool.ibl.prefilter import level_roughness

            lighting = IblLighting(levels, level_roughness(len(levels)), state.get("sh", np.zeros((9, 3))))
            sun = None
            if scene.sun is not None:
                direction = np.asarray(scene.sun.direction, np.float64)
                sun = Sun(direction / np.linalg.norm(direction), scene.sun.lux, sun_color(scene.sun.kelvin))
            settings = PreviewSettings(cell=scene.camera.size, columns=len(inputs), fov_deg=scene.camera.fov, sun=sun)
            shown = image
            if scene.environment.rotation:  # the background turned like the lighting
                height, width = image.shape[:2]
                d = envmap.latlong_directions(width, height).reshape(-1, 3)
                shown = env.lookup(d).reshape(height, width, 3).astype(np.float32)
            picture = render_preview(inputs, settings, shown, table, lighting)
            ev100 = scene.camera.ev100
            if ev100 is None:
                from pbrtool.colour_science import rec709_luminance_weights

                ev100 = auto_ev100(picture.radiance[picture.sphere_mask] @ rec709_luminance_weights())
            write_exr(target, picture.radiance, channels=["R", "G", "B"],
                      attributes={"pbrtool:version": __version__, "pbrtool:command": command,
                                  "pbrtool:ev100": float(ev100)})
            write_png(target.with_suffix(".png"), to_srgb8(picture.radiance, exposure_from_ev100(ev100)))
        seconds = time.perf_counter() - start
        entries.append({"file": step.output, "kind": step.kind, "parameters": step.parameters, "reason": step.reason,
                        "key": key, "sha256": _sha256(target.read_bytes()), "seconds": round(seconds, 3),
                        "error": error})
        log(f"wrote {target} ({seconds:.2f} s)")
    manifest = {"pbrtool": __version__, "scene": loaded.path.name, "outputs": entries,
                "skipped": [{"what": w, "why": y} for w, y in plan.skipped], "notes": plan.notes}
    write_text_atomic(manifest_path, json.dumps(manifest, indent=2) + "\n")
    return manifest
