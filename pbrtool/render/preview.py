"""Preview images: a grid of unit spheres, one material each, under an environment (and an
optional sun), with either integrator. Pure computation: arrays in, arrays out. Float64 shading,
float32 images.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from pbrtool.colour_science import colour, importing
from pbrtool.ibl import envmap
from pbrtool.ibl.environment import Environment
from pbrtool.material.derived import ROUGHNESS_CLAMP, ShadingInputs, shading_inputs
from pbrtool.material.schema import Material
from pbrtool.render.camera import intersect_unit_sphere, normal_variation, primary_rays
from pbrtool.render.model import DfgTable, SurfaceModel
from pbrtool.render.reference import EnvironmentSampler, render_reference
from pbrtool.render.split_sum import IblLighting, filtered_roughness, shade_split_sum
from pbrtool.render.sun import Sun
from pbrtool.render.textured import SphereTextures, perturbed_normals, sphere_uv, texel_groups
from pbrtool.workers import share_work, shared_zeros

__all__ = ["Sun", "PreviewSettings", "PreviewImage", "render_preview", "error_metrics", "BLOCK_PIXELS"]

BLOCK_PIXELS = 1 << 17  # pixels shaded at once: a few tens of MB of float64 temporaries


@dataclass
class PreviewSettings:
    cell: int = 256
    columns: int = 1
    fov_deg: float | None = None
    mode: str = "fast"  # or "reference"
    spp: int = 64
    seed: int = 0
    energy_compensation: bool = True
    diffuse_model: str = "lambert"
    sun: Sun | None = None
    alpha: bool = False
    jobs: int = 1  # reference mode: worker processes
    roughness_clamp: float = ROUGHNESS_CLAMP["desktop"]  # the renderer's smallest perceptual roughness
    specular_aa: bool = True  # fast mode: the engine's geometric specular anti-aliasing (gltfio's materials)


@dataclass
class PreviewImage:
    radiance: NDArray  # [H, W, 3] linear, scene-referred
    alpha: NDArray  # [H, W] coverage of spheres (1 on spheres)
    standard_error: NDArray | None = None  # [H, W, 3], reference mode
    sphere_mask: NDArray = field(default=None)


def _sun_light(model: SurfaceModel, n: NDArray, v: NDArray, sun: Sun) -> NDArray:
    l = np.broadcast_to(sun.direction, n.shape)
    return model.evaluate(n, v, l) * (sun.illuminance * sun.color)


def _reference_sampler(environment: Environment) -> EnvironmentSampler:
    """The reference mode's light: the environment as lat-long (a cube is resampled)."""
    if environment.rotation:
        raise ValueError("reference mode takes an unrotated environment")
    image = environment.image
    return EnvironmentSampler(image if environment.layout == "latlong" else envmap.cube_to_latlong(image))


AA_STEP = 1e-3  # perceptual roughness step of the pixel groups the anti-aliased fast mode shades


def _filtered_groups(inputs: ShadingInputs, raw: tuple[float, float], variation: NDArray, clamp: float):
    """(pixel rows, shading inputs) of one filtered specular and clear-coat roughness each: the
    material's own roughnesses `raw` (before the clamp) widened by the engine's anti-aliasing,
    then clamped as the engine clamps them."""
    specular = np.maximum(filtered_roughness(raw[0], variation), clamp)
    coat = np.zeros_like(specular)
    if inputs.clear_coat > 0:
        coat = np.maximum(filtered_roughness(raw[1], variation), clamp)
    steps = np.round(np.stack([specular, coat], axis=-1) / AA_STEP).astype(np.int64)
    pairs, group = np.unique(steps, axis=0, return_inverse=True)
    order = np.argsort(group.reshape(-1), kind="stable")
    for index, rows in enumerate(np.split(order, np.cumsum(np.bincount(group.reshape(-1)))[:-1])):
        r, c = pairs[index] * AA_STEP
        changes = {"perceptual_roughness": r, "alpha": r * r}
        if inputs.clear_coat > 0:
            changes.update(clear_coat_perceptual_roughness=c, clear_coat_alpha=c * c)
        yield rows, replace(inputs, **changes)


def _shade_fast(model: SurfaceModel, hits, settings: PreviewSettings, ibl: IblLighting,
                raw: tuple[float, float] | None) -> NDArray:
    """The split sum at the visible pixels; with the engine's anti-aliasing, in groups of one
    filtered roughness."""
    variation = hits.variation
    if raw is None or variation is None or model.inputs.shading_model == "unlit":
        return shade_split_sum(model, hits.normal, hits.view, ibl)
    out = np.zeros((len(hits.normal), 3))
    for rows, inputs in _filtered_groups(model.inputs, raw, variation, settings.roughness_clamp):
        part = SurfaceModel(inputs, model.dfg, model.energy_compensation, model.diffuse_model,
                            f0_px=None if model.f0_px is None else model.f0_px[rows],
                            diffuse_px=None if model.diffuse_px is None else model.diffuse_px[rows])
        out[rows] = shade_split_sum(part, hits.normal[rows], hits.view[rows], ibl)
    return out


def _shade_cell(model: SurfaceModel, hits, settings: PreviewSettings, ibl: IblLighting | None,
                sampler: EnvironmentSampler | None, seed: tuple,
                progress: Callable[[float], None] | None = None,
                raw: tuple[float, float] | None = None) -> tuple[NDArray, NDArray | None]:
    """Radiance (and, in reference mode, standard error) of one sphere's visible pixels;
    `progress(share)` reports the share of those pixels done; `raw`: the material's specular and
    clear-coat roughness before the clamp (the fast mode's anti-aliasing widens those)."""
    error = None
    if settings.mode == "fast":
        shaded = _shade_fast(model, hits, settings, ibl, raw)
    else:  # a seed per sphere and block: no two blocks share their sample shifts
        result = render_reference(model, hits.normal, hits.view, sampler, settings.spp, seed=seed, progress=progress)
        shaded, error = result.radiance, result.standard_error
    if settings.sun is not None and model.inputs.shading_model != "unlit":
        shaded = shaded + _sun_light(model, hits.normal, hits.view, settings.sun)
    return shaded, error


@dataclass
class _Pixels:
    normal: NDArray
    view: NDArray
    variation: NDArray | None = None


def _shade_textured(material: Material, textures: SphereTextures, hits, settings: PreviewSettings,
                    ibl: IblLighting | None, sampler: EnvironmentSampler | None, dfg: DfgTable, seed: tuple,
                    progress: Callable[[float], None] | None) -> tuple[NDArray, NDArray | None]:
    """A textured sphere's visible pixels (pbrtool.render.textured): per-pixel colors and normals,
    shaded in groups of one roughness (each group's seed holds its roughness step)."""
    uv = sphere_uv(hits.normal)
    normals = perturbed_normals(hits.normal, uv, textures)
    count = len(uv)
    out = np.zeros((count, 3))
    error = np.zeros((count, 3)) if settings.mode == "reference" else None
    for group in texel_groups(material, textures, uv, settings.roughness_clamp):
        inputs = shading_inputs(group.material, settings.roughness_clamp)
        model = SurfaceModel(inputs, dfg, settings.energy_compensation, settings.diffuse_model, f0_px=group.f0,
                             diffuse_px=group.diffuse)
        variation = None if hits.variation is None else hits.variation[group.rows]
        pixels = _Pixels(normals[group.rows], hits.view[group.rows], variation)
        step = int(round(group.material.roughness * 1000))
        raw = (group.material.roughness, group.material.clearCoatRoughness)
        shaded, group_error = _shade_cell(model, pixels, settings, ibl, sampler, (*seed, step), raw=raw)
        out[group.rows] = shaded
        if error is not None:
            error[group.rows] = group_error
        if progress is not None:
            progress(len(group.rows) / count)
    return out, error


REFERENCE_BLOCKS = 8  # reference mode shades a cell in at least this many row blocks: tasks for the workers


@dataclass
class _Scene:
    """What shading one sphere needs; module state in forked workers (no pickling)."""

    models: list
    raw: list  # each material's (roughness, clearCoatRoughness) before the clamp, or None
    textured: dict
    settings: PreviewSettings
    ibl: IblLighting | None
    sampler: EnvironmentSampler | None
    dfg: DfgTable


def _shade_sphere(scene: _Scene, index: int, hits, seed: tuple, report=None):
    """(radiance, standard error) of sphere `index` at the visible pixels of `hits`."""
    settings = scene.settings
    reference = settings.mode == "reference"
    if index in scene.textured:
        material, textures = scene.textured[index]
        return _shade_textured(material, textures, hits, settings, scene.ibl, scene.sampler, scene.dfg, seed,
                               report if reference else None)
    return _shade_cell(scene.models[index], hits, settings, scene.ibl, scene.sampler, seed,
                       report if reference else None, scene.raw[index])


def _band_hits(settings: PreviewSettings, band: slice, shading: bool = False):
    """The rows' hits; for shading in the fast mode with the engine's anti-aliasing, with the
    normal's variation across pixels."""
    hits = intersect_unit_sphere(*primary_rays(settings.cell, settings.cell, settings.fov_deg, band))
    if shading and settings.mode == "fast" and settings.specular_aa and hits.mask.any():
        hits.variation = normal_variation(settings.cell, settings.cell, settings.fov_deg, band, hits)
    return hits


def _fill_backgrounds(settings: PreviewSettings, environment: Environment, blocks: list, radiance: NDArray,
                      alpha: NDArray, place: Callable, spheres: int, cells: int) -> None:
    """The background and coverage of every cell, block of rows by block; a sheet's last cells,
    with no sphere, show the view behind the spheres (transparent with settings.alpha)."""
    for _, top, bottom in blocks:
        hits = _band_hits(settings, slice(top, bottom))
        background = np.zeros(hits.mask.shape + (3,), np.float32)
        if not settings.alpha:  # only where no sphere covers it
            background[~hits.mask] = environment.lookup(hits.background[~hits.mask])
        for index in range(spheres):
            radiance[place(index, top, bottom)] = background
            alpha[place(index, top, bottom)] = hits.mask
        if spheres < cells and not settings.alpha:
            empty = environment.lookup(hits.background.reshape(-1, 3)).reshape(background.shape)
            for index in range(spheres, cells):
                radiance[place(index, top, bottom)] = empty


def render_preview(materials: list[ShadingInputs], settings: PreviewSettings, environment: NDArray | Environment,
                   dfg: DfgTable, ibl: IblLighting | None = None,
                   progress: Callable[[int], None] | None = None,
                   textured: dict[int, tuple[Material, SphereTextures]] | None = None,
                   roughness: list[tuple[float, float]] | None = None) -> PreviewImage:
    """Render spheres in a grid (row-major, `settings.columns` wide) under an environment (a
    lat-long image, or an Environment of either layout): the background, and in reference mode
    the light (a cube is resampled to lat-long for the sampler). Cells are shaded in blocks of
    rows of about BLOCK_PIXELS pixels (reference mode: at least REFERENCE_BLOCKS a cell), which
    bounds memory at any size. `textured` gives, by sphere index, the material and textures of
    the spheres that have textures. With settings.jobs > 1, reference mode shades the blocks in
    that many processes, to the same bytes (each block's seed is its own, whoever shades it).
    `roughness`: each material's (roughness, clearCoatRoughness) before the renderer's clamp, for
    the fast mode's anti-aliasing (None: the clamped inputs')."""
    textured = textured or {}
    if isinstance(environment, np.ndarray):
        environment = Environment("latlong", environment)
    cell = settings.cell
    columns = max(1, min(settings.columns, len(materials)))
    rows = int(np.ceil(len(materials) / columns))
    reference = settings.mode == "reference"
    step = max(1, BLOCK_PIXELS // cell)
    if reference:
        step = max(1, min(step, -(-cell // REFERENCE_BLOCKS)))
    blocks = [(block, top, min(top + step, cell)) for block, top in enumerate(range(0, cell, step))]
    tasks = [(block, top, bottom, index) for block, top, bottom in blocks for index in range(len(materials))]
    parallel = reference and settings.jobs > 1 and len(tasks) > 1
    zeros = shared_zeros if parallel else np.zeros  # (the workers shade into the shared image)
    radiance = zeros((rows * cell, columns * cell, 3), np.float32)
    alpha = np.zeros((rows * cell, columns * cell), np.float32)
    error = zeros(radiance.shape, np.float32) if reference else None
    sampler = _reference_sampler(environment) if reference else None
    models = [SurfaceModel(inputs, dfg, settings.energy_compensation, settings.diffuse_model) for inputs in materials]
    raw = roughness or [(m.perceptual_roughness, m.clear_coat_perceptual_roughness) for m in materials]
    scene = _Scene(models, raw, textured, settings, ibl, sampler, dfg)

    def place(index, top, bottom):
        r, c = divmod(index, columns)
        return slice(r * cell + top, r * cell + bottom), slice(c * cell, (c + 1) * cell)

    _fill_backgrounds(settings, environment, blocks, radiance, alpha, place, len(models), rows * columns)

    def shade(task: tuple, report=None) -> bool:
        """Shade one sphere's rows (the seed is the block's own, whoever shades it); whether any
        pixel of them shows the sphere."""
        block, top, bottom, index = task
        hits = _band_hits(settings, slice(top, bottom), shading=True)
        if not hits.mask.any():
            return False
        shaded, cell_error = _shade_sphere(scene, index, hits, (settings.seed, index, block), report)
        where = place(index, top, bottom)
        radiance[where][hits.mask] = shaded
        if reference:
            error[where][hits.mask] = cell_error
        return True

    if parallel:  # this process and jobs - 1 forked ones, each taking the next block as it is free
        if importing():
            colour()  # a thread still importing colour-science would leave the children its lock
        share_work(len(tasks), lambda i: shade(tasks[i]), settings.jobs,
                   None if progress is None else lambda i: progress(tasks[i][2] - tasks[i][1]))
    else:
        for task in tasks:
            _, top, bottom, index = task
            report = None if progress is None else (lambda share, rows=bottom - top: progress(rows * share))
            if not (shade(task, report) and reference) and progress is not None:
                progress(bottom - top)  # rows of this sphere's cell done
    covered = alpha if settings.alpha else np.ones_like(alpha)
    return PreviewImage(radiance, covered, error, alpha > 0)


def error_metrics(test: NDArray, reference: NDArray, mask: NDArray) -> dict:
    """RMSE, max absolute error and PSNR (peak: the reference's largest value) over masked pixels."""
    difference = (test - reference)[mask]
    rmse = float(np.sqrt(np.mean(difference**2))) if difference.size else 0.0
    peak = float(np.max(reference[mask])) if difference.size else 0.0
    psnr = float(20 * np.log10(peak / rmse)) if rmse > 0 and peak > 0 else float("inf")
    return {"rmse": rmse, "max_error": float(np.max(np.abs(difference))) if difference.size else 0.0,
            "psnr_db": psnr, "peak": peak}
