"""The code meets the project's ruff rule set (pyproject.toml: pycodestyle, pyflakes, import
order, bugbear, pyupgrade, McCabe complexity at most 15, line length 120), and commands start
without loading what they do not need."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.common import fast_lane_keeps

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("colour", "scipy", "OpenImageIO", "numpy", "distributed", "tqdm", "pygltflib")


def test_ruff_passes_with_the_project_rules():
    result = subprocess.run([sys.executable, "-m", "ruff", "check", "pbrtool", "tests", "benchmarks", "docs"],
                            cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_no_function_is_more_complex_than_15():
    result = subprocess.run([sys.executable, "-m", "ruff", "check", "--select", "C901", "--output-format", "json",
                             "pbrtool"], cwd=ROOT, capture_output=True, text=True)
    assert json.loads(result.stdout) == []


def _modules_loaded(arguments: list[str], cwd: Path, whole_names: bool = False) -> set[str]:
    """Top-level packages (or, with whole_names, every module) loaded by a real `pbrtool ARGS` process."""
    name = "m" if whole_names else "m.split('.')[0]"
    code = ("import sys\nfrom pbrtool.cli.main import main\nsys.argv = ['pbrtool', *sys.argv[1:]]\n"
            "try:\n    main()\nexcept SystemExit:\n    pass\n"
            f"sys.stderr.write(' '.join(sorted({{{name} for m in sys.modules}})))\n")
    result = subprocess.run([sys.executable, "-c", code, *arguments], cwd=cwd, capture_output=True, text=True)
    return set(result.stderr.split())


COMMANDS_WITHOUT_HEAVY_PACKAGES = [["--help"], ["lint", "materials/gold.json"], ["lint", "materials/"],
                                   ["lint", "--ignore", "PBR203", "--format", "sarif", "materials/"]]


@pytest.mark.parametrize("arguments", fast_lane_keeps(COMMANDS_WITHOUT_HEAVY_PACKAGES))
def test_lint_and_help_load_no_heavy_package(arguments):
    loaded = _modules_loaded(arguments, ROOT)
    assert "pbrtool" in loaded
    assert not loaded & set(HEAVY), sorted(loaded & set(HEAVY))


@pytest.mark.slow  # real processes
def test_the_probe_sees_heavy_packages_where_a_command_needs_them(tmp_path):
    """The check above can fail: `pbrtool env` does load NumPy and OpenImageIO."""
    loaded = _modules_loaded(["env", "white", "--width", "8", "-o", str(tmp_path / "w.exr")], tmp_path)
    assert {"numpy", "OpenImageIO"} <= loaded


PREFILTER_MACHINERY = {"pbrtool.ibl.prefilter", "pbrtool.ibl.convolution", "pbrtool.io.ktx", "pbrtool.io.filament_ibl"}


@pytest.mark.slow  # real processes
def test_a_reference_preview_loads_no_prefilter_machinery(tmp_path):
    """A Monte Carlo preview samples the environment itself: it neither prefilters nor reads engine
    files, so it does not import what those need (part of its start before the first pixel); a
    split-sum preview does, which shows the probe can see them."""
    common = [str(ROOT / "materials" / "gold.json"), "--env", "white", "--size", "16", "--no-png", "--jobs", "1",
              "-q", "-o", str(tmp_path / "p.exr")]
    reference = _modules_loaded(["preview", *common, "--mode", "reference", "--spp", "4"], tmp_path, True)
    assert "pbrtool.render.reference" in reference
    assert not reference & PREFILTER_MACHINERY, sorted(reference & PREFILTER_MACHINERY)
    split_sum = _modules_loaded(["preview", *common], tmp_path, True)
    assert {"pbrtool.ibl.prefilter", "pbrtool.ibl.convolution"} <= split_sum


def test_the_help_summaries_are_the_commands_own_words():
    from pbrtool.cli.main import COMMANDS, SUMMARIES, main

    assert set(SUMMARIES) == set(COMMANDS)
    for name in COMMANDS:
        help_text = " ".join(main.get_command(None, name).help.split())
        assert help_text.startswith(SUMMARIES[name].rstrip(".")), name
