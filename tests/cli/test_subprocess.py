"""Every command as users run it: a real `pbrtool` process from a shell, its exit status, its
output, and a one-line message (no traceback) for bad input."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from tests.common import ROOT, fast_lane_keeps
from tests.common import run_pbrtool as pbrtool


def assert_clean_failure(result: subprocess.CompletedProcess, code: int, words: str) -> None:
    assert result.returncode == code, result.stdout + result.stderr
    assert "Traceback" not in result.stderr and words in result.stderr, result.stderr
    assert result.stderr.startswith("Error: ") or "Usage:" in result.stderr


@pytest.fixture
def scene(tmp_path) -> Path:
    (tmp_path / "red.json").write_text('{"name": "red", "baseColor": [0.8, 0.2, 0.2], "roughness": 0.6}')
    path = tmp_path / "look.json"
    path.write_text(json.dumps({"environment": {"path": "white"}, "materials": ["red.json", {"metallic": 1}],
                                "camera": {"size": 16}, "output": "out", "quality": "draft"}))
    return path


@pytest.mark.slow
def test_show_prints_the_derived_inputs(tmp_path):
    result = pbrtool("show", str(ROOT / "materials" / "gold.json"), cwd=tmp_path)
    assert result.returncode == 0
    assert "f0                               (1, 0.692071, 0.284647)" in result.stdout
    data = json.loads(pbrtool("show", "--format", "json", "-", cwd=tmp_path, stdin='{"roughness": 0.5}').stdout)
    assert data["alpha"] == 0.25 and data["f0"] == [0.04, 0.04, 0.04]


def test_show_of_a_bad_material_is_exit_1_with_positions(tmp_path):
    (tmp_path / "bad.json").write_text('{\n  "roughness": 2\n}\n')
    assert_clean_failure(pbrtool("show", "bad.json", cwd=tmp_path), 1, "bad.json:2:16")


@pytest.mark.slow
def test_plan_lists_the_steps_as_text_and_json(scene):
    text = pbrtool("plan", scene.name, cwd=scene.parent)
    assert text.returncode == 0 and "dfg.exr: compute (why: no output yet)" in text.stdout
    assert "environment_sh.json: compute" in text.stdout
    steps = json.loads(pbrtool("plan", "--format", "json", scene.name, cwd=scene.parent).stdout)["steps"]
    assert [s["kind"] for s in steps] == ["dfg", "prefilter", "sh", "preview"]


@pytest.mark.slow
def test_bake_writes_the_outputs_and_then_does_nothing(scene):
    first = pbrtool("bake", "-q", scene.name, cwd=scene.parent)
    assert first.returncode == 0, first.stderr
    manifest = json.loads((scene.parent / "out" / "manifest.json").read_text())
    assert {o["file"] for o in manifest["outputs"]} == {"dfg.exr", "environment_ibl.exr", "environment_sh.json",
                                                        "preview.exr"}
    again = pbrtool("bake", scene.name, cwd=scene.parent)
    assert again.returncode == 0 and "up to date: nothing to do" in again.stdout


@pytest.mark.slow
def test_a_scene_that_cannot_be_used_fails_with_its_name(tmp_path):
    (tmp_path / "broken.json").write_text('{"environment": {"path": "nowhere.exr"}, "materials": [{}]}')
    result = pbrtool("bake", "broken.json", cwd=tmp_path)
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert "broken.json" in result.stderr and "nowhere.exr" in result.stderr
    assert_clean_failure(pbrtool("plan", "broken.json", cwd=tmp_path), 1, "nowhere.exr")


@pytest.mark.slow
def test_usage_errors_from_the_jobs_exit_2(tmp_path):
    pbrtool("env", "white", "--width", "16", "-o", "w.exr", cwd=tmp_path)
    assert_clean_failure(pbrtool("prefilter", "w.exr", "--clamp", "-q", cwd=tmp_path), 2, "--clamp")
    assert_clean_failure(pbrtool("prefilter", "w.exr", "-o", "w.exr", cwd=tmp_path), 2, "is the input")
    assert_clean_failure(pbrtool("preview", "--ev100", "3", "--aperture", "2", "--shutter", "1", "--iso", "100",
                                 cwd=tmp_path), 2, "--ev100")
    assert_clean_failure(pbrtool("preview", "--grid", "roughness=0,2", "--size", "16", cwd=tmp_path), 2, "--grid")


@pytest.mark.slow
def test_input_errors_from_the_jobs_exit_1(tmp_path):
    (tmp_path / "junk.exr").write_bytes(b"\x00" * 64)
    assert_clean_failure(pbrtool("prefilter", "junk.exr", cwd=tmp_path), 1, "junk.exr")
    assert_clean_failure(pbrtool("preview", "--env", "junk.exr", "--size", "16", cwd=tmp_path), 1, "junk.exr")
    (tmp_path / "m.json").write_text('{"metallic": "yes"}')
    assert_clean_failure(pbrtool("preview", "m.json", "--size", "16", cwd=tmp_path), 1, "run pbrtool lint m.json")


def test_an_output_that_cannot_be_written_exits_1(tmp_path):
    (tmp_path / "ro").mkdir()
    (tmp_path / "ro").chmod(0o500)
    try:
        result = pbrtool("bake-dfg", "--size", "8", "-q", "-o", "ro/dfg.exr", cwd=tmp_path)
        if result.returncode == 0:  # root ignores permissions
            pytest.skip("running as root: the folder is writable anyway")
        assert_clean_failure(result, 1, "dfg")
        lint = pbrtool("lint", "-o", "ro/report.txt", str(ROOT / "materials" / "gold.json"), cwd=tmp_path)
        assert_clean_failure(lint, 1, "cannot write the report")
    finally:
        (tmp_path / "ro").chmod(0o700)


@pytest.mark.slow
def test_an_output_into_a_missing_folder_is_a_usage_error(tmp_path):
    result = pbrtool("bake-dfg", "--size", "8", "-q", "-o", "missing/dfg.exr", cwd=tmp_path)
    assert_clean_failure(result, 2, "the folder missing does not exist")
    lint = pbrtool("lint", "-o", "missing/report.txt", str(ROOT / "materials" / "gold.json"), cwd=tmp_path)
    assert_clean_failure(lint, 2, "the folder missing does not exist")


@pytest.mark.parametrize("args", fast_lane_keeps([["--ignore", "PBR203"], ["--select", "PBR2"],
                                                  ["--severity", "PBR203=error"], ["--ignore", "metallic-not-binary"],
                                                  ["--select", "PBR2,PBR3"]]))
def test_rule_options_know_every_rule_in_a_fresh_process(tmp_path, args):
    """Rule lookups at option parsing must not run before the rules are registered."""
    (tmp_path / "half.json").write_text('{"metallic": 0.5, "baseColor": [0.8, 0.8, 0.8]}')
    result = pbrtool("lint", *args, "half.json", cwd=tmp_path)
    assert result.returncode in (0, 1) and "unknown rule" not in result.stderr, result.stderr
    expected = {"--ignore": "PBR203" not in result.stdout, "--select": "PBR203" in result.stdout,
                "--severity": "error PBR203" in result.stdout}[args[0]]
    assert expected, result.stdout


@pytest.mark.slow  # a real process; the rule options above have the fast lane's one
def test_an_unknown_rule_is_still_a_usage_error(tmp_path):
    (tmp_path / "m.json").write_text("{}")
    result = pbrtool("lint", "--ignore", "PBR999", "m.json", cwd=tmp_path)
    assert result.returncode == 2 and "unknown rule 'PBR999'" in result.stderr
    assert "PBR203 (metallic-not-binary)" in result.stderr  # the known rules are listed


@pytest.mark.slow
def test_a_failed_scene_is_one_error_line_and_a_batch_one_a_scene_and_a_summary(tmp_path):
    (tmp_path / "s.json").write_text('{"environment": {"path": "sky"}, "materials": ["nope.json"]}')
    one = pbrtool("bake", "s.json", cwd=tmp_path)
    assert one.returncode == 1 and one.stderr.splitlines() == [
        "Error: s.json: material 'nope.json' not found (looked for nope.json)"]
    (tmp_path / "t.json").write_text('{"environment": {"path": "sky"}, "materials": ["nope.json"]}')
    batch = pbrtool("bake", ".", cwd=tmp_path).stderr.splitlines()
    assert len(batch) == 3 and all(line.startswith("Error: ") for line in batch)
    assert batch[-1] == "Error: 2 of 2 scenes failed: s.json, t.json"
