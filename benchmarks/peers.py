"""pbrtool beside its peers, in one run: Filament's cmgen (Debian's libfilament-tools) and Mitsuba 3
where they are installed, each job's commands alternating, the minimum wall time of `--repeat` runs,
and the ratio pbrtool / peer (issue 17's table). Start-up targets have no peer: their target is
printed instead.

    python benchmarks/peers.py                # every job, 3 runs each
    python benchmarks/peers.py --repeat 5 --only sh,dfg

Inputs: OpenEXR's captured KernerEnvLatLong (tests/data) resampled by OpenImageIO to 2048x1024
and 512x256 in a temporary folder. Times are whole processes, as users run them, from a shell.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import OpenImageIO as oiio

ROOT = Path(__file__).resolve().parents[1]
KERNER = ROOT / "tests" / "data" / "openexr-images" / "KernerEnvLatLong.exr"
PBRTOOL = str(Path(sys.executable).with_name("pbrtool"))
CMGEN = shutil.which("cmgen")


def resampled(folder: Path, width: int) -> Path:
    target = folder / f"kerner_{width}.exr"
    source = oiio.ImageBuf(str(KERNER))
    out = oiio.ImageBufAlgo.resize(source, roi=oiio.ROI(0, width, 0, width // 2, 0, 1, 0, 3))
    out.set_write_format(oiio.FLOAT)
    if not out.write(str(target)):
        raise SystemExit(f"cannot write {target}: {oiio.geterror()}")
    return target


def timed(command: list[str], cwd: Path) -> tuple[float, float]:
    """(wall, CPU) seconds of one run of `command` (CPU: user + system of the child)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    result = subprocess.run(command, cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if result.returncode != 0:
        raise SystemExit(f"failed: {' '.join(command)}\n{result.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def cmgen_version() -> str:
    if CMGEN is None:
        return "absent"
    result = subprocess.run(["dpkg-query", "-W", "-f", "${Version}", "libfilament-tools"], capture_output=True,
                            text=True)
    return result.stdout.strip() or "unknown version"


def jobs(folder: Path, big: Path, small: Path) -> list[dict]:
    """Each job: its pbrtool command, its peer's (or None), and a target ratio or time."""
    p = [PBRTOOL]
    return [
        {"key": "dfg", "name": "DFG 128x128 multiscatter, end to end",
         "pbrtool": p + ["bake-dfg", "--size", "128", "-q", "-o", "dfg.exr"],
         "peer": [CMGEN, "-q", "--ibl-dfg=dfg_cmgen.exr", "--ibl-dfg-multiscatter", "--size=128"], "goal": 2.0},
        {"key": "sh", "name": f"SH 3 bands of {big.stem.split('_')[1]}x1024 (prefilter --sh-only)",
         "pbrtool": p + ["prefilter", str(big), "--sh-only", "--sh", "sh.json", "-q"],
         "peer": [CMGEN, "-q", "--sh=3", "--sh-output=sh.txt", str(big)], "goal": 1.5},
        {"key": "prefilter", "name": "prefilter 2048x1024 -> 256 faces, 5 levels (KTX)",
         "pbrtool": p + ["prefilter", str(big), "--format", "ktx", "--size", "256", "-q", "-o", "ours_big"],
         "peer": [CMGEN, "-q", "-f", "ktx", "--size=256", "-x", "theirs_big", str(big)], "goal": 1.0},
        {"key": "prefilter-small", "name": "prefilter 512x256 -> 256 faces, 5 levels (KTX)",
         "pbrtool": p + ["prefilter", str(small), "--format", "ktx", "--size", "256", "-q", "-o", "ours_small"],
         "peer": [CMGEN, "-q", "-f", "ktx", "--size=256", "-x", "theirs_small", str(small)], "goal": 1.0},
        {"key": "help", "name": "pbrtool --help", "pbrtool": p + ["--help"], "peer": None, "target": 0.15},
        {"key": "lint", "name": "pbrtool lint one.json", "pbrtool": p + ["lint", str(ROOT / "materials" / "gold.json")],
         "peer": None, "target": 0.2},
    ]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--only", default="", help="comma-separated job keys (dfg, sh, prefilter, ...)")
    args = parser.parse_args()
    wanted = {k for k in args.only.split(",") if k}
    with tempfile.TemporaryDirectory(prefix="pbrtool-peers-") as name:
        folder = Path(name)
        big, small = resampled(folder, 2048), resampled(folder, 512)
        print(f"{os.cpu_count()} cores; cmgen {cmgen_version()}; Mitsuba 3: not measured here "
              f"(its reference-render comparison is benchmarks/reference_noise.py); minimum of {args.repeat} runs\n")
        print("| job | peer | pbrtool | ratio | goal |")
        print("|---|---|---|---|---|")
        for job in jobs(folder, big, small):
            if wanted and job["key"] not in wanted:
                continue
            runs = {"pbrtool": [], "peer": []}
            for _ in range(args.repeat):  # alternating, so that both see the same machine
                if job["peer"] is not None and CMGEN is not None:
                    runs["peer"].append(timed(job["peer"], folder))
                runs["pbrtool"].append(timed(job["pbrtool"], folder))
            ours = min(w for w, _ in runs["pbrtool"])
            ours_cpu = min(c for _, c in runs["pbrtool"])
            if runs["peer"]:
                theirs = min(w for w, _ in runs["peer"])
                theirs_cpu = min(c for _, c in runs["peer"])
                ratio = ours / theirs
                verdict = "met" if ratio <= job["goal"] else "not met"
                print(f"| {job['name']} | cmgen {theirs:.2f} s ({theirs_cpu:.2f} s CPU) | {ours:.2f} s "
                      f"({ours_cpu:.2f} s CPU) | {ratio:.2f}x | <= {job['goal']}x: {verdict} |")
            elif job["peer"] is not None:
                print(f"| {job['name']} | cmgen absent: skipped | {ours:.2f} s | - | - |")
            else:
                print(f"| {job['name']} | - | {ours:.2f} s | - | <= {job['target']} s: "
                      f"{'met' if ours <= job['target'] else 'not met'} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
