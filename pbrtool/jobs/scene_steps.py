"""The steps of a scene bake, each through the job that does it for the command line (bake-dfg,
prefilter, preview), and each step's reload when its output is up to date."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pbrtool import __version__
from pbrtool.ibl import envmap
from pbrtool.ibl.accuracy import prefilter_errors, random_directions
from pbrtool.ibl.dfg import bake as bake_table
from pbrtool.ibl.environment import Clamped, Environment
from pbrtool.ibl.irradiance import sh_irradiance
from pbrtool.ibl.prefilter import level_roughness
from pbrtool.io.dfg_files import read_dfg_exr
from pbrtool.io.files import inputs_record
from pbrtool.io.sh_json import read_sh_json, write_sh_json
from pbrtool.jobs.dfg import DfgSettings, bake_dfg
from pbrtool.jobs.lighting import load_environment, read_ibl
from pbrtool.jobs.prefilter import PrefilterSettings, prefilter_environment
from pbrtool.jobs.preview import choose_ev100, label_size, sheet_columns, sphere_labels, write_preview
from pbrtool.jobs.progress import Progress, stage
from pbrtool.render.model import DfgTable
from pbrtool.render.preview import PreviewSettings, render_preview
from pbrtool.render.split_sum import IblLighting
from pbrtool.render.sun import make_sun
from pbrtool.scene.loading import LoadedScene
from pbrtool.scene.plan import Step

__all__ = ["BakeState", "run_step", "reload_step", "MEASURE_TEXELS", "MEASURE_DIRECTIONS"]

MEASURE_TEXELS = 1 << 20  # maps up to this size get a brute-force check of every computed level
MEASURE_DIRECTIONS = 24


@dataclass
class BakeState:
    """What the steps of one bake share: the environment and what earlier steps made."""

    loaded: LoadedScene
    command: str
    values: dict = field(default_factory=dict)  # dfg, ibl, sh
    progress: Progress | None = None
    jobs: int = 1  # processes for each step (the same bytes whatever the count)
    notes: list[str] = field(default_factory=list)  # what the environment's reader and the writers said

    def inputs(self, *, materials: bool) -> str:
        """pbrtool:inputs of a scene output: the scene file, the environment (and the materials)."""
        loaded = self.loaded  # names as the scene writes them (relative to it): the same bytes anywhere
        env = loaded.environment_path()
        written = loaded.scene.environment.path
        entries = [("scene", loaded.path.name, loaded.path),
                   ("environment", written, env if env is not None else written)]
        if materials:
            entries += [("material", m, loaded.folder / m) for m in loaded.scene.materials if isinstance(m, str)]
        return inputs_record(entries)

    @functools.cached_property
    def image(self) -> np.ndarray:
        """The lat-long radiance of the scene's environment (file or preset)."""
        env_path = self.loaded.environment_path()
        environment = self.loaded.scene.environment
        return load_environment(env_path if env_path is not None else environment.path, environment.scale,
                                self.notes)

    @functools.cached_property
    def environment(self) -> Environment:
        return Environment("latlong", self.image, rotation=self.loaded.scene.environment.rotation)

    @functools.cached_property
    def sh(self) -> np.ndarray:  # projected once, for the prefiltered file's header and the sh step
        return sh_irradiance(self.environment)


def _measure_prefilter(env: Environment, result, computed: set[int], expected: float | None) -> dict:
    """Median and 90th-percentile relative error of the computed levels against brute force at
    random directions (bilinear lookups of the written cubes), for maps small enough; otherwise
    the benchmark curve's figure."""
    if env.texel_count > MEASURE_TEXELS:
        return {"median_relative": expected, "measured": False,
                "source": "benchmarks/prefilter_accuracy.py curve on the sky-plus-sun map"}
    measured = prefilter_errors(env, result.levels, result.roughness, random_directions(MEASURE_DIRECTIONS),
                                only=computed)
    if not measured.errors:
        return {"measured": True, "median_relative": 0.0, "p90_relative": 0.0}
    return {"measured": True, "median_relative": measured.median(), "p90_relative": measured.p90(),
            "directions": MEASURE_DIRECTIONS,
            "note": "includes the texel grid's bilinear interpolation, as a renderer samples it"}


def _dfg(step: Step, target: Path, state: BakeState) -> dict:
    p = step.parameters
    result = bake_dfg(DfgSettings(size=p["size"], cloth=p["cloth"], samples=p["samples"], output=target,
                                  command=state.command, jobs=state.jobs), progress=state.progress)
    return {"max_abs": float(result.estimated_error.max()), "measured": True}


def _prefilter(step: Step, target: Path, state: BakeState) -> dict:
    p = step.parameters
    half = state.loaded.scene.half
    computed = set(p["computed"])
    settings = PrefilterSettings(size=p["face"], levels=p["levels"], quality=p["quality"], computed=computed,
                                 half=half, clamp=half, output=target, command=state.command, jobs=state.jobs)
    result = prefilter_environment(state.environment, settings, state.loaded.scene.environment.path, sh=state.sh,
                                   progress=state.progress, inputs=state.inputs(materials=False))
    if state.notes:
        state.notes[-1] += f"; {step.output}: {result.clamped.phrase()}"
    return _measure_prefilter(state.environment, result, computed, step.expected_error)


def _sh(step: Step, target: Path, state: BakeState) -> None:
    write_sh_json(target, state.sh, state.command)


def _background(state: BakeState) -> np.ndarray:
    """The environment as the preview shows it: turned like the lighting."""
    image = state.image
    if not state.loaded.scene.environment.rotation:
        return image
    height, width = image.shape[:2]
    d = envmap.latlong_directions(width, height).reshape(-1, 3)
    return state.environment.lookup(d).reshape(height, width, 3).astype(np.float32)


def _preview(step: Step, target: Path, state: BakeState) -> None:
    scene = state.loaded.scene
    inputs = state.loaded.inputs()
    table = DfgTable(state.values["dfg"] if "dfg" in state.values else bake_table(64))
    levels = state.values.get("ibl") or [np.zeros((6, 4, 4, 3), np.float32)] * 5
    lighting = IblLighting(levels, level_roughness(len(levels)), state.values.get("sh", np.zeros((9, 3))))
    sun = make_sun(scene.sun.direction, scene.sun.lux, scene.sun.kelvin) if scene.sun is not None else None
    columns = sheet_columns(len(inputs))
    settings = PreviewSettings(cell=scene.camera.size, columns=columns, fov_deg=scene.camera.fov, sun=sun)
    with stage(state.progress, "preview", settings.cell * len(inputs)) as advance:
        picture = render_preview(inputs, settings, _background(state), table, lighting, progress=advance)
    clamped = Clamped()  # a signed map's ringing in the background: clamped where written
    picture.radiance = clamped.clamp(picture.radiance)
    if state.notes:
        state.notes[-1] += f"; preview: {clamped.phrase('pixels')}"
    ev100 = choose_ev100(state.values.get("sh", state.sh), sun, scene.camera.ev100)
    attributes = {"pbrtool:version": __version__, "pbrtool:command": state.command, "pbrtool:ev100": float(ev100),
                  "pbrtool:inputs": state.inputs(materials=True)}
    write_preview(target, picture, ev100, attributes, png=target.with_suffix(".png"),
                  labels=sphere_labels(state.loaded.names, columns, settings.cell), label_px=label_size(settings.cell))


_RUN = {"dfg": _dfg, "prefilter": _prefilter, "sh": _sh, "preview": _preview}


def run_step(step: Step, target: Path, state: BakeState) -> dict | None:
    """Compute the step into `target`; return the error it measured (or None). Later steps get the
    values as written (float32 or half tables, the JSON's SH), as in a rebake that reads them back:
    a clean bake and an incremental one give the same bytes."""
    measured = _RUN[step.kind](step, target, state)
    reload_step(step, target, state)
    return measured


def reload_step(step: Step, target: Path, state: BakeState) -> None:
    """An up-to-date output, read back for the steps after it."""
    if step.kind == "dfg":
        state.values["dfg"] = read_dfg_exr(target)
    elif step.kind == "sh":
        state.values["sh"] = read_sh_json(target)
    elif step.kind == "prefilter":
        state.values["ibl"] = read_ibl(target).levels
