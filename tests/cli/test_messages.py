"""Messages alike across commands: every written file is a "wrote FILE" line, plans print JSON
rather than Python reprs, and --help says what an option takes."""

import json
import subprocess

import pytest

from pbrtool.io.images import read_image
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


def test_compare_says_its_errors_in_units_and_relative_to_the_spheres(tmp_path):
    process = run("preview", MATERIALS / "plastic.json", "--compare", "--size", "24", "--samples", "16", "-o", "c.exr",
                  "--json", cwd=tmp_path)
    metrics = json.loads(process.stdout)["compare"]
    assert metrics["relative_rmse"] == pytest.approx(metrics["rmse"] / metrics["mean_radiance"])
    text = run("preview", MATERIALS / "plastic.json", "--compare", "--size", "24", "--samples", "16", "-o", "c.exr",
               cwd=tmp_path).stdout.splitlines()[-1]
    assert text.startswith("fast vs reference: RMSE ") and "cd/m^2 (" in text
    assert "% of the spheres' mean radiance" in text


@pytest.mark.parametrize("command", [["lint", MATERIALS / "gold.json"], ["show", MATERIALS / "gold.json"]])
def test_json_is_asked_for_with_json_on_every_command(tmp_path, command):
    """--json, as on bake-dfg, prefilter, preview and bake; --format json stays as the older spelling."""
    new = run(*command, "--json", cwd=tmp_path)
    old = run(*command, "--format", "json", cwd=tmp_path)
    assert new.returncode == old.returncode == 0 and json.loads(new.stdout) == json.loads(old.stdout)
    assert "--json" in run(command[0], "--help", cwd=tmp_path).stdout


def test_quiet_says_what_it_leaves_out_on_each_command(tmp_path):
    helps = {name: " ".join(run(name, "--help", cwd=tmp_path).stdout.split()) for name in ("show", "convert", "bake")}
    assert "the exit status says whether the material loads" in helps["show"]
    assert "Do not print the files written" in helps["convert"]
    assert "No progress bar and no summary lines" in helps["bake"]


@pytest.mark.parametrize("arguments", [["prefilter"], ["preview", "--grid", "foo"], ["bake-dfg", "--size", "1"],
                                       ["lint", "--select", "NOPE", "."], ["bogus"], ["prefilter", "--quality", "max"]])
def test_every_usage_error_is_one_error_line_naming_the_help(tmp_path, arguments):
    """click's own usage errors read as pbrtool's: one `Error:` line, exit 2, no usage block."""
    process = run(*arguments, cwd=tmp_path)
    lines = process.stderr.splitlines()
    assert process.returncode == 2 and len(lines) == 1, lines
    assert lines[0].startswith("Error: ") and "--help')" in lines[0]


def test_samples_per_pixel_is_spp_and_samples_its_older_spelling(tmp_path):
    gold = MATERIALS / "gold.json"
    common = ("--mode", "reference", "--size", "16", "--json")
    new = json.loads(run("preview", gold, *common, "--spp", "8", "-o", "a.exr", cwd=tmp_path).stdout)
    old = json.loads(run("preview", gold, *common, "--samples", "8", "-o", "b.exr", cwd=tmp_path).stdout)
    assert new["files"] and old["files"]
    assert (read_image(tmp_path / "a.exr")[0] == read_image(tmp_path / "b.exr")[0]).all()
    both = run("preview", gold, *common, "--spp", "8", "--samples", "16", "-o", "c.exr", cwd=tmp_path)
    assert both.returncode == 2 and "give --spp" in both.stderr and not (tmp_path / "c.exr").exists()
    assert "--samples" not in run("preview", "--help", cwd=tmp_path).stdout


def test_a_folder_named_pbrtool_beside_a_script_is_named_as_the_cause(tmp_path):
    import sys

    (tmp_path / "pbrtool").mkdir()  # a user's output folder, say
    (tmp_path / "script.py").write_text("from pbrtool import api\n")
    process = subprocess.run([sys.executable, "script.py"], cwd=tmp_path, capture_output=True, text=True)
    assert process.returncode == 1
    assert f"a folder named pbrtool ({tmp_path / 'pbrtool'}) shadows the pbrtool package" in process.stderr
