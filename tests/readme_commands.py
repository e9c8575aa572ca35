"""The README's shell examples, and the documented setup they run in.

Every line of every ```sh block of README.md is a command a user may type. `readme_commands`
returns them in order (comments stripped); `make_workspace` builds the folder they run in: the
shipped material library, the procedural maps the examples name (`studio.exr`, `sky.exr`,
`sky.hdr`), the small material files the lint examples name (`wet_rock.json`, `shot42/`),
Khronos' BoxTextured.glb from tests/data/gltf, the lossy `park.exr` from tests/data/lossy and the
README's scene as `lookdev/scene.json`.
Commands that install or run the test suite itself are not re-run by the tests.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

# lines of the README that the suite does not re-run inside itself, and why
NOT_RUN = {
    'pip install -e ".[test]" && pbrtool lint materials/ && pbrtool bake-dfg': "the install command (CI runs it)",
    "python -m pytest": "the test command itself",
    'python -m pytest -m "not slow"': "the test command itself",
}

# exit status each command is documented to have where it is not 0
EXPECTED_EXIT = {
    "pbrtool lint --severity PBR203=error --fail-on warning shot42/": 1,
}

SETUP = [
    "pbrtool env studio -o studio.exr",
    "pbrtool env sky -o sky.exr",
    "pbrtool env sky --width 512 -o sky512.exr",
]


def readme_commands(readme: Path = README) -> list[str]:
    """Every command line of every ```sh block, in order, without trailing comments."""
    commands, inside = [], False
    for line in readme.read_text(encoding="utf-8").splitlines():
        if line.startswith("```"):
            inside = line.strip() == "```sh"
            continue
        if inside and line.strip() and not line.lstrip().startswith("#"):
            commands.append(line.split("  #", 1)[0].strip())
    return commands


def scene_block(readme: Path = README) -> str:
    """The README's scene file: the ```json block of its "Scenes" section."""
    section = readme.read_text(encoding="utf-8").split("## Scenes", 1)[1]
    return section.split("```json\n", 1)[1].split("```", 1)[0]


def make_workspace(folder: Path, run) -> None:
    """The documented setup: materials/, the maps, wet_rock.json and shot42/ (run(cmd) runs a
    shell command in `folder` and returns its CompletedProcess)."""
    shutil.copytree(ROOT / "materials", folder / "materials")
    shutil.copy(ROOT / "tests" / "data" / "gltf" / "BoxTextured.glb", folder / "BoxTextured.glb")
    shutil.copy(ROOT / "tests" / "data" / "lossy" / "park.exr", folder / "park.exr")  # the cookbook's HDRI
    (folder / "lookdev").mkdir()  # the cookbook's scene: the README's own ("Scenes")
    (folder / "lookdev" / "scene.json").write_text(scene_block())
    (folder / "wet_rock.json").write_text(
        '{"name": "wet rock", "baseColor": "#3a3a38", "metallic": 0.3, "roughness": 0.2}\n')
    (folder / "shot42").mkdir()
    (folder / "shot42" / "rust.json").write_text(
        '{"name": "rust", "baseColor": [0.6, 0.3, 0.2], "metallic": 0.5, "roughness": 0.7}\n')
    for command in SETUP:
        result = run(command)
        assert result.returncode == 0, f"setup: {command}\n{result.stdout}\n{result.stderr}"
    # a Radiance .hdr copy of the sky for the prefilter example that reads .hdr
    import OpenImageIO as oiio  # noqa: PLC0415 - test helper, not library code

    source = oiio.ImageBuf(str(folder / "sky512.exr"))
    assert source.write(str(folder / "sky.hdr")), oiio.geterror()


def shell_runner(folder: Path, executable_dir: Path | None = None, timeout: float = 600):
    """run(cmd): a real shell in `folder`, with `pbrtool` found on PATH."""
    import os

    env = dict(os.environ)
    if executable_dir is not None:
        env["PATH"] = f"{executable_dir}{os.pathsep}{env.get('PATH', '')}"

    def run(command: str) -> subprocess.CompletedProcess:
        return subprocess.run(command, shell=True, cwd=folder, capture_output=True, text=True,
                              timeout=timeout, env=env)

    return run
