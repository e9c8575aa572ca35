"""Lint speed: start-up of `pbrtool lint one.json`, and 1,000 files in one run.

Run by hand: python benchmarks/lint_speed.py
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def wall(command: list[str], repeat: int) -> list[float]:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run(command, capture_output=True, check=False)
        times.append(time.perf_counter() - start)
    return times


def main() -> None:
    pbrtool = [sys.executable, "-m", "pbrtool"]
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        library = sorted((ROOT / "materials").glob("*.json"))
        for i in range(1000):
            source = json.loads(library[i % len(library)].read_text())
            source["roughness"] = round(0.01 + 0.98 * (i / 999), 4)  # some trip the clamp rule
            (folder / f"m{i:04d}.json").write_text(json.dumps(source, indent=2))
        one = wall([*pbrtool, "lint", str(folder / "m0000.json")], repeat=7)
        many = wall([*pbrtool, "lint", str(folder)], repeat=3)
        base = wall([sys.executable, "-c", "pass"], repeat=7)
    print(f"python start-up alone:        median {statistics.median(base):.3f} s")
    print(f"pbrtool lint one.json:        median {statistics.median(one):.3f} s (min {min(one):.3f})")
    print(f"pbrtool lint 1000 files:      median {statistics.median(many):.3f} s "
          f"({1000 / statistics.median(many):.0f} files/s)")


if __name__ == "__main__":
    main()
