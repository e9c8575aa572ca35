"""Job: render material spheres under an environment (split-sum or Monte Carlo), expose them,
and write the linear EXR, the tone-mapped PNG and, where asked, the error images."""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pbrtool import __version__
from pbrtool.colour_science import rec709_luminance_weights, start_import
from pbrtool.errors import InputError, UsageError
from pbrtool.ibl.dfg import DfgQuality
from pbrtool.ibl.environment import Clamped, Environment
from pbrtool.ibl.irradiance import sh_irradiance
from pbrtool.io.files import check_output_folder, inputs_record, output_errors
from pbrtool.io.images import draw_text, use_threads, write_exr, write_png
from pbrtool.jobs.lighting import load_environment, prefilter_for_preview, read_ibl
from pbrtool.jobs.progress import Progress, stage
from pbrtool.jobs.textures import load_sphere_sources, read_material_file
from pbrtool.material.derived import ROUGHNESS_CLAMP, shading_inputs, uses_cloth_dfg
from pbrtool.material.loading import MaterialError, load_material
from pbrtool.material.schema import Material
from pbrtool.render.heatmap import colour_bar, heatmap, nice_maximum
from pbrtool.render.model import DfgTable
from pbrtool.render.preview import PreviewImage, PreviewSettings, error_metrics, render_preview
from pbrtool.render.split_sum import IblLighting, filtered_roughness
from pbrtool.render.sun import Sun, make_sun
from pbrtool.render.tonemap import ev100_from_camera, exposure_from_ev100, metered_ev100, to_srgb8
from pbrtool.shading.sh import evaluate as sh_evaluate

__all__ = ["PreviewOptions", "PreviewResult", "preview", "load_materials", "sphere_materials", "choose_ev100",
           "write_preview", "GRID_PARAMETERS", "DEFAULT_CHART", "NEUTRAL", "RADIANCE_UNITS"]

GRID_PARAMETERS = ("roughness", "metallic", "reflectance", "clearCoat", "clearCoatRoughness", "anisotropy",
                   "sheenRoughness")
DEFAULT_CHART = (("roughness", (0.0, 0.25, 0.5, 0.75, 1.0)), ("metallic", (0.0, 1.0)))
NEUTRAL = {"name": "neutral", "baseColor": [0.8, 0.8, 0.8]}
RADIANCE_UNITS = "scene-referred radiance, cd/m^2 (nits), linear Rec.709"
DFG_PREVIEW_SIZE = 64  # the DFG table a preview bakes (rows on demand)
DFG_PREVIEW_QUALITY = DfgQuality("quadrature", 256)
# The fast mode reads the DFG term as Filament's shader shows it from its built-in 128 x 128 table
# (made by cmgen, whose rows sit off the texel centers the bilinear lookup expects): measured in the
# engine (tests/engine), the term shown at roughness r is the texel-centred table's at r + 2/128.
ENGINE_DFG_SIZE = 128
ENGINE_DFG_ROW_SHIFT = 2.0
MAX_COLUMNS = 8  # a contact sheet of many materials wraps into rows of at most this many
LABEL_MIN_CELL = 64  # spheres smaller than this (pixels) are not labelled
COMPARE_NOISE_RATIO = 1.0 / 3.0  # --compare: the reference's noise RMS at most this share of the RMSE
COMPARE_MAX_FACTOR = 16  # ... reached with up to this many times the requested samples
COMPARE_MAX_SPP = 4096


@dataclass
class PreviewOptions:
    """A preview: which materials, under what light, how, and where to write it."""

    materials: Sequence[Path | str] = ()  # files ('-' for stdin), .gltf/.glb assets; none: the neutral chart
    gltf_materials: Sequence[str] = ()  # which materials of the glTF assets (names or indices); none: all
    env: str | Path | None = None  # file or preset; None: studio, or the --ibl file's level 0
    ibl: Path | None = None  # a prefiltered cube file for the fast mode's light
    grid: Sequence[tuple[str, tuple[float, ...]]] = ()  # at most two (parameter, values) sweeps
    size: int = 256
    fov: float | None = None
    alpha: bool = False
    mode: str = "fast"  # or "reference"
    spp: int = 64
    seed: int = 0
    compare: bool = False
    sun: tuple[float, float, float] | None = None
    sun_lux: float = 100000.0
    sun_kelvin: float = 5800.0
    env_scale: float = 1.0
    ev100: float | None = None
    camera: tuple[float, float, float] | None = None  # aperture, shutter (s), ISO
    energy_compensation: bool = True
    diffuse: str = "lambert"
    specular_aa: bool = True  # fast mode: the engine's geometric specular anti-aliasing
    target: str = "desktop"  # the renderer's roughness clamp: "desktop" 0.045, "mobile" 0.089 (Filament's web build)
    jobs: int = 1  # reference mode: worker processes (the same bytes for any count)
    output: Path | None = Path("preview.exr")  # None: render only
    png: Path | None = None  # None: the output name with .png
    write_png: bool = True
    labels: bool = True  # name each sphere in the PNG (cells of LABEL_MIN_CELL pixels and more)
    command: str | None = None  # recorded in the outputs; None: the equivalent pbrtool preview line

    def check(self) -> None:
        if self.ev100 is not None and self.camera is not None:
            raise UsageError("give --ev100 or --aperture/--shutter/--iso, not both", option="--ev100")
        if self.ibl is not None and self.mode == "reference" and not self.compare:
            raise UsageError("--ibl is for the fast mode", option="--ibl")
        if len(self.grid) > 2:
            raise UsageError("at most two --grid sweeps (columns, then rows)", option="--grid")
        self._check_outputs()

    def _outputs(self) -> list[Path]:
        if self.output is None:
            return []
        side = ["_stderr.exr"] if self.mode == "reference" else []
        side += ["_reference.exr", "_reference.png", "_reference_stderr.exr", "_error.exr", "_error.png"] \
            if self.compare else []
        return [self.output, *([self.png_path] if self.png_path else []),
                *(self.output.with_name(self.output.stem + s) for s in side)]

    def _check_outputs(self) -> None:
        """-o names the OpenEXR image; every output's folder exists; no output may replace an input,
        and no two outputs may share a path."""
        if self.output is not None and self.output.suffix.lower() in (".png", ".jpg", ".jpeg"):
            exr, png = self.output.with_suffix(".exr"), self.output.with_suffix(".png")
            raise UsageError(f"{self.output}: -o names the linear OpenEXR image; give -o {exr} (the PNG beside it "
                             f"is {png}), or --png FILE for the picture's name", option="-o")
        if self.output is not None:
            check_output_folder(self.output, "-o")
        if self.png is not None and self.write_png:
            check_output_folder(self.png, "--png")
        inputs = {Path(p).resolve(): str(p) for p in [*self.materials, self.env, self.ibl]
                  if p is not None and str(p) != "-" and Path(p).exists()}
        seen: dict[Path, Path] = {}
        for path in self._outputs():
            resolved = Path(path).resolve()
            if resolved in inputs:
                raise UsageError(f"{path} is the input {inputs[resolved]}; choose another output name", option="-o")
            if resolved in seen:
                raise UsageError(f"{seen[resolved]} and {path} would be the same file; give the PNG another name",
                                 option="--png")
            seen[resolved] = path

    @property
    def png_path(self) -> Path | None:
        if not self.write_png or self.output is None:
            return None
        return self.png or self.output.with_suffix(".png")


@dataclass
class PreviewResult:
    images: dict[str, PreviewImage]  # by mode
    mode: str
    ev100: float
    spheres: int
    files: list[Path] = field(default_factory=list)
    metrics: dict | None = None  # with compare: rmse, max_error, psnr_db, peak, reference_noise
    labels: list[str] = field(default_factory=list)  # each sphere's name and swept values
    columns: int = 1
    note: str | None = None  # what the map's reader kept (ringing) and the pixels clamped at 0

    @property
    def image(self) -> PreviewImage:
        return self.images[self.mode]


def load_materials(paths: Sequence[Path | str]) -> list[tuple[str, Material]]:
    """(name, material) of each file; InputError naming the file and its problems."""
    return [read_material_file(str(path)) for path in paths]


def _sweep_problem(material: Material, changes: dict) -> str:
    """What is wrong with a swept value, in the words of the material schema's messages."""
    document = {**material.model_dump(mode="json", exclude_unset=True), **changes}
    try:
        load_material(json.dumps(document))
    except MaterialError as problem:
        return "; ".join(f"{name}={value:g}: {issue.message}" for issue in problem.issues
                         for name, value in changes.items() if issue.pointer == f"/{name}") or str(problem)
    return f"{changes} is not a usable material"


def sheet_columns(count: int) -> int:
    """Columns of a contact sheet of `count` spheres without sweeps: a near-square grid, at most
    MAX_COLUMNS wide."""
    return max(1, min(count, MAX_COLUMNS, math.ceil(math.sqrt(count))))


def sphere_materials(materials: list[Material], grid, names: list[str] | None = None
                     ) -> tuple[list[Material], int, list[str]]:
    """One material per sphere (each material times the sweeps' values, row-major), the number
    of columns, and each sphere's label (its name and swept values); no material: the neutral chart."""
    sweeps = list(grid)
    chart = not materials
    if chart:
        materials, names = [Material.model_validate(NEUTRAL)], [""]
        sweeps = sweeps or list(DEFAULT_CHART)
    names = list(names) if names is not None else [m.name or "" for m in materials]
    if not sweeps:
        return list(materials), sheet_columns(len(materials)), names
    spheres, labels = [], []
    swept = [n for n, _ in sweeps[::-1]]
    for material, name in zip(materials, names):
        for values in itertools.product(*[v for _, v in sweeps[::-1]]):
            changes = dict(zip(swept, values))
            try:
                spheres.append(material.with_changes(**changes))
            except ValueError:  # a sweep value outside the parameter's domain
                raise UsageError(_sweep_problem(material, changes), option="--grid") from None
            lines = ([name] if name and len(materials) > 1 else []) + \
                [f"{k} {v:g}" for k, v in reversed(list(changes.items()))]
            labels.append("\n".join(lines))
    return spheres, len(sweeps[0][1]), labels


def sphere_labels(labels: list[str], columns: int, cell: int) -> list[tuple[int, int, str]]:
    """Where each sphere's label goes on the sheet: the top left of its cell (cells of at least
    LABEL_MIN_CELL pixels; smaller ones are not labelled)."""
    if cell < LABEL_MIN_CELL:
        return []
    size = label_size(cell)
    fits = max(int(cell / (0.55 * size)), 4)  # characters of DroidSans at this size across a cell
    placed = []
    for i, text in enumerate(labels):
        for line, words in enumerate(text.split("\n") if text else []):
            words = words if len(words) <= fits else words[: fits - 1] + "~"
            placed.append(((i % columns) * cell + 3, (i // columns) * cell + (line + 1) * (size + 2), words))
    return placed


def label_size(cell: int) -> int:
    return int(min(max(cell // 14, 9), 20))


def light_ev100(sh: np.ndarray, sun: Sun | None) -> float:
    """The automatic exposure of a light (SH irradiance, and a sun): metered on a white Lambertian
    sphere (pbrtool.render.tonemap.metered_ev100), the same for every material under it."""
    weights = rec709_luminance_weights()

    def white(normals: np.ndarray) -> np.ndarray:
        w = sh_evaluate(sh, normals) @ weights
        if sun is not None:
            w = w + sun.illuminance / np.pi * np.maximum(normals @ sun.direction, 0.0) * float(sun.color @ weights)
        return w

    return metered_ev100(white)


def choose_ev100(sh: np.ndarray, sun: Sun | None, ev100: float | None = None,
                 camera: tuple[float, float, float] | None = None) -> float:
    """The exposure: given, from the camera (aperture, shutter, ISO), or metered from the light."""
    if ev100 is not None:
        return float(ev100)
    if camera is not None:
        return ev100_from_camera(*camera)
    return light_ev100(sh, sun)


def write_preview(output: Path, image: PreviewImage, ev100: float, attributes: dict, *,
                  png: Path | None, alpha: bool = False, labels: list[tuple[int, int, str]] = (),
                  label_px: int = 12) -> list[Path]:
    """The linear EXR (RGB, or RGBA with `alpha`) and the exposed, tone-mapped PNG (with the
    spheres' labels, drawn with a dark outline so that they read on any background)."""
    rgb = image.radiance
    pixels = np.concatenate([rgb, image.alpha[..., None]], axis=-1) if alpha else rgb
    write_exr(output, pixels, channels=["R", "G", "B", "A"] if alpha else ["R", "G", "B"], attributes=attributes)
    written = [output]
    if png is not None:
        picture = to_srgb8(rgb, exposure_from_ev100(ev100), image.alpha if alpha else None)
        if labels:
            picture = draw_text(picture, labels, size=label_px, outline=(0.0, 0.0, 0.0, 1.0))
        write_png(png, picture)
        written.append(png)
    return written


def _environment(options: PreviewOptions, prebaked: IblLighting | None, notes: list[str]) -> Environment:
    if options.env is None and prebaked is not None:
        return Environment("cube", prebaked.environment_cube())
    return Environment("latlong", load_environment(options.env or "studio", options.env_scale, notes))


def _render_modes(options: PreviewOptions, spheres: list[Material], columns: int,
                  progress: Progress | None, textured: dict | None = None, notes: list[str] | None = None,
                  ) -> tuple[dict[str, PreviewImage], int, np.ndarray, Sun | None]:
    # colour-science (material colors, PNG) imports on a thread meanwhile: this first part
    # (files, prefiltering, DFG rows) converts no color. Not where a reference render forks
    # workers: a thread still importing at the fork would leave them its import locks, so the
    # render starts the import once they are forked (material colors meanwhile come from the
    # conversion helper, pbrtool.colour_science.start_helper, or are converted here).
    if not (options.jobs > 1 and (options.mode == "reference" or options.compare)):
        start_import()
    textured = textured or {}
    # the prefiltered levels every roughness of the textures reads, too
    planned = spheres + [material.with_changes(roughness=r) for material, textures in textured.values()
                         for r in textures.roughness_values(material)]
    if options.specular_aa and "fast" in (options.mode, "fast" if options.compare else None):
        planned += _widened(planned)
    prebaked = read_ibl(options.ibl, planned, options.env_scale) if options.ibl is not None else None
    environment = _environment(options, prebaked, notes if notes is not None else [])
    modes = ["fast", "reference"] if options.compare else [options.mode]
    lighting = None
    if "fast" in modes:
        lighting = prebaked if prebaked is not None else prefilter_for_preview(environment, options.size, planned)
    cloth = any(uses_cloth_dfg(m) for m in spheres)
    dfg = DfgTable.on_demand(DFG_PREVIEW_SIZE, cloth=cloth, quality=DFG_PREVIEW_QUALITY)
    engine_dfg = DfgTable.on_demand(ENGINE_DFG_SIZE, cloth=cloth, quality=DFG_PREVIEW_QUALITY,
                                    row_shift=ENGINE_DFG_ROW_SHIFT)
    clamp = ROUGHNESS_CLAMP[options.target]
    inputs = [shading_inputs(m, clamp) for m in spheres]
    raw_roughness = [(m.roughness, m.clearCoatRoughness) for m in spheres]
    sun: Sun | None = None
    if options.sun is not None:
        sun = make_sun(options.sun, options.sun_lux, options.sun_kelvin)
    settings = PreviewSettings(cell=options.size, columns=columns, fov_deg=options.fov, mode=options.mode,
                               spp=options.spp, seed=options.seed, energy_compensation=options.energy_compensation,
                               diffuse_model=options.diffuse, sun=sun, alpha=options.alpha, jobs=options.jobs,
                               roughness_clamp=clamp, specular_aa=options.specular_aa)
    images = {}
    for current in modes:
        settings.mode = current
        with stage(progress, current, options.size * len(inputs)) as advance:  # rows of the cells
            images[current] = render_preview(inputs, settings, environment, engine_dfg if current == "fast" else dfg,
                                             lighting if current == "fast" else None, progress=advance,
                                             textured=textured, roughness=raw_roughness)
    if options.compare:
        images["reference"], settings.spp = _refine_reference(images, inputs, settings, environment, dfg, progress,
                                                              textured)
    sh = lighting.sh_coefficients if lighting is not None else sh_irradiance(environment)
    return images, settings.spp, sh, sun


def _widened(materials: list[Material]) -> list[Material]:
    """Materials at the roughnesses (specular and clear coat) the engine's anti-aliasing can widen
    these to, every 0.05 up to its limit: the prefiltered levels the fast mode may read."""
    out = []
    for m in materials:
        low = min(m.roughness, m.clearCoatRoughness)
        high = float(filtered_roughness(max(m.roughness, m.clearCoatRoughness), 1.0))  # the largest kernel
        out += [m.with_changes(roughness=float(r), clearCoatRoughness=float(r))
                for r in np.append(np.arange(low, high, 0.05), high) if r <= 1.0]
    return out


def _noise_and_error(images: dict[str, PreviewImage]) -> tuple[float, float]:
    mask = images["fast"].sphere_mask
    noise = float(np.sqrt(np.mean(images["reference"].standard_error[mask] ** 2))) if mask.any() else 0.0
    error = float(np.sqrt(np.mean((images["fast"].radiance[mask] - images["reference"].radiance[mask]) ** 2))) \
        if mask.any() else 0.0
    return noise, error


def _refine_reference(images, inputs, settings: PreviewSettings, environment, dfg, progress, textured=None):
    """The reference of --compare with enough samples that its noise is below a third of the
    error it measures: 4x the samples at a time, up to COMPARE_MAX_FACTOR x the requested count
    (and COMPARE_MAX_SPP); returns the image and the samples per pixel it used."""
    spp = settings.spp
    limit = min(settings.spp * COMPARE_MAX_FACTOR, COMPARE_MAX_SPP)
    reference = images["reference"]
    while True:
        noise, error = _noise_and_error({**images, "reference": reference})
        if noise <= COMPARE_NOISE_RATIO * error or spp * 4 > limit:
            return reference, spp
        spp *= 4
        settings.mode, settings.spp = "reference", spp
        with stage(progress, f"reference, {spp} spp", settings.cell * len(inputs)) as advance:
            reference = render_preview(inputs, settings, environment, dfg, None, progress=advance, textured=textured)


def _compare_metrics(images: dict[str, PreviewImage], mask: np.ndarray, spp: int) -> dict:
    metrics = error_metrics(images["fast"].radiance, images["reference"].radiance, mask)
    noise = float(np.sqrt(np.mean(images["reference"].standard_error[mask] ** 2))) if mask.any() else 0.0
    metrics["reference_noise"] = noise
    mean = float(np.mean(images["reference"].radiance[mask])) if mask.any() else 0.0
    metrics["mean_radiance"] = mean  # of the reference over the spheres, cd/m^2
    metrics["relative_rmse"] = metrics["rmse"] / mean if mean > 0 else 0.0
    metrics["reference_spp"] = spp
    metrics["noise_below_a_third"] = bool(noise <= COMPARE_NOISE_RATIO * metrics["rmse"])
    # E[RMSE^2] = bias^2 + noise^2 (independent reference noise): the error the fast mode itself makes
    metrics["rmse_noise_corrected"] = float(np.sqrt(max(metrics["rmse"] ** 2 - noise**2, 0.0)))
    return metrics


def _side_name(output: Path, suffix: str) -> Path:
    return output.with_name(output.stem + suffix)


def _write_all(options: PreviewOptions, result: PreviewResult) -> None:
    main = result.image
    command = options.command or (f"pbrtool preview --mode {options.mode} --size {options.size} "
                                  f"--samples {options.spp} --seed {options.seed}")
    inputs = [("material", m) for m in options.materials]
    inputs += [("environment", options.env)] if options.env is not None else []
    inputs += [("ibl", options.ibl)] if options.ibl is not None else []
    attributes = {"pbrtool:version": __version__, "pbrtool:command": command, "pbrtool:mode": options.mode,
                  "pbrtool:ev100": float(result.ev100), "pbrtool:spheres": result.spheres,
                  "pbrtool:units": RADIANCE_UNITS, "pbrtool:inputs": inputs_record(inputs) or "none (built-in chart)",
                  "pbrtool:content": f"the preview, {options.mode} mode"}
    output = options.output
    sheet = {"labels": sphere_labels(result.labels, result.columns, options.size), "label_px": label_size(options.size)}
    result.files += write_preview(output, main, result.ev100, attributes, png=options.png_path, alpha=options.alpha,
                                  **sheet)
    if options.mode == "reference" and main.standard_error is not None:
        path = _side_name(output, "_stderr.exr")
        write_exr(path, main.standard_error, channels=["R", "G", "B"], attributes={
            **attributes, "pbrtool:content": "per-pixel standard error of the reference mode's estimate",
            "pbrtool:units": "standard error of radiance, cd/m^2 (nits)"})
        result.files.append(path)
    if options.compare:
        _write_compare(options, result, attributes)


def _write_compare(options: PreviewOptions, result: PreviewResult, attributes: dict) -> None:
    """--compare's extra outputs: the reference (EXR, PNG at the same exposure, its standard
    error), the absolute error (EXR) and a heatmap of the error's luminance with a colour bar."""
    output, reference = options.output, result.images["reference"]
    spp = result.metrics["reference_spp"]
    path = _side_name(output, "_reference.exr")
    result.files += write_preview(path, reference, result.ev100, {
        **attributes, "pbrtool:mode": "reference", "pbrtool:spp": spp,
        "pbrtool:content": f"the Monte Carlo reference of --compare, {spp} samples per pixel"},
        png=path.with_suffix(".png") if options.png_path is not None else None, alpha=options.alpha,
        labels=sphere_labels(result.labels, result.columns, options.size), label_px=label_size(options.size))
    path = _side_name(output, "_reference_stderr.exr")
    write_exr(path, reference.standard_error, channels=["R", "G", "B"], attributes={
        **attributes, "pbrtool:mode": "reference", "pbrtool:content": "per-pixel standard error of the reference",
        "pbrtool:units": "standard error of radiance, cd/m^2 (nits)"})
    path_error = _side_name(output, "_error.exr")
    difference = np.abs(result.images["fast"].radiance - reference.radiance)
    write_exr(path_error, difference, channels=["R", "G", "B"], attributes={
        **attributes, "pbrtool:mode": "compare", "pbrtool:content": "|fast - reference| per channel",
        "pbrtool:units": "absolute difference of radiance, cd/m^2 (nits)"})
    result.files += [path, path_error]
    if options.png_path is not None:
        heat = _side_name(output, "_error.png")
        write_png(heat, error_picture(difference @ rec709_luminance_weights(), result.images["fast"].sphere_mask))
        result.files.append(heat)


def error_picture(luminance: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The error heatmap (spheres only; the background dark grey) above a colour bar whose ends
    are labelled 0 and the scale's maximum (the 99th percentile of the spheres' error, rounded)."""
    vmax = nice_maximum(luminance[mask]) if mask.any() else 1.0
    picture = heatmap(luminance, vmax)
    picture[~mask] = 40
    width = picture.shape[1]
    legend = np.full((40, width, 3), 20, np.uint8)
    bar_width = max(width - 20, 1)
    legend[4:16, 10 : 10 + bar_width] = colour_bar(bar_width, 12)
    top = picture.shape[0] + 33  # the labels' baseline, under the bar
    labels = [(10, top, "0"), (max(width - 90, 30), top, f"{vmax:.3g} nits")]
    if width >= 300:
        labels.append((width // 2 - 80, top, "|fast - reference|, luminance"))
    return draw_text(np.concatenate([picture, legend], axis=0), labels, size=12)


# bytes per sheet pixel while rendering and writing: radiance, alpha, the EXR and PNG copies; the
# reference mode adds its standard error, --compare a second image and the error image
BYTES_PER_PIXEL = {"fast": 48, "reference": 72, "compare": 120}


def available_memory() -> int | None:
    """Bytes the system can still give (MemAvailable), or None where that is not known."""
    try:
        with open("/proc/meminfo", encoding="ascii") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _check_memory(options: PreviewOptions, spheres: int, columns: int) -> None:
    """Refuse a sheet that cannot fit in memory before rendering any of it."""
    columns = max(1, min(columns, spheres))
    rows = -(-spheres // columns)
    pixels = rows * columns * options.size * options.size
    needed = pixels * BYTES_PER_PIXEL["compare" if options.compare else options.mode]
    available = available_memory()
    if available is not None and needed > available:
        raise UsageError(f"{spheres} spheres of {options.size} px ({columns * options.size}x{rows * options.size} "
                         f"pixels) need about {needed / 2**30:.1f} GiB, {available / 2**30:.1f} GiB is available; "
                         "use a smaller --size or fewer --grid values")


def preview(options: PreviewOptions, progress: Progress | None = None) -> PreviewResult:
    """Render, expose and write a preview (progress in rows of the cells, per mode)."""
    options.check()
    use_threads(options.jobs)  # reading the environment and textures, writing the pictures
    loaded = load_sphere_sources(options.materials, options.gltf_materials)
    if options.materials and not loaded:
        raise InputError("the glTF assets given have no materials")
    spheres, columns, labels = sphere_materials([m for _, m, _ in loaded], options.grid,
                                                [m.name or name for name, m, _ in loaded])
    _check_memory(options, len(spheres), columns)
    per_source = len(spheres) // max(len(loaded), 1)  # the sweeps' spheres of each source, in order
    textured = {i: (sphere, loaded[i // per_source][2]) for i, sphere in enumerate(spheres)
                if loaded and loaded[i // per_source][2] is not None}
    notes: list[str] = []
    images, reference_spp, sh, sun = _render_modes(options, spheres, columns, progress, textured, notes)
    clamped = Clamped()  # a signed map's ringing can shade a few pixels below 0: clamped where written
    for image in images.values():
        image.radiance = clamped.clamp(image.radiance)
    if notes or clamped.texels:  # one line: what the reader kept, what the writer clamped
        notes.append(clamped.phrase("pixels"))
    ev100 = choose_ev100(sh, sun, options.ev100, options.camera)
    metrics = _compare_metrics(images, images["fast"].sphere_mask, reference_spp) if options.compare else None
    note = "; ".join(notes) or None
    result = PreviewResult(images, options.mode, ev100, len(spheres), metrics=metrics,
                           labels=labels if options.labels else [], columns=max(1, min(columns, len(spheres))),
                           note=note)
    if options.output is not None:
        with output_errors():
            _write_all(options, result)
    return result
