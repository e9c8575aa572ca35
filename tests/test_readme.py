"""The README works exactly as typed: the quick start, every command of every ```sh block (as
real shell commands, with `pbrtool` on PATH, in a fresh folder with the documented setup), and
the Python API script."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from docs.make_preview import quick_start_commands
from pbrtool.io.images import read_image
from tests.readme_commands import EXPECTED_EXIT, NOT_RUN, README, ROOT, make_workspace, readme_commands, shell_runner

BIN = Path(sys.executable).parent  # where the installed `pbrtool` script is


def test_the_readme_lists_the_commands_it_documents():
    commands = readme_commands()
    for name in ("lint", "bake-dfg", "prefilter", "preview", "env"):
        assert any(c.startswith(f"pbrtool {name} ") for c in commands), name
    assert set(NOT_RUN) & set(commands)  # the install and test lines are where the README says


@pytest.mark.slow
def test_quick_start_commands_run_and_write_valid_files(tmp_path):
    commands = quick_start_commands(README)
    assert [c.split()[1] for c in commands] == ["env", "preview", "lint", "bake-dfg"]
    run = shell_runner(tmp_path, BIN, timeout=300)
    (tmp_path / "materials").symlink_to(ROOT / "materials")
    for command in commands:
        result = run(command)
        assert result.returncode == 0, f"{command}\n{result.stdout}\n{result.stderr}"
        assert "Traceback" not in result.stderr
    for name, channels in [("studio.exr", 3), ("preview.exr", 3), ("preview.png", 3), ("dfg.exr", 2)]:
        image, spec = read_image(tmp_path / name)
        assert image.shape[-1] == channels and image.size > 0, name
    assert read_image(tmp_path / "preview.png")[1].format == "uint8"


@pytest.mark.slow
def test_every_readme_shell_command_runs_as_documented(tmp_path):
    """Each line of each ```sh block, in order, in one folder: the exit status the README gives
    (0 unless EXPECTED_EXIT says otherwise), no traceback."""
    run = shell_runner(tmp_path, BIN, timeout=600)
    make_workspace(tmp_path, run)
    ran = 0
    for command in readme_commands():
        if command in NOT_RUN:
            continue
        result = run(command)
        assert result.returncode == EXPECTED_EXIT.get(command, 0), f"{command}\n{result.stdout}\n{result.stderr}"
        assert "Traceback" not in result.stderr, command
        ran += 1
    assert ran >= 25
    # the lint examples that named rules did what they say
    assert "PBR203" in run("pbrtool lint --severity PBR203=error --fail-on warning shot42/").stdout


def python_blocks(readme: Path = README) -> list[str]:
    text = readme.read_text(encoding="utf-8")
    return [block.split("```", 1)[0] for block in text.split("```python\n")[1:]]


@pytest.mark.slow
def test_the_python_api_script_runs(tmp_path):
    (script,) = python_blocks()
    (tmp_path / "materials").symlink_to(ROOT / "materials")
    (tmp_path / "api_example.py").write_text(script)
    result = subprocess.run([sys.executable, "api_example.py"], cwd=tmp_path, capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert "gold roughness 0.25" in out and "DFG max error" in out and "level 4: roughness 1.00" in out
    assert "EV100" in out and "20 files linted: 0 errors" in out
    for name in ("dfg64.exr", "sky256.exr", "sky256_ibl.exr", "gold64.exr", "gold64.png", "gold64_error.exr"):
        assert (tmp_path / name).is_file(), name


# the docs' blocks of pbrtool output, and the command (in the README's workspace) that prints them;
# CONTRIBUTING.md's blocks are the mutation runs (hours on 2 cores) and docs/filament.md's the C++
# recipe, which the engine tests run in its JavaScript form
DOC_OUTPUTS = {"docs/gltf.md": "pbrtool lint BoxTextured.glb"}


@pytest.mark.slow
@pytest.mark.parametrize("document", list(DOC_OUTPUTS))
def test_the_docs_show_what_the_commands_print(tmp_path, document):
    text = (ROOT / document).read_text(encoding="utf-8")
    blocks = [block.split("```", 1)[0] for block in text.split("```\n")[1::2]]
    shown = [line for block in blocks for line in block.splitlines() if line.strip()]
    assert shown, document
    run = shell_runner(tmp_path, BIN, timeout=300)
    make_workspace(tmp_path, run)
    printed = run(DOC_OUTPUTS[document]).stdout.splitlines()
    assert all(line in printed for line in shown), (shown, printed)
