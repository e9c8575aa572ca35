import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from pbrtool.cli.main import main
from pbrtool.io.images import write_exr
from pbrtool.jobs.scene import bake_scene
from pbrtool.lint.config import LintConfig
from pbrtool.lint.engine import lint_bytes
from pbrtool.material.schema import Material
from pbrtool.scene.loading import SceneError, load_scene
from pbrtool.scene.plan import make_plan

LIBRARY = Path(__file__).resolve().parents[2] / "materials"


def material(**properties):
    return Material.model_validate(properties)


def test_plan_computes_only_the_levels_the_materials_read():
    plan = make_plan(["chrome"], [material(metallic=1, baseColor=[0.9] * 3, roughness=0.25)])
    prefilter = plan.step("prefilter")
    assert prefilter.parameters["computed"] == [0, 1, 2, 3]  # lod 1.75 reads 1, 2; one either side
    skipped = dict(plan.skipped)
    assert "prefiltered levels [4]" in skipped
    assert "SH irradiance" in skipped and "DFG cloth channel" in skipped
    assert plan.step("dfg").parameters["cloth"] is False


def test_cloth_and_diffuse_bring_their_bakes():
    plan = make_plan(["velvet", "plastic"], [material(shadingModel="cloth", baseColor=[0.5] * 3),
                                             material(baseColor=[0.5] * 3, roughness=0.5)])
    assert plan.step("dfg").parameters["cloth"] is True
    assert "velvet" in plan.step("dfg").reason
    assert "plastic" in plan.step("sh").reason


def test_unlit_only_needs_no_bakes():
    plan = make_plan(["sign"], [material(shadingModel="unlit")])
    assert [s.kind for s in plan.steps] == ["preview"]


def test_accuracy_target_picks_samples_from_the_measured_curves():
    plan = make_plan(["a"], [material(baseColor=[0.5] * 3)], accuracy=1e-4)
    assert plan.step("dfg").parameters["samples"] == 256 and plan.step("dfg").expected_error <= 1e-4
    assert plan.step("prefilter").parameters["quality"] == "high"  # 1e-4 is below every measured figure
    assert any("below the best measured" in note for note in plan.notes)
    coarse = make_plan(["a"], [material(baseColor=[0.5] * 3)], accuracy=2e-2)
    assert coarse.step("dfg").parameters["samples"] == 64
    assert coarse.step("prefilter").parameters["quality"] == "draft"
    middle = make_plan(["a"], [material(baseColor=[0.5] * 3)], accuracy=5e-3)  # draft measured 1.2 % on Stage
    assert middle.step("prefilter").parameters["quality"] == "default"


@pytest.fixture
def scene(tmp_path):
    shutil_copy = lambda name: (tmp_path / name).write_bytes((LIBRARY / name).read_bytes())
    shutil_copy("gold.json")
    shutil_copy("plastic.json")
    write_exr(tmp_path / "sky.exr", np.full((32, 64, 3), 1.0, np.float32) * np.linspace(0.5, 2, 64)[None, :, None])
    document = {"environment": {"path": "sky.exr"}, "materials": ["gold.json", "plastic.json",
                {"name": "red", "baseColor": [0.8, 0.2, 0.2], "roughness": 0.6}], "camera": {"size": 16}}
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(document))
    return path


@pytest.mark.slow
def test_bake_writes_outputs_and_a_manifest_then_does_nothing(scene, monkeypatch):
    import pbrtool.scene.plan as plan_module

    monkeypatch.setattr(plan_module, "FACE", 16)
    loaded = load_scene(scene)
    manifest = bake_scene(loaded)
    out = scene.parent / "out"
    files = {e["file"] for e in manifest["outputs"]}
    assert files == {"dfg.exr", "environment_ibl.exr", "environment_sh.json", "preview.exr"}
    assert (out / "preview.png").exists() and (out / "manifest.json").exists()
    dfg_entry = next(e for e in manifest["outputs"] if e["file"] == "dfg.exr")
    assert dfg_entry["error"]["measured"] and dfg_entry["error"]["max_abs"] < 1e-4
    times = {f: (out / f).stat().st_mtime_ns for f in files}
    messages = []
    again = bake_scene(load_scene(scene), log=messages.append)
    assert messages == ["up to date: nothing to do"] and again == manifest
    assert {f: (out / f).stat().st_mtime_ns for f in files} == times
    # change one material: its bakes and the preview are redone, the DFG table is not
    gold = json.loads((scene.parent / "gold.json").read_text())
    gold["roughness"] = 0.6
    (scene.parent / "gold.json").write_text(json.dumps(gold))
    messages.clear()
    bake_scene(load_scene(scene), log=messages.append)
    assert "up to date: dfg.exr" in messages
    assert any(m.startswith("wrote") and "environment_ibl.exr" in m for m in messages)
    assert any(m.startswith("wrote") and "preview.exr" in m for m in messages)


def test_scene_errors_name_the_file(tmp_path):
    path = tmp_path / "s.json"
    path.write_text('{"environment": {"path": "sky"}, "materials": ["none.json"]}')
    with pytest.raises(SceneError, match="none.json"):
        load_scene(path)
    path.write_text('{"environment": {"path": "sky"}, "materials": [], "output": "o"}')
    with pytest.raises(SceneError, match="/materials"):
        load_scene(path)


def lint(path):
    return lint_bytes(str(path), path.read_bytes(), LintConfig()).findings


def test_scene_lint(tmp_path):
    (tmp_path / "bad_material.json").write_text('{"roughness": 7}')
    write_exr(tmp_path / "sun.exr", np.full((8, 16, 3), 1e5, np.float32))
    path = tmp_path / "s.json"
    path.write_text(
        json.dumps(
            {
                "environment": {"path": "sun.exr"},
                "half": True,
                "materials": ["missing.json", "bad_material.json", {"metallic": 0.5, "baseColor": [0.8] * 3}],
            }
        )
    )
    rules = sorted((f.rule, f.pointer) for f in lint(path))
    assert rules == [
        ("PBR203", "/materials/2/metallic"),
        ("PBR301", "/materials/0"),
        ("PBR302", "/materials/1"),
        ("PBR303", "/half"),
    ]
    path.write_text(json.dumps({"environment": {"path": "nowhere.exr"}, "materials": [{"baseColor": [0.5] * 3}]}))
    assert [f.rule for f in lint(path)] == ["PBR301"]
    path.write_text(json.dumps({"environment": {"path": "studio"}, "materials": [{"baseColor": [0.5] * 3}]}))
    assert lint(path) == []


@pytest.mark.slow
def test_scene_lint_finds_a_stale_bake(scene, monkeypatch):
    monkeypatch.setattr("pbrtool.scene.plan.FACE", 16)
    document = json.loads(scene.read_text())
    document["materials"] = [{"metallic": 1, "baseColor": [0.9] * 3, "roughness": 0.1}]
    scene.write_text(json.dumps(document))
    bake_scene(load_scene(scene))  # computes levels 0-2 only
    assert lint(scene) == []
    document["materials"][0]["roughness"] = 0.9
    scene.write_text(json.dumps(document))
    (finding,) = lint(scene)
    assert finding.rule == "PBR304" and finding.pointer == "/materials/0" and "pbrtool bake" in finding.fix
    # a clear coat rougher than the bake's range is stale too, though the base lobe is not
    document["materials"][0].update(roughness=0.1, clearCoat=1, clearCoatRoughness=0.9)
    scene.write_text(json.dumps(document))
    (finding,) = lint(scene)
    assert finding.rule == "PBR304" and "clear coat roughness 0.9" in finding.message


@pytest.mark.slow
def test_plan_and_bake_commands(scene, monkeypatch):
    monkeypatch.setattr("pbrtool.scene.plan.FACE", 16)
    result = CliRunner().invoke(main, ["plan", str(scene)])
    assert result.exit_code == 0 and "dfg.exr: compute (why: no output yet)" in result.output
    assert "needed for" in result.output
    data = json.loads(CliRunner().invoke(main, ["plan", "--format", "json", str(scene)]).output)
    assert [s["kind"] for s in data["steps"]] == ["dfg", "prefilter", "sh", "preview"]
    broken = scene.parent / "broken.json"
    broken.write_text('{"environment": {"path": "sky"}, "materials": ["nope.json"]}')
    result = CliRunner().invoke(main, ["bake", str(broken), str(scene), "-q"])
    assert result.exit_code == 1 and "nope.json" in result.output
    assert (scene.parent / "out" / "manifest.json").exists()  # the good scene still baked


@pytest.mark.slow
def test_parallel_bake_through_dask_matches_serial(tmp_path, monkeypatch):
    """A local Dask cluster on loopback bakes two scenes to the same bytes as a serial run, and a
    broken scene is reported without stopping the others."""
    pytest.importorskip("distributed")
    for folder in ("serial", "parallel"):
        base = tmp_path / folder
        base.mkdir()
        for name, preset in (("a", "white"), ("b", "sky")):
            (base / f"{name}.json").write_text(
                json.dumps(
                    {
                        "environment": {"path": preset},
                        "quality": "draft",
                        "camera": {"size": 16},
                        "output": f"out_{name}",
                        "materials": [{"baseColor": [0.5, 0.5, 0.5], "roughness": 0.7}],
                    }
                )
            )
        (base / "broken.json").write_text('{"environment": {"path": "sky"}, "materials": ["nope.json"]}')
    serial = CliRunner().invoke(main, ["bake", str(tmp_path / "serial"), "-q"])
    parallel = CliRunner().invoke(main, ["bake", str(tmp_path / "parallel"), "--workers", "2", "-q"])
    assert serial.exit_code == parallel.exit_code == 1
    assert "nope.json" in parallel.output
    for name in ("a", "b"):
        for file in ("dfg.exr", "environment_ibl.exr", "environment_sh.json", "preview.exr", "preview.png"):
            one = (tmp_path / "serial" / f"out_{name}" / file).read_bytes()
            two = (tmp_path / "parallel" / f"out_{name}" / file).read_bytes()
            assert one == two, (name, file)


def test_a_bake_on_one_or_two_processes_writes_the_same_bytes(tmp_path, monkeypatch):
    """--jobs 1 and --jobs 2 (each step's pieces on forked workers, every band however few its
    tiles): the same files, to the byte."""
    from pbrtool.ibl import convolution

    monkeypatch.setattr(convolution, "PARALLEL_MIN_TILES", 1)
    for jobs in ("1", "2"):
        base = tmp_path / jobs
        base.mkdir()
        (base / "a.json").write_text(json.dumps({
            "environment": {"path": "sky"}, "quality": "draft", "camera": {"size": 16}, "output": "out",
            "materials": [{"baseColor": [0.5, 0.5, 0.5], "roughness": 0.4}, {"shadingModel": "cloth",
                                                                           "baseColor": [0.4, 0.2, 0.2]}]}))
        result = CliRunner().invoke(main, ["bake", str(base / "a.json"), "--jobs", jobs, "-q"])
        assert result.exit_code == 0, result.output
    for file in ("dfg.exr", "environment_ibl.exr", "environment_sh.json", "preview.exr", "preview.png"):
        assert (tmp_path / "1" / "out" / file).read_bytes() == (tmp_path / "2" / "out" / file).read_bytes(), file


def test_accuracy_flag_changes_the_plan(scene):
    coarse = json.loads(CliRunner().invoke(main, ["plan", "--format", "json", "--accuracy", "5e-3", str(scene)]).output)
    fine = json.loads(CliRunner().invoke(main, ["plan", "--format", "json", "--accuracy", "1e-4", str(scene)]).output)
    samples = lambda plan: [s["parameters"]["samples"] for s in plan["steps"] if s["kind"] == "dfg"][0]
    assert samples(coarse) < samples(fine)
    assert CliRunner().invoke(main, ["plan", "--accuracy", "0", str(scene)]).exit_code == 2


@pytest.mark.parametrize("output, where", [("/", "a filesystem root"), (".", "the scene's folder"),
                                           ("..", "the scene's folder or one above it")])
def test_an_output_folder_that_would_mix_with_the_inputs_is_refused(tmp_path, output, where):
    scene = tmp_path / "shots" / "scene.json"
    scene.parent.mkdir()
    scene.write_text(json.dumps({"name": "s", "environment": {"path": "white"}, "output": output,
                                 "materials": [{"name": "red", "baseColor": [0.8, 0.2, 0.2]}]}))
    with pytest.raises(SceneError) as caught:
        load_scene(scene)
    assert where in str(caught.value) and "/output" in str(caught.value)
    scene.write_text(scene.read_text().replace(f'"output": "{output}"', '"output": "../renders/shot1"'))
    with pytest.raises(SceneError, match="outside the scene's folder.*--allow-outside"):
        load_scene(scene)  # a sibling folder: only when asked for
    assert load_scene(scene, allow_outside=True).output.resolve() == (tmp_path / "renders" / "shot1").resolve()
    scene.write_text(scene.read_text().replace('"output": "../renders/shot1"', '"output": "renders/shot1"'))
    assert load_scene(scene).output.resolve() == (tmp_path / "shots" / "renders" / "shot1").resolve()
