"""Prefiltering on real maps: relative error against brute force, wall time and peak memory, per
map and per quality, beside Filament's cmgen on the same map and the same metric.

Maps: OpenEXR's captured KernerEnv and StageEnv in both layouts (../shared/data, or --maps DIR),
and the built-in sky preset. Output: 256-pixel faces, 5 levels.

Errors, at N random directions d (seeded): |P(d) - P_ref(d)| (max over RGB) / max over RGB of
P_ref(d), where P_ref sums every source texel with its solid angle (pbrtool.ibl.brute_force).
- "method": pbrtool's prefilter evaluated at d as it evaluates a level's texels (the goals' metric;
  no output grid in between).
- "texels": at N random texel centers of each level of the `--format ktx` folder
  (R11F_G11F_B10F, the defaults of both tools): what each tool stores, cmgen beside pbrtool.
Time and memory: the command line as users run it (`pbrtool prefilter MAP --format ktx` and
`cmgen -q -f ktx -x DIR MAP`), one run each, wall clock and peak resident memory of the process.
SH and irradiance: pbrtool's 9 SH coefficients and 32-pixel irradiance cube against brute-force
E/pi at the same directions.

Run by hand (cmgen from Debian's libfilament-tools; its columns are skipped where it is missing):
    python benchmarks/prefilter_accuracy.py [--directions 200] [--qualities draft,default,high]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pbrtool.ibl import envmap, gpu_cube, prefilter
from pbrtool.ibl.accuracy import random_directions, relative_error
from pbrtool.ibl.brute_force import irradiance_reference, prefiltered_reference
from pbrtool.ibl.convolution import ClusterPyramid
from pbrtool.ibl.environment import Environment
from pbrtool.ibl.irradiance import irradiance_cube, sh_irradiance
from pbrtool.ibl.presets import PRESET_WIDTH
from pbrtool.ibl.procedural import PRESETS
from pbrtool.io.filament_ibl import read_filament_ibl
from pbrtool.io.images import write_exr
from pbrtool.jobs.prefilter import read_source
from pbrtool.shading import sh

FACE = 256
LEVELS = 5
SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "openexr-images" / "MultiResolution"
MAPS = ["KernerEnvLatLong.exr", "KernerEnvCube.exr", "StageEnvLatLong.exr", "StageEnvCube.exr"]
PBRTOOL = str(Path(sys.executable).with_name("pbrtool"))


def _peak_kib(pid: int) -> int:
    """VmHWM of a running process: its peak resident memory since it started its program (the
    rusage of a child would also count the benchmark's own memory, copied at fork)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    except (OSError, ValueError):
        pass
    return 0


def run_measured(command: list[str]) -> tuple[float, float] | str:
    """(wall seconds, peak resident MiB) of one run of a command, memory polled every 20 ms; or
    the first line of its error output if it fails."""
    start = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    peak = 0
    while process.poll() is None:
        peak = max(peak, _peak_kib(process.pid))
        time.sleep(0.02)
    seconds = time.perf_counter() - start
    output = process.stdout.read().decode().strip()
    if process.returncode != 0 or "not supported" in output:  # cmgen exits 0 on a layout it cannot read
        return (output.splitlines() or ["failed"])[0]
    return seconds, peak / 1024.0


def texel_errors(levels: list[np.ndarray], mirror: bool, environment: Environment, roughness, count: int,
                 seed: int) -> dict[int, np.ndarray]:
    """Errors at `count` random texel centers of each GPU-face level (1..L-1)."""
    rng = np.random.default_rng(seed)
    errors = {}
    for k in range(1, LEVELS):
        faces = levels[k][..., :3]
        size = faces.shape[1]
        pick = rng.integers(0, 6 * size * size, count)
        d = gpu_cube.face_directions(size, mirror).reshape(-1, 3)[pick]
        value = faces.reshape(-1, 3)[pick].astype(np.float64)
        errors[k] = relative_error(value, prefiltered_reference(d, environment, roughness[k] ** 2))
    return errors


def cells(errors: dict[int, np.ndarray]) -> str:
    return " | ".join(f"{100 * np.median(e):.2f} / {100 * np.percentile(e, 90):.2f} %"
                      for _, e in sorted(errors.items()))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--maps", type=Path, default=SHARED)
    parser.add_argument("--directions", type=int, default=200)
    parser.add_argument("--qualities", default="draft,default,high")
    parser.add_argument("--presets", default="sky,studio")
    args = parser.parse_args()
    cmgen = shutil.which("cmgen")
    roughness = prefilter.level_roughness(LEVELS)
    d = random_directions(args.directions, seed=0)
    header = " | ".join(f"r = {r:.2f}" for r in roughness[1:])
    print(f"| map | tool, quality | metric | {header} | wall time | peak memory |")
    print("|---|---|---|" + "---|" * (LEVELS - 1) + "---|---|")
    work = Path(tempfile.mkdtemp(prefix="prefilter_accuracy_"))
    sources = [(args.maps / name, name) for name in MAPS if (args.maps / name).is_file()]
    for preset in filter(None, args.presets.split(",")):
        path = work / f"{preset}.exr"
        write_exr(path, PRESETS[preset](PRESET_WIDTH), attributes={"textureformat": "LatLong Environment"})
        sources.append((path, f"{preset} preset ({PRESET_WIDTH} x {PRESET_WIDTH // 2})"))
    for path, label in sources:
        environment, _ = read_source(path)
        references = {k: prefiltered_reference(d, environment, roughness[k] ** 2) for k in range(1, LEVELS)}
        pyramid = ClusterPyramid.build(environment)
        for quality in args.qualities.split(","):
            errors = {}
            for k in range(1, LEVELS):
                value = prefilter.prefilter_directions(d, roughness[k] ** 2, pyramid,
                                                       prefilter.PrefilterQuality(quality),
                                                       prefilter.level_spacing("cube", FACE >> k))
                errors[k] = relative_error(value, references[k])
            folder = work / f"{path.stem}_{quality}"
            measured = run_measured([PBRTOOL, "prefilter", str(path), "--format", "ktx", "--quality", quality,
                                     "-o", str(folder), "-q"])
            if isinstance(measured, str):
                raise SystemExit(f"pbrtool prefilter {path} failed: {measured}")
            seconds, memory = measured
            print(f"| {label} | pbrtool {quality} | method | {cells(errors)} | {seconds:.2f} s | {memory:.0f} MiB |")
            if quality == "default":
                ibl = read_filament_ibl(folder)
                stored = texel_errors(ibl.levels, ibl.mirror, environment, roughness, args.directions, 1)
                print(f"| | pbrtool {quality} | texels | {cells(stored)} | | |")
        if cmgen:
            folder = work / f"{path.stem}_cmgen"
            measured = run_measured([cmgen, "-q", "-f", "ktx", "--size", str(FACE), "-x", str(folder), str(path)])
            if isinstance(measured, str):  # cmgen reads lat-long maps and crosses, not 1:6 strips
                print(f"| | cmgen (default) | | cannot read this layout: {measured} | | | | | |")
                measured = None
        if cmgen and measured:
            seconds, memory = measured
            ibl = read_filament_ibl(folder)  # cmgen names the files after the folder
            stored = texel_errors(ibl.levels, True, environment, roughness, args.directions, 1)
            print(f"| | cmgen (default) | texels | {cells(stored)} | {seconds:.2f} s | {memory:.0f} MiB |")
        irradiance = irradiance_reference(d, environment)
        sh_error = relative_error(sh.evaluate(sh_irradiance(environment), d), irradiance)
        cube_error = relative_error(envmap.cube_lookup(irradiance_cube(environment), d), irradiance)
        print(f"|  | SH (9) / irradiance cube (32) | E/pi | SH {100 * np.median(sh_error):.2f} / "
              f"{100 * np.percentile(sh_error, 90):.2f} % (max {100 * sh_error.max():.1f} %) | cube "
              f"{100 * np.median(cube_error):.3f} / {100 * np.percentile(cube_error, 90):.3f} % | | | | |", flush=True)
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
