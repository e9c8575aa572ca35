"""Preview: speed of the fast mode, and error and time of the reference mode per spp.

Scene: one sphere (128 x 128 unless --size) of each library material under the sky-plus-sun map
(128x64 sky so the references stay cheap; --width to change). Reference-mode error is measured
against a 4096-spp render of the same scene (its own noise is then 1/4 of 256 spp's at most);
fast-mode error (the split-sum approximation) against the same.

Run by hand: python benchmarks/preview_accuracy.py [--size 128] [--width 256]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from pbrtool.ibl import dfg, procedural
from pbrtool.ibl.environment import Environment
from pbrtool.ibl.irradiance import sh_irradiance
from pbrtool.ibl.prefilter import PrefilterQuality, prefilter_levels
from pbrtool.material.derived import shading_inputs
from pbrtool.material.loading import load_material
from pbrtool.render.model import DfgTable
from pbrtool.render.preview import PreviewSettings, error_metrics, render_preview
from pbrtool.render.split_sum import IblLighting

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--width", type=int, default=256)
    parser.add_argument("--materials", default="gold,copper,plastic,skin,car_paint,brushed_aluminum")
    args = parser.parse_args()
    env_image = procedural.sky_with_sun(args.width)
    table = DfgTable(dfg.bake(64, cloth=True))
    materials = [shading_inputs(load_material((ROOT / "materials" / f"{m}.json").read_bytes()).material)
                 for m in args.materials.split(",")]
    env = Environment("latlong", env_image)
    start = time.perf_counter()
    result = prefilter_levels(env, 128, 5, quality=PrefilterQuality("draft", finest=256))
    ibl = IblLighting(result.levels, result.roughness, sh_irradiance(env))
    prefilter_time = time.perf_counter() - start
    settings = PreviewSettings(cell=args.size, columns=len(materials), mode="fast")
    start = time.perf_counter()
    fast = render_preview(materials, settings, env_image, table, ibl)
    fast_time = time.perf_counter() - start
    settings.mode = "reference"
    settings.spp = 4096
    truth = render_preview(materials, settings, env_image, table)
    mask = truth.sphere_mask
    print(f"{len(materials)} spheres of {args.size}x{args.size} under sky_with_sun({args.width}); "
          f"reference truth: 4096 spp")
    print(f"fast mode: shading {fast_time:.2f} s (+ prefilter {prefilter_time:.2f} s); "
          f"vs truth: {error_metrics(fast.radiance, truth.radiance, mask)}")
    print("| spp | time (s) | RMSE vs 4096 spp | mean estimated std. error | PSNR (dB) |")
    print("|---|---|---|---|---|")
    for spp in (16, 64, 256, 1024):
        settings.spp = spp
        settings.seed = 1
        start = time.perf_counter()
        image = render_preview(materials, settings, env_image, table)
        seconds = time.perf_counter() - start
        metrics = error_metrics(image.radiance, truth.radiance, mask)
        stderr = float(np.sqrt(np.mean(image.standard_error[mask] ** 2)))
        print(f"| {spp} | {seconds:.2f} | {metrics['rmse']:.4g} | {stderr:.4g} | {metrics['psnr_db']:.1f} |")
    print("per material, fast vs truth (relative RMSE over the sphere):")
    for index, name in enumerate(args.materials.split(",")):
        block = (slice(None), slice(index * args.size, (index + 1) * args.size))
        m = mask[block]
        a, b = fast.radiance[block][m], truth.radiance[block][m]
        print(f"  {name}: {np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b ** 2)):.3f}")


if __name__ == "__main__":
    main()
