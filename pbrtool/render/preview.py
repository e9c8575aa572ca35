"""Preview images: a grid of unit spheres, one material each, under an environment (and an
optional sun), with either integrator. Pure computation: arrays in, arrays out. Float64 shading,
float32 images.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from numpy.typing import NDArray

from pbrtool.ibl import envmap
from pbrtool.ibl.environment import Environment
from pbrtool.material.derived import ShadingInputs
from pbrtool.render.camera import intersect_unit_sphere, primary_rays
from pbrtool.render.model import DfgTable, SurfaceModel
from pbrtool.render.reference import EnvironmentSampler, render_reference
from pbrtool.render.split_sum import IblLighting, shade_split_sum

__all__ = ["Sun", "PreviewSettings", "PreviewImage", "render_preview", "error_metrics"]


@dataclass(frozen=True)
class Sun:
    direction: NDArray  # unit, towards the sun
    illuminance: float  # lux
    color: NDArray  # linear RGB of unit luminance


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


def render_preview(materials: list[ShadingInputs], settings: PreviewSettings, environment: NDArray | Environment,
                   dfg: DfgTable, ibl: IblLighting | None = None,
                   progress: Callable[[int], None] | None = None) -> PreviewImage:
    """Render spheres in a grid (row-major, `settings.columns` wide) under an environment (a
    lat-long image, or an Environment of either layout): the background, and in reference mode
    the light (a cube is resampled to lat-long for the sampler)."""
    if isinstance(environment, np.ndarray):
        environment = Environment("latlong", environment)
    cell = settings.cell
    columns = max(1, min(settings.columns, len(materials)))
    rows = int(np.ceil(len(materials) / columns))
    radiance = np.zeros((rows * cell, columns * cell, 3), np.float32)
    alpha = np.zeros((rows * cell, columns * cell), np.float32)
    error = np.zeros_like(radiance) if settings.mode == "reference" else None
    origins, directions = primary_rays(cell, cell, settings.fov_deg)
    hits = intersect_unit_sphere(origins, directions)
    background = np.zeros((cell, cell, 3), np.float32)
    if not settings.alpha:  # only where no sphere covers it
        background[~hits.mask] = environment.lookup(hits.background[~hits.mask])
    sampler = None
    if settings.mode == "reference":
        if environment.rotation:
            raise ValueError("reference mode takes an unrotated environment")
        image = environment.image
        sampler = EnvironmentSampler(image if environment.layout == "latlong" else envmap.cube_to_latlong(image))
    for index, inputs in enumerate(materials):
        model = SurfaceModel(inputs, dfg, settings.energy_compensation, settings.diffuse_model)
        if settings.mode == "fast":
            shaded = shade_split_sum(model, hits.normal, hits.view, ibl)
            spread = None
        else:
            result = render_reference(model, hits.normal, hits.view, sampler, settings.spp,
                                      seed=settings.seed + index)
            shaded, spread = result.radiance, result.standard_error
        if settings.sun is not None and inputs.shading_model != "unlit":
            shaded = shaded + _sun_light(model, hits.normal, hits.view, settings.sun)
        tile = background.copy()
        tile[hits.mask] = shaded
        r, c = divmod(index, columns)
        block = (slice(r * cell, (r + 1) * cell), slice(c * cell, (c + 1) * cell))
        radiance[block] = tile
        alpha[block] = hits.mask
        if error is not None:
            tile_error = np.zeros((cell, cell, 3))
            tile_error[hits.mask] = spread
            error[block] = tile_error
        if progress is not None:
            progress(1)
    if not settings.alpha:
        covered = np.ones_like(alpha)
    else:
        covered = alpha
    return PreviewImage(radiance, covered, error, alpha > 0)


def error_metrics(test: NDArray, reference: NDArray, mask: NDArray) -> dict:
    """RMSE, max absolute error and PSNR (peak: the reference's largest value) over masked pixels."""
    difference = (test - reference)[mask]
    rmse = float(np.sqrt(np.mean(difference**2))) if difference.size else 0.0
    peak = float(np.max(reference[mask])) if difference.size else 0.0
    psnr = float(20 * np.log10(peak / rmse)) if rmse > 0 and peak > 0 else float("inf")
    return {"rmse": rmse, "max_error": float(np.max(np.abs(difference))) if difference.size else 0.0,
            "psnr_db": psnr, "peak": peak}
