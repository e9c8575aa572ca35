"""pbrtool beside its peers, in one run: Filament's cmgen (Debian's libfilament-tools) where it is
installed, each job's commands alternating, the minimum of `--repeat` runs (wall time, CPU time
and peak memory of the whole process tree), and the ratios: pbrtool / cmgen; pbrtool on
one core / on every core (the 2-core speed-ups); start-up times against their targets; how the
prefilter's cost grows with its output and its input. Mitsuba's reference-render comparison at
equal noise is benchmarks/mitsuba_noise.py.

    python benchmarks/peers.py                # every job, 3 runs each
    python benchmarks/peers.py --repeat 5 --only sh,dfg

Inputs: OpenEXR's captured KernerEnvLatLong (tests/data) resampled by OpenImageIO to 8192x4096,
4096x2048, 2048x1024 and 512x256 in a temporary folder. Times are whole processes, as users run
them, from a shell. pbrtool's modules are byte-compiled first, as pip installs them: a shell
with PYTHONDONTWRITEBYTECODE set (this workplace's) would otherwise compile them at every run.
`--jobs 1` is one process on one core (no colour helper, OpenImageIO on one thread): its CPU
time, printed beside its wall time, shows it.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
KERNER = ROOT / "tests" / "data" / "openexr-images" / "KernerEnvLatLong.exr"
PBRTOOL = str(Path(sys.executable).with_name("pbrtool"))
CMGEN = shutil.which("cmgen")


RESAMPLE = """
import sys
import OpenImageIO as oiio
source = oiio.ImageBuf(sys.argv[1])
width = int(sys.argv[3])
out = oiio.ImageBufAlgo.resize(source, roi=oiio.ROI(0, width, 0, width // 2, 0, 1, 0, 3))
out.set_write_format(oiio.FLOAT)
sys.exit(0 if out.write(sys.argv[2]) else oiio.geterror())
"""


def resampled(folder: Path, width: int) -> Path:
    """KernerEnvLatLong resized by OpenImageIO, in a process of its own: this one stays small, so
    that the peak memory of the processes it starts is theirs (a forked child starts with its
    parent's resident size)."""
    target = folder / f"kerner_{width}.exr"
    subprocess.run([sys.executable, "-c", RESAMPLE, str(KERNER), str(target), str(width)], check=True)
    return target


def timed(command: list[str], cwd: Path) -> tuple[float, float, float]:
    """(wall s, CPU s, peak MiB) of one run of `command`: CPU is user + system of the process and
    the workers it waited for, the peak the largest resident size among them."""
    with tempfile.TemporaryFile() as errors:
        start = time.perf_counter()
        process = subprocess.Popen(command, cwd=cwd, stdout=subprocess.DEVNULL, stderr=errors)
        _, status, usage = os.wait4(process.pid, 0)
        wall = time.perf_counter() - start
        if status != 0:
            errors.seek(0)
            raise SystemExit(f"failed: {' '.join(command)}\n{errors.read().decode()[-2000:]}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024


def cmgen_version() -> str:
    if CMGEN is None:
        return "absent"
    result = subprocess.run(["dpkg-query", "-W", "-f", "${Version}", "libfilament-tools"], capture_output=True,
                            text=True)
    return result.stdout.strip() or "unknown version"


def jobs(folder: Path, maps: dict[int, Path]) -> list[dict]:
    """Each job: its pbrtool command, its peer's (or None), and a goal (ratio, speed-up or time)."""
    p = [PBRTOOL]
    big, small, huge = maps[2048], maps[512], maps[8192]
    sphere = ["preview", str(ROOT / "materials" / "gold.json"), "--env", str(KERNER), "--mode", "reference",
              "--spp", "64", "--size", "256", "--no-png", "--no-labels", "-q", "-o", "sphere.exr"]
    return [
        {"key": "dfg", "name": "DFG 128x128 multiscatter, end to end",
         "pbrtool": p + ["bake-dfg", "--size", "128", "-q", "-o", "dfg.exr"],
         "peer": [CMGEN, "-q", "--ibl-dfg=dfg_cmgen.exr", "--ibl-dfg-multiscatter", "--size=128"], "goal": 2.0},
        {"key": "sh", "name": "SH 3 bands of 2048x1024 (prefilter --sh-only)",
         "pbrtool": p + ["prefilter", str(big), "--sh-only", "--sh", "sh.json", "-q"],
         "peer": [CMGEN, "-q", "--sh=3", "--sh-output=sh.txt", str(big)], "goal": 1.5},
        {"key": "prefilter", "name": "prefilter 2048x1024 -> 256 faces, 5 levels (KTX)",
         "pbrtool": p + ["prefilter", str(big), "--format", "ktx", "--size", "256", "-q", "-o", "ours_big"],
         "peer": [CMGEN, "-q", "-f", "ktx", "--size=256", "-x", "theirs_big", str(big)], "goal": 1.0},
        {"key": "prefilter-small", "name": "prefilter 512x256 -> 256 faces, 5 levels (KTX)",
         "pbrtool": p + ["prefilter", str(small), "--format", "ktx", "--size", "256", "-q", "-o", "ours_small"],
         "peer": [CMGEN, "-q", "-f", "ktx", "--size=256", "-x", "theirs_small", str(small)], "goal": 1.0},
        {"key": "prefilter-8k", "name": "prefilter 8192x4096 -> 256 faces (CPU time)", "cpu": True,
         "pbrtool": p + ["prefilter", str(huge), "--format", "ktx", "--size", "256", "-q", "-o", "ours_huge"],
         "peer": [CMGEN, "-q", "-f", "ktx", "--size=256", "-x", "theirs_huge", str(huge)], "goal": 1.0},
        {"key": "speedup-prefilter", "name": "prefilter 2048x1024 -> 256 faces, --jobs 1 / --jobs 2",
         "pbrtool": p + ["prefilter", str(big), "--format", "ktx", "--size", "256", "-q", "-o", "ours_jobs"],
         "speedup": 1.7},
        {"key": "speedup-prefilter-512", "name": "prefilter 2048x1024 -> 512 faces, --jobs 1 / --jobs 2",
         "pbrtool": p + ["prefilter", str(big), "--format", "ktx", "--size", "512", "-q", "-o", "ours_jobs512"],
         "speedup": 1.7},
        {"key": "speedup-reference", "name": "reference sphere (gold, KernerEnv, 256 px, 64 spp), --jobs 1 / 2",
         "pbrtool": p + sphere, "speedup": 1.7},
        {"key": "help", "name": "pbrtool --help", "pbrtool": p + ["--help"], "peer": None, "target": 0.15},
        {"key": "lint", "name": "pbrtool lint one.json", "pbrtool": p + ["lint", str(ROOT / "materials" / "gold.json")],
         "peer": None, "target": 0.2, "floor": [sys.executable, "-c", FLOOR]},
    ]


# The floor under `pbrtool lint one.json`: what any click command that validates with a pydantic
# model pays before its own work, as pbrtool's command line sets it up (no pydantic plugins, no
# garbage collection while importing): Python, click, pydantic, one model, one validation.
FLOOR = """
import gc, os
os.environ.setdefault("PYDANTIC_DISABLE_PLUGINS", "__all__")
gc.disable()
import json, pathlib
import click
from pydantic import BaseModel
class One(BaseModel):
    x: float = 0.0
One.model_validate(json.loads('{"x": 1.0}'))
"""


# The machine's own limit on 2-core speed-ups: the prefilter's inner loop (clip, truncation and
# a table gather over one chunk of float32s, convolution.PAIRS_PER_CHUNK, as
# convolution.KernelTable.lookup makes them) alone and as two processes at once. On a virtual
# machine the second core may share memory bandwidth and cache, or be taken by the host (its
# "steal" time, /proc/stat).
CEILING = """
import sys, time
import numpy as np
rng = np.random.default_rng(0)
table = rng.random(4098).astype(np.float32)
positions = (rng.random(PAIRS) * 4000).astype(np.float32)
entries = np.empty(positions.shape, np.int32)
out = np.empty(positions.shape, np.float32)
start = time.perf_counter()
for _ in range(REPEATS):
    np.clip(positions, -1.0, 4096.0, out=positions)
    np.copyto(entries, positions, casting="unsafe")
    np.take(table, entries, out=out, mode="wrap")
print(time.perf_counter() - start)
"""


def _steal_ticks() -> tuple[int, int]:
    """(stolen, all) CPU ticks so far (Linux /proc/stat; zeros elsewhere)."""
    try:
        fields = [int(v) for v in Path("/proc/stat").read_text().split("\n")[0].split()[1:]]
    except (OSError, ValueError):
        return 0, 0
    return (fields[7] if len(fields) > 7 else 0), sum(fields[:8])


def _ceiling(repeat: int) -> str:
    from pbrtool.ibl.convolution import PAIRS_PER_CHUNK  # noqa: PLC0415 - the loop's own chunk

    repeats = max(1, (40 << 21) // PAIRS_PER_CHUNK)  # 80M values in all
    script = CEILING.replace("PAIRS", str(PAIRS_PER_CHUNK)).replace("REPEATS", str(repeats))
    alone, together = [], []
    for _ in range(repeat):
        alone.append(float(subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                                          check=True).stdout))
        pair = [subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
                for _ in range(2)]
        together.append(max(float(process.communicate()[0]) for process in pair))
    one, two = min(alone), min(together)
    return (f"| the machine: the prefilter's inner loop (NumPy gather), alone / two processes at once | - | "
            f"{one:.2f} s / {two:.2f} s | {2 * one / two:.2f}x | the most a 2-core speed-up of it can be |")


def _best(runs: list[tuple[float, float, float]]) -> tuple[float, float, float]:
    return min(r[0] for r in runs), min(r[1] for r in runs), min(r[2] for r in runs)


def _row(job: dict, folder: Path, repeat: int) -> str:
    if "speedup" in job:
        runs = {1: [], 2: []}
        stolen, ticks = _steal_ticks()
        for _ in range(repeat):  # alternating
            for count in runs:
                runs[count].append(timed(job["pbrtool"] + ["--jobs", str(count)], folder))
        stolen_now, ticks_now = _steal_ticks()
        steal = f", {100 * (stolen_now - stolen) / max(ticks_now - ticks, 1):.0f} % stolen" if ticks_now else ""
        (one, one_cpu, _), (two, two_cpu, _) = _best(runs[1]), _best(runs[2])
        speedup = one / two
        return (f"| {job['name']} | - | {one:.2f} s / {two:.2f} s ({one_cpu:.2f} / {two_cpu:.2f} s CPU{steal}) | "
                f"{speedup:.2f}x | >= {job['speedup']}x: {'met' if speedup >= job['speedup'] else 'not met'} |")
    runs = {"pbrtool": [], "peer": [], "floor": []}
    for _ in range(repeat):  # alternating, so that both see the same machine
        if job["peer"] is not None and CMGEN is not None:
            runs["peer"].append(timed(job["peer"], folder))
        if "floor" in job:
            runs["floor"].append(timed(job["floor"], folder))
        runs["pbrtool"].append(timed(job["pbrtool"], folder))
    ours, ours_cpu, ours_peak = _best(runs["pbrtool"])
    if runs["peer"]:
        theirs, theirs_cpu, theirs_peak = _best(runs["peer"])
        ratio = ours_cpu / theirs_cpu if job.get("cpu") else ours / theirs
        verdict = "met" if ratio <= job["goal"] else "not met"
        return (f"| {job['name']} | cmgen {theirs:.2f} s ({theirs_cpu:.2f} s CPU, {theirs_peak:.0f} MiB) | "
                f"{ours:.2f} s ({ours_cpu:.2f} s CPU, {ours_peak:.0f} MiB) | {ratio:.2f}x | "
                f"<= {job['goal']}x: {verdict} |")
    if job["peer"] is not None:
        return f"| {job['name']} | cmgen absent: skipped | {ours:.2f} s | - | - |"
    floor = ""
    if runs["floor"]:  # what the same command would take with nothing of pbrtool's
        under = min(r[0] for r in runs["floor"])
        floor = (f" (the floor, Python + click + pydantic + one model: {under:.2f} s; "
                 f"pbrtool's own: {ours - under:.2f} s)")
    return (f"| {job['name']} | - | {ours:.2f} s{floor} | - | <= {job['target']} s: "
            f"{'met' if ours <= job['target'] else 'not met'} |")


def _scaling(folder: Path, maps: dict[int, Path], repeat: int) -> list[str]:
    """CPU time's growth exponents: in output texels (faces 128, 256, 512 from 2048x1024) and in
    input pixels (2048, 4096, 8192 wide into 256 faces); 1 is linear."""
    def cpu(source: Path, size: int) -> float:
        command = [PBRTOOL, "prefilter", str(source), "--format", "ktx", "--size", str(size), "-q", "-o", "scaling"]
        return min(timed(command, folder)[1] for _ in range(repeat))

    lines = []
    for label, points in (("output faces 128 -> 256 -> 512 (from 2048x1024)",
                           [(6 * f * f, cpu(maps[2048], f)) for f in (128, 256, 512)]),
                          ("input 2048 -> 4096 -> 8192 wide (256 faces)",
                           [(w * w // 2, cpu(maps[w], 256)) for w in (2048, 4096, 8192)])):
        (x0, y0), (x1, y1), (x2, y2) = points
        first, second = np.log(y1 / y0) / np.log(x1 / x0), np.log(y2 / y1) / np.log(x2 / x1)
        times = " / ".join(f"{y:.2f}" for _, y in points)
        lines.append(f"| {label} | {times} s CPU | exponents {first:.2f}, {second:.2f} | <= 1 |")
    return lines


def byte_compiled() -> Path:
    """Byte-compile the pbrtool package the `pbrtool` script imports (where it is); its folder."""
    found = subprocess.run([sys.executable, "-c", "import pbrtool, os; print(os.path.dirname(pbrtool.__file__))"],
                           capture_output=True, text=True, check=True).stdout.strip()
    subprocess.run([sys.executable, "-m", "compileall", "-q", found], check=True)
    return Path(found)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--only", default="",
                        help="comma-separated job keys (dfg, sh, prefilter, scaling, ceiling, ...)")
    args = parser.parse_args()
    wanted = {k for k in args.only.split(",") if k}
    with tempfile.TemporaryDirectory(prefix="pbrtool-peers-") as name:
        folder = Path(name)
        maps = {width: resampled(folder, width) for width in (512, 2048, 4096, 8192)}
        package = byte_compiled()
        print(f"{os.cpu_count()} cores; cmgen {cmgen_version()}; minimum of {args.repeat} runs; "
              f"pbrtool from {package} (byte-compiled)\n")
        print("| job | peer | pbrtool | ratio | goal |")
        print("|---|---|---|---|---|")
        for job in jobs(folder, maps):
            if not wanted or job["key"] in wanted:
                print(_row(job, folder, args.repeat), flush=True)
        if not wanted or "ceiling" in wanted:
            print(_ceiling(args.repeat), flush=True)
        if not wanted or "scaling" in wanted:
            print("\n| prefilter cost | CPU | growth | goal |\n|---|---|---|---|")
            for line in _scaling(folder, maps, args.repeat):
                print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
