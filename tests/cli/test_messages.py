"""Messages alike across commands: every written file is a "wrote FILE" line, plans print JSON
rather than Python reprs, and --help says what an option takes."""

import json
import subprocess

import pytest

from tests.common import MATERIALS, PBRTOOL

pytestmark = pytest.mark.slow  # real processes


def run(*arguments, cwd):
    return subprocess.run([PBRTOOL, *map(str, arguments)], capture_output=True, text=True, cwd=cwd)


def test_convert_says_wrote_as_every_command_does(tmp_path):
    process = run("convert", MATERIALS / "gold.json", "-o", "gold.gltf", cwd=tmp_path)
    assert process.returncode == 0 and process.stdout.splitlines() == ["wrote gold.gltf"]


def test_a_plans_parameters_are_json(tmp_path):
    (tmp_path / "scene.json").write_text(json.dumps({"environment": {"path": "sky"},
                                                     "materials": [{"baseColor": [0.5] * 3, "roughness": 0.5}]}))
    lines = run("plan", "scene.json", cwd=tmp_path).stdout.splitlines()
    step = next(line for line in lines if "environment_ibl.exr" in line)
    parameters = json.loads(step.split(": prefilter ", 1)[1].split(", expected error")[0])
    assert parameters["quality"] in ("draft", "default", "high") and "'" not in step


def test_the_prefilter_size_says_what_it_takes(tmp_path):
    text = " ".join(run("prefilter", "--help", cwd=tmp_path).stdout.split())
    assert "--size 4..2048" in text and "a power of two" in text
    assert "about 4x faster" not in text and "in about 2.5x the time" in text
