"""Preview images: a grid of unit spheres, one material each, under an environment (and an
optional sun), with either integrator. Pure computation: arrays in, arrays out. Float64 shading,
float32 images.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from pbrtool.ibl import envmap
from pbrtool.ibl.environment import Environment
from pbrtool.material.derived import ShadingInputs, shading_inputs
from pbrtool.material.schema import Material
from pbrtool.render.camera import intersect_unit_sphere, primary_rays
from pbrtool.render.model import DfgTable, SurfaceModel
from pbrtool.render.reference import EnvironmentSampler, render_reference
from pbrtool.render.split_sum import IblLighting, shade_split_sum
from pbrtool.render.sun import Sun
from pbrtool.render.textured import SphereTextures, perturbed_normals, sphere_uv, texel_groups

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


def _shade_cell(model: SurfaceModel, hits, settings: PreviewSettings, ibl: IblLighting | None,
                sampler: EnvironmentSampler | None, seed: tuple,
                progress: Callable[[float], None] | None = None) -> tuple[NDArray, NDArray | None]:
    """Radiance (and, in reference mode, standard error) of one sphere's visible pixels;
    `progress(share)` reports the share of those pixels done."""
    error = None
    if settings.mode == "fast":
        shaded = shade_split_sum(model, hits.normal, hits.view, ibl)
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
    for group in texel_groups(material, textures, uv):
        model = SurfaceModel(shading_inputs(group.material), dfg, settings.energy_compensation,
                             settings.diffuse_model, f0_px=group.f0, diffuse_px=group.diffuse)
        pixels = _Pixels(normals[group.rows], hits.view[group.rows])
        step = int(round(group.material.roughness * 1000))
        shaded, group_error = _shade_cell(model, pixels, settings, ibl, sampler, (*seed, step))
        out[group.rows] = shaded
        if error is not None:
            error[group.rows] = group_error
        if progress is not None:
            progress(len(group.rows) / count)
    return out, error


def render_preview(materials: list[ShadingInputs], settings: PreviewSettings, environment: NDArray | Environment,
                   dfg: DfgTable, ibl: IblLighting | None = None,
                   progress: Callable[[int], None] | None = None,
                   textured: dict[int, tuple[Material, SphereTextures]] | None = None) -> PreviewImage:
    """Render spheres in a grid (row-major, `settings.columns` wide) under an environment (a
    lat-long image, or an Environment of either layout): the background, and in reference mode
    the light (a cube is resampled to lat-long for the sampler). Cells are shaded in blocks of
    rows of about BLOCK_PIXELS pixels, which bounds memory at any size. `textured` gives, by
    sphere index, the material and textures of the spheres that have textures."""
    textured = textured or {}
    if isinstance(environment, np.ndarray):
        environment = Environment("latlong", environment)
    cell = settings.cell
    columns = max(1, min(settings.columns, len(materials)))
    rows = int(np.ceil(len(materials) / columns))
    radiance = np.zeros((rows * cell, columns * cell, 3), np.float32)
    alpha = np.zeros((rows * cell, columns * cell), np.float32)
    reference = settings.mode == "reference"
    error = np.zeros_like(radiance) if reference else None
    sampler = _reference_sampler(environment) if reference else None
    models = [SurfaceModel(inputs, dfg, settings.energy_compensation, settings.diffuse_model) for inputs in materials]
    step = max(1, BLOCK_PIXELS // cell)
    for block, top in enumerate(range(0, cell, step)):
        band = slice(top, min(top + step, cell))
        hits = intersect_unit_sphere(*primary_rays(cell, cell, settings.fov_deg, band))
        background = np.zeros(hits.mask.shape + (3,), np.float32)
        if not settings.alpha:  # only where no sphere covers it
            background[~hits.mask] = environment.lookup(hits.background[~hits.mask])
        for index, model in enumerate(models):
            tile = background.copy()
            tile_error = np.zeros_like(tile) if reference else None
            rows = band.stop - band.start
            report = None if progress is None else (lambda share, rows=rows: progress(rows * share))
            if hits.mask.any():
                seed = (settings.seed, index, block)
                if index in textured:
                    material, textures = textured[index]
                    tile[hits.mask], cell_error = _shade_textured(material, textures, hits, settings, ibl, sampler,
                                                                  dfg, seed, report if reference else None)
                else:
                    tile[hits.mask], cell_error = _shade_cell(model, hits, settings, ibl, sampler, seed,
                                                              report if reference else None)
                if reference:
                    tile_error[hits.mask] = cell_error
            if progress is not None and not (reference and hits.mask.any()):
                progress(rows)  # rows of this sphere's cell done
            r, c = divmod(index, columns)
            place = (slice(r * cell + band.start, r * cell + band.stop), slice(c * cell, (c + 1) * cell))
            radiance[place] = tile
            alpha[place] = hits.mask
            if reference:
                error[place] = tile_error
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
