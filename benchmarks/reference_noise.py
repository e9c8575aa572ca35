"""Reference-mode noise and time at equal scene with Mitsuba 3, for the "equal noise" comparison.

Scene: a 128 x 128 orthographic view of a unit GGX conductor sphere (alpha 0.0625, reflectance
(1, 0.69, 0.28) linear) under `pbrtool env sky --width 256`. Noise: RMS over the sphere's inner
disk of the difference of two renders with different seeds, divided by sqrt(2).

Run by hand: python benchmarks/reference_noise.py [--env sky256.exr] [--mitsuba]
(--mitsuba needs `pip install mitsuba`; its LLVM variant is used when it runs, else scalar_rgb)
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from pbrtool.ibl import dfg, procedural
from pbrtool.io.images import write_exr
from pbrtool.material.derived import shading_inputs
from pbrtool.material.schema import Material
from pbrtool.render.model import DfgTable
from pbrtool.render.preview import PreviewSettings, render_preview

SIZE = 128


def disk_mask() -> np.ndarray:
    y, x = np.mgrid[0:SIZE, 0:SIZE]
    xx = -1.05 + 2.1 * (x + 0.5) / SIZE
    yy = 1.05 - 2.1 * (y + 0.5) / SIZE
    return xx**2 + yy**2 < 0.95


def ours(env: np.ndarray, spp: int) -> tuple[float, float, np.ndarray]:
    table = DfgTable(dfg.bake(64))
    material = shading_inputs(Material.model_validate(
        {"baseColor": {"linear": [1.0, 0.69, 0.28]}, "metallic": 1, "roughness": 0.25}))
    images, seconds = [], 0.0
    for seed in (2, 3):
        start = time.perf_counter()
        images.append(render_preview([material], PreviewSettings(cell=SIZE, mode="reference", spp=spp, seed=seed),
                                     env, table).radiance)
        seconds = time.perf_counter() - start
    mask = disk_mask()
    return seconds, float(np.sqrt(np.mean((images[0] - images[1])[mask] ** 2) / 2)), images[0][mask].mean(axis=0)


MITSUBA = '''
import sys, time, numpy as np, mitsuba as mi
variant, spp, path = sys.argv[1], int(sys.argv[2]), sys.argv[3]
mi.set_variant(variant)
T = mi.ScalarTransform4f
scene = mi.load_dict({"type": "scene",
    "integrator": {"type": "direct"},
    "sensor": {"type": "orthographic",
               "to_world": T().look_at(origin=[0, 0, 5], target=[0, 0, 0], up=[0, 1, 0]) @ T().scale([1.05, 1.05, 1]),
               "film": {"type": "hdrfilm", "width": 128, "height": 128, "rfilter": {"type": "box"}},
               "sampler": {"type": "independent", "sample_count": spp}},
    "sphere": {"type": "sphere", "bsdf": {"type": "roughconductor", "distribution": "ggx", "alpha": 0.0625,
               "specular_reflectance": {"type": "rgb", "value": [1.0, 0.69, 0.28]}}},
    "env": {"type": "envmap", "filename": path}})
np.array(mi.render(scene, spp=spp, seed=1))
t = time.perf_counter(); a = np.array(mi.render(scene, spp=spp, seed=2)); t = time.perf_counter() - t
b = np.array(mi.render(scene, spp=spp, seed=3))
np.save(path + ".npy", np.stack([a, b])); print(t)
'''


def mitsuba(env_path: Path, spp: int) -> tuple[str, float, float, np.ndarray] | None:
    mask = disk_mask()
    for variant in ("llvm_ad_rgb", "scalar_rgb"):
        result = subprocess.run(
            ["python", "-c", MITSUBA, variant, str(spp), str(env_path)], capture_output=True, text=True
        )
        if result.returncode == 0:
            a, b = np.load(str(env_path) + ".npy")
            return (
                variant,
                float(result.stdout.split()[-1]),
                float(np.sqrt(np.mean((a - b)[mask] ** 2) / 2)),
                a[mask].mean(axis=0),
            )
    return None


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--mitsuba", action="store_true")
    args = parser.parse_args()
    env = procedural.sky_with_sun(256)
    for spp in (64, 128, 256, 1024):
        seconds, noise, mean = ours(env, spp)
        print(f"pbrtool reference {spp:5d} spp: {seconds:6.2f} s, noise RMS {noise:.3f}, mean {np.round(mean, 3)}")
    if args.mitsuba:
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "sky.exr"
            write_exr(path, env, channels=["R", "G", "B"])
            for spp in (64, 256, 1024):
                found = mitsuba(path, spp)
                if found is None:
                    print("mitsuba could not be run")
                    break
                variant, seconds, noise, mean = found
                print(
                    f"mitsuba {variant} {spp:5d} spp: {seconds:6.2f} s, noise RMS {noise:.3f}, mean {np.round(mean, 3)}"
                )


if __name__ == "__main__":
    main()
