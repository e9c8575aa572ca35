"""The README's quick start works exactly as typed, on a fresh folder with the shipped library."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from docs.make_preview import quick_start_commands
from pbrtool.io.images import read_image

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_quick_start_commands_run_and_write_valid_files(tmp_path):
    commands = quick_start_commands(ROOT / "README.md")
    assert [c.split()[1] for c in commands] == ["env", "preview", "lint", "bake-dfg"]
    shutil.copytree(ROOT / "materials", tmp_path / "materials")
    executable = Path(sys.executable).with_name("pbrtool")
    for command in commands:
        line = command.replace("pbrtool", str(executable), 1) if executable.exists() else command
        result = subprocess.run(line, shell=True, cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert result.returncode == 0, f"{command}\n{result.stdout}\n{result.stderr}"
        assert "Traceback" not in result.stderr
    for name, channels in [("studio.exr", 3), ("preview.exr", 3), ("preview.png", 3), ("dfg.exr", 2)]:
        image, spec = read_image(tmp_path / name)
        assert image.shape[-1] == channels and image.size > 0, name
    assert read_image(tmp_path / "preview.png")[1].format == "uint8"
