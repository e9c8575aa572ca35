"""Wall time of `pbrtool preview` as a user runs it: a 512 x 512 fast preview of one sphere,
prefiltering on the fly, and with a prebaked `--ibl` file; plus what importing colour-science
alone costs in this environment (it imports SciPy when SciPy is installed, as the test extra does).

Each command runs --runs times in a fresh process; the median and the fastest are printed.

Run by hand: python benchmarks/preview_speed.py [--runs 7] [--material materials/gold.json]
"""

from __future__ import annotations

import argparse
import importlib.util
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def timed(command: list[str], runs: int, cwd: Path) -> tuple[float, float]:
    seconds = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run(command, cwd=cwd, check=True, capture_output=True)
        seconds.append(time.perf_counter() - start)
    return statistics.median(seconds), min(seconds)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--material", default=str(ROOT / "materials" / "gold.json"))
    args = parser.parse_args()
    pbrtool = shutil.which("pbrtool") or sys.exit("pbrtool is not on PATH: pip install -e . first")
    scipy = importlib.util.find_spec("scipy") is not None
    print(f"Python {sys.version.split()[0]}; SciPy installed: {scipy}")
    with tempfile.TemporaryDirectory() as folder:
        here = Path(folder)
        subprocess.run([pbrtool, "env", "studio", "-o", "studio.exr"], cwd=here, check=True, capture_output=True)
        subprocess.run([pbrtool, "prefilter", "studio.exr", "-o", "studio_ibl.exr", "-q"], cwd=here, check=True)
        preview = [pbrtool, "preview", args.material, "--size", "512", "-o", "out.exr", "--png", "out.png", "-q"]
        cases = [
            ("python -c pass", [sys.executable, "-c", "pass"]),
            ("import colour-science", [sys.executable, "-W", "ignore", "-c", "import colour"]),
            ("preview --env studio.exr (prefilters)", preview + ["--env", "studio.exr"]),
            ("preview --ibl studio_ibl.exr", preview + ["--ibl", "studio_ibl.exr"]),
        ]
        print(f"{'command':40s} {'median s':>9s} {'fastest s':>9s}")
        for name, command in cases:
            median, fastest = timed(command, args.runs, here)
            print(f"{name:40s} {median:9.2f} {fastest:9.2f}")


if __name__ == "__main__":
    main()
