"""pbrtool's reference mode beside Mitsuba 3 at equal noise, end to end.

Scene, the same in both: a 128 x 128 orthographic view of a unit sphere (the frame spans
[-1.05, 1.05]), a GGX conductor of alpha 0.0625 (pbrtool: metallic 1, roughness 0.25, base colour
(1, 0.69, 0.28) linear; Mitsuba: `roughconductor`, its Fresnel 1 times that reflectance), under
OpenEXR's captured KernerEnvLatLong (tests/data), directly lit by it (Mitsuba's `direct`
integrator: one bounce, as pbrtool's reference).

Noise, measured the same way for both: two renders with different seeds, the RMS of their
difference / sqrt 2 over the sphere's inner disk (radius 0.95), divided by the mean there.
Time: the whole process as users run it (pbrtool's command line; a Python process that imports
Mitsuba, loads the scene and renders), the minimum of the two seeds' runs. For each noise target
the table takes, for each renderer, the fewest samples per pixel (4, 6, 8, 12, ...: steps of
about sqrt 2) at or below it; a renderer that has not reached it at `--limit` spp, in more time
than the other took, is said to need more than that.

    python benchmarks/mitsuba_noise.py --mitsuba-python /path/to/venv/bin/python

Mitsuba runs in the interpreter given (it has `mitsuba` installed; its `llvm_ad_rgb` variant
when it runs, else `scalar_rgb`, which is slower and said so). On this machine Mitsuba 3.9 /
Dr.Jit 1.5 need LLVM 17 or newer (Debian 12's LLVM 15 cannot select `fminimum`); Mitsuba 3.5.2 /
Dr.Jit 0.4.6 run on LLVM 15 (DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-15.so.1).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from pbrtool.io.images import read_image

ROOT = Path(__file__).resolve().parents[1]
KERNER = ROOT / "tests" / "data" / "openexr-images" / "KernerEnvLatLong.exr"
ENVIRONMENT = str(KERNER)
PBRTOOL = str(Path(sys.executable).with_name("pbrtool"))
SIZE = 128
GOAL_TARGETS = (0.05, 0.025, 0.0165)  # the noise levels the speed goal names
# the captured sun makes the noise heavy-tailed: on KernerEnvLatLong neither renderer reaches the
# goal's levels within 1024 spp, so the table also compares them at levels both reach
TARGETS = (0.20, 0.15, 0.10) + GOAL_TARGETS
MATERIAL = {"baseColor": {"linear": [1.0, 0.69, 0.28]}, "metallic": 1, "roughness": 0.25}

MITSUBA = '''
import sys, numpy as np, mitsuba as mi
variant, spp, seed, env, out = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], sys.argv[5]
mi.set_variant(variant)
T = mi.ScalarTransform4f
view = T.look_at(origin=[0, 0, 5], target=[0, 0, 0], up=[0, 1, 0]) if hasattr(T, "look_at") else \\
    T().look_at(origin=[0, 0, 5], target=[0, 0, 0], up=[0, 1, 0])
scale = T.scale([1.05, 1.05, 1]) if hasattr(T, "scale") else T().scale([1.05, 1.05, 1])
scene = mi.load_dict({"type": "scene", "integrator": {"type": "direct"},
    "sensor": {"type": "orthographic", "to_world": view @ scale,
               "film": {"type": "hdrfilm", "width": SIZE, "height": SIZE, "rfilter": {"type": "box"}},
               "sampler": {"type": "independent", "sample_count": spp}},
    "sphere": {"type": "sphere", "bsdf": {"type": "roughconductor", "distribution": "ggx", "alpha": 0.0625,
               "specular_reflectance": {"type": "rgb", "value": [1.0, 0.69, 0.28]}}},
    "env": {"type": "envmap", "filename": env}})
np.save(out, np.array(mi.render(scene, spp=spp, seed=seed))[..., :3])
'''.replace("SIZE", str(SIZE))


def disk() -> np.ndarray:
    y, x = np.mgrid[0:SIZE, 0:SIZE]
    xx = -1.05 + 2.1 * (x + 0.5) / SIZE
    yy = 1.05 - 2.1 * (y + 0.5) / SIZE
    return xx**2 + yy**2 < 0.95**2


def relative_noise(a: np.ndarray, b: np.ndarray) -> float:
    mask = disk()
    return float(np.sqrt(np.mean((a - b)[mask] ** 2) / 2) / np.mean((a + b)[mask] / 2))


MEANS: dict[str, tuple[int, NDArray]] = {}  # each renderer's latest (spp, mean RGB over the disk)


def _keep_mean(name: str, spp: int, images: list[np.ndarray]) -> None:
    MEANS[name] = (spp, np.mean([image[disk()] for image in images], axis=(0, 1)))


def run(command: list[str], env: dict | None = None) -> float:
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, errors="replace", env=env)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command[:3])} ...: {done.stderr[-1500:]}")
    return time.perf_counter() - start


def pbrtool(folder: Path, spp: int) -> tuple[float, float]:
    material = folder / "conductor.json"
    material.write_text(json.dumps(MATERIAL))
    images, seconds = [], []
    for seed in (1, 2):
        out = folder / f"pbrtool_{spp}_{seed}.exr"
        seconds.append(run([PBRTOOL, "preview", str(material), "--env", ENVIRONMENT, "--mode", "reference",
                            "--spp", str(spp), "--size", str(SIZE), "--seed", str(seed), "--no-png", "--no-labels",
                            "-q", "-o", str(out)]))
        images.append(read_image(out)[0][..., :3].astype(np.float64))
    _keep_mean("pbrtool", spp, images)
    return min(seconds), relative_noise(*images)


def mitsuba(python: str, variant: str, folder: Path, spp: int) -> tuple[float, float]:
    images, seconds = [], []
    for seed in (1, 2):
        out = folder / f"mitsuba_{spp}_{seed}.npy"
        seconds.append(run([python, "-c", MITSUBA, variant, str(spp), str(seed), ENVIRONMENT, str(out)],
                           env=dict(os.environ)))
        images.append(np.load(out).astype(np.float64))
    _keep_mean("Mitsuba", spp, images)
    return min(seconds), relative_noise(*images)


def working_variant(python: str, folder: Path) -> str | None:
    for variant in ("llvm_ad_rgb", "scalar_rgb"):
        try:
            mitsuba(python, variant, folder, 1)
            return variant
        except RuntimeError:
            continue
    return None


def sweep(measures: dict, limit: int) -> dict[str, list[tuple[int, float, float]]]:
    """(spp, seconds, noise) of each renderer at 4, 6, 8, 12, 16, ... spp (steps of about
    sqrt 2) up to `limit`, the renderers alternating at each count; a renderer stops once it
    meets the smallest target."""
    found = {name: [] for name in measures}
    counts = sorted({c for k in range(2, 32) for c in (2**k, 3 * 2 ** (k - 1)) if c <= limit})
    for spp in counts:
        if not measures:
            break
        for name, measure in list(measures.items()):
            seconds, noise = measure(spp)
            found[name].append((spp, seconds, noise))
            print(f"  {name:>8} {spp:5d} spp: {seconds:6.2f} s, relative noise {100 * noise:.2f} %", flush=True)
            if noise <= min(TARGETS):
                del measures[name]
    return found


def at_target(points: list[tuple[int, float, float]], target: float) -> tuple[int, float, float] | None:
    return next((p for p in points if p[2] <= target), None)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--mitsuba-python", default=None, help="an interpreter with Mitsuba 3 installed")
    parser.add_argument("--limit", type=int, default=4096, help="most samples per pixel tried")
    parser.add_argument("--env", default=str(KERNER), help="the environment (an EXR); default KernerEnvLatLong")
    args = parser.parse_args()
    global ENVIRONMENT
    ENVIRONMENT = args.env
    with tempfile.TemporaryDirectory(prefix="pbrtool-mitsuba-") as name:
        folder = Path(name)
        print(f"{os.cpu_count()} cores; pbrtool's reference mode and Mitsuba, alternating:")
        measures = {"pbrtool": lambda spp: pbrtool(folder, spp)}
        variant = None
        if args.mitsuba_python:
            variant = working_variant(args.mitsuba_python, folder)
            if variant is None:
                print("Mitsuba could not be run")
            else:
                print(f"Mitsuba: {variant}")
                measures["Mitsuba"] = lambda spp: mitsuba(args.mitsuba_python, variant, folder, spp)
        found = sweep(measures, args.limit)
        ours, theirs = found["pbrtool"], found.get("Mitsuba", [])
        print(f"\n| relative noise | Mitsuba ({variant or 'not run'}) | pbrtool | ratio | goal |")
        print("|---|---|---|---|---|")
        for target in TARGETS:
            mine, peer = at_target(ours, target), at_target(theirs, target)
            mine_text = f"{mine[1]:.2f} s ({mine[0]} spp, {100 * mine[2]:.2f} %)" if mine else "not reached"
            peer_text = f"{peer[1]:.2f} s ({peer[0]} spp, {100 * peer[2]:.2f} %)" if peer else "-"
            ratio = f"{mine[1] / peer[1]:.2f}x" if mine and peer else "-"
            verdict = ("met" if mine[1] <= peer[1] else "not met") if mine and peer else "-"
            if mine and not peer and theirs and theirs[-1][1] > mine[1]:  # the peer stopped short, later
                last = theirs[-1]
                peer_text = f"more than {last[1]:.2f} s (still {100 * last[2]:.2f} % at {last[0]} spp)"
                ratio, verdict = f"< {mine[1] / last[1]:.2f}x", "met"
            level = f"{100 * target:.2f} %" + (" (goal)" if target in GOAL_TARGETS else "")
            print(f"| {level} | {peer_text} | {mine_text} | {ratio} | <= 1x: {verdict} |")
        if "Mitsuba" in MEANS:  # the two renderers' pictures agree (Mitsuba's conductor Fresnel is not Schlick's)
            (ours_spp, ours_mean), (theirs_spp, theirs_mean) = MEANS["pbrtool"], MEANS["Mitsuba"]
            print(f"\nmean RGB over the disk: pbrtool {np.round(ours_mean, 3).tolist()} ({ours_spp} spp), "
                  f"Mitsuba {np.round(theirs_mean, 3).tolist()} ({theirs_spp} spp)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
