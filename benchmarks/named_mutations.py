"""Apply deliberate bugs, one at a time, to a copy of the source, and
check that the test suite catches each (some test fails). Prints one line per change.

Run by hand: python benchmarks/named_mutations.py [--tests tests/render tests/shading ...]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# (what, file, original text, mutated text)
MUTATIONS = [
    ("SH band factor A2/pi 0.25 -> 0.30", "pbrtool/shading/sh.py",
     "COSINE_LOBE_BANDS = np.array([1.0, 2.0 / 3.0, 0.25])", "COSINE_LOBE_BANDS = np.array([1.0, 2.0 / 3.0, 0.30])"),
    ("sun radiance divided by pi", "pbrtool/render/preview.py",
     "return model.evaluate(n, v, l) * (sun.illuminance * sun.color)",
     "return model.evaluate(n, v, l) * (sun.illuminance * sun.color) / np.pi"),
    ("sun colour replaced by white", "pbrtool/render/sun.py",
     "    return Sun(vector / length, lux, sun_color(kelvin))",
     "    return Sun(vector / length, lux, np.ones(3))"),
    ("exposure without Filament's 1.2", "pbrtool/render/tonemap.py",
     "return 1.0 / (1.2 * 2.0**ev100)", "return 1.0 / (2.0**ev100)"),
    ("ACES filmic replaced by Reinhard", "pbrtool/render/tonemap.py",
     "def aces_filmic(x: NDArray) -> NDArray:",
     "def aces_filmic(x: NDArray) -> NDArray:\n    return np.clip(np.asarray(x) / (1.0 + np.asarray(x)), 0.0, 1.0)"),
    ("clear coat not attenuating the base", "pbrtool/render/split_sum.py",
     "base = base * (1.0 - fc) + fc * ibl.prefiltered(", "base = base + fc * ibl.prefiltered("),
    ("anisotropy with t and b swapped", "pbrtool/render/model.py",
     "                t, b = tangent_frame(n)\n                at, ab",
     "                b, t = tangent_frame(n)\n                at, ab"),
    ("DFG lookup's y scaled by 0.9", "pbrtool/render/model.py",
     "    def lookup(self, n_dot_v: NDArray, roughness: float) -> NDArray:",
     "    def lookup(self, n_dot_v: NDArray, roughness: float) -> NDArray:\n"
     "        return self._lookup(n_dot_v, roughness) * np.array([1.0, 0.9, 1.0])[: self.table.shape[-1]]\n\n"
     "    def _lookup(self, n_dot_v: NDArray, roughness: float) -> NDArray:"),
    ("--compare's reference lit by the studio preset, not the --ibl file", "pbrtool/jobs/preview.py",
     "    environment = _environment(options, prebaked)",
     '    environment = Environment("latlong", load_environment("studio")) if options.compare else '
     "_environment(options, prebaked)"),
]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--tests", nargs="*", default=["tests/render", "tests/shading", "tests/ibl/test_irradiance.py",
                                                       "tests/cli/test_first_day.py", "tests/cli/test_preview.py"])
    parser.add_argument("--only", type=int, default=None, help="Run only mutation number N (from 0).")
    args = parser.parse_args()
    caught = 0
    chosen = MUTATIONS if args.only is None else [MUTATIONS[args.only]]
    for what, file, original, mutated in chosen:
        with tempfile.TemporaryDirectory() as folder:
            copy = Path(folder) / "repo"
            shutil.copytree(ROOT, copy, ignore=shutil.ignore_patterns(".git", "*.egg-info", "__pycache__"))
            path = copy / file
            text = path.read_text()
            if original not in text:
                print(f"?      {what}: the original text is not in {file} (update this script)")
                continue
            path.write_text(text.replace(original, mutated, 1))
            # PYTHONPATH puts the copy before the editable install, for the test processes and the
            # `pbrtool` processes they start alike
            environment = {**os.environ, "PYTHONPATH": str(copy)}
            result = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
                                     *args.tests], cwd=copy, capture_output=True, text=True, env=environment)
            failed = result.returncode != 0
            caught += failed
            line = next((l for l in result.stdout.splitlines() if l.startswith("FAILED")), "")
            print(f"{'caught' if failed else 'MISSED'} {what}" + (f"  ({line[7:].split(' - ')[0]})" if line else ""))
    print(f"{caught} of {len(chosen)} caught")


if __name__ == "__main__":
    main()
