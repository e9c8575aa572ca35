"""Prefiltering: relative error against brute force and time, per quality, on the sky-plus-sun
map (a sun of 5e4 about 1.5 degrees across over a sky near 1, a ground checkerboard).

Error: at 400 random directions, |P - P_ref| (max over RGB) / max(P_ref), where P_ref sums every
source texel with its solid angle (pbrtool.ibl.brute_force). Time: the whole prefilter
(resampling, pyramid, every level of a 256-face cube), best of 2, wall clock.

Run by hand: python benchmarks/prefilter_accuracy.py [--width 512]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pbrtool.ibl import prefilter, procedural
from pbrtool.ibl.accuracy import random_directions, relative_error
from pbrtool.ibl.brute_force import irradiance_reference, prefiltered_reference
from pbrtool.ibl.environment import Environment, split_bright
from pbrtool.ibl.irradiance import irradiance_cube, sh_irradiance
from pbrtool.shading import sh

LEVELS = 5
FACE = 256


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--width", type=int, default=512)
    parser.add_argument("--directions", type=int, default=400)
    args = parser.parse_args()
    env = Environment("latlong", procedural.sky_with_sun(args.width))
    d = random_directions(args.directions)
    roughness = prefilter.level_roughness(LEVELS)
    references = {k: prefiltered_reference(d, env, r * r) for k, r in enumerate(roughness) if k}
    smooth, lights = split_bright(env)
    pyramid = prefilter.SmoothPyramid.build(smooth, prefilter._source_size(env, FACE))
    print(f"sky with sun {args.width}x{args.width // 2}, {lights.count} sun texels; cube {FACE}, {LEVELS} levels")
    print(
        "| quality (nodes/texel at level 1, x2 per level) | level: median / p90 relative error | whole prefilter (s) |"
    )
    print("|---|---|---|")
    for name, samples in [("draft", 24), ("", 48), ("default", 64), ("", 128), ("high", 256)]:
        cells = []
        for k in range(1, LEVELS):
            r = roughness[k]
            value = prefilter.prefilter_directions(d, r * r, pyramid, lights, min(samples << (k - 1), 1024))
            error = relative_error(value, references[k])
            cells.append(f"r={r:.2f}: {100 * np.median(error):.2f} / {100 * np.percentile(error, 90):.2f} %")
        best = float("inf")
        for _ in range(2):
            start = time.perf_counter()
            prefilter.prefilter_levels(env, FACE, LEVELS, quality=prefilter.PrefilterQuality(samples=samples))
            best = min(best, time.perf_counter() - start)
        label = f"{name} ({samples})" if name else str(samples)
        print(f"| {label} | {'; '.join(cells)} | {best:.2f} |")
    reference = irradiance_reference(d, env)
    sh_error = np.abs(sh.evaluate(sh_irradiance(env), d) - reference).max(axis=1) / reference.max(axis=1)
    print(
        f"SH irradiance vs brute force: median {100 * np.median(sh_error):.1f} %, "
        f"p90 {100 * np.percentile(sh_error, 90):.1f} %, max {100 * sh_error.max():.0f} %"
    )
    from pbrtool.ibl import envmap

    cube = irradiance_cube(env, 16)
    dc = envmap.cube_directions(16).reshape(-1, 3)
    dc /= np.linalg.norm(dc, axis=1, keepdims=True)
    ref_cube = irradiance_reference(dc, env)
    cube_error = np.abs(cube.reshape(-1, 3) - ref_cube).max(axis=1) / ref_cube.max(axis=1)
    print(f"irradiance cube vs brute force: max {100 * cube_error.max():.2f} %")


if __name__ == "__main__":
    main()
