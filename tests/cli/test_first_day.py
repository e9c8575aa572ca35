"""What a look-dev artist and a pipeline engineer trip over on the first day, each as
a real `pbrtool` process: outputs that lint skips, cache keys that hash what a step reads,
exposure from the light, --compare's reference and heatmap, provenance, labels and figures,
progress, the sun, messages, conventions and contact sheets."""

from __future__ import annotations

import hashlib
import json
import os
import pty
import re
import shlex
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tests.common import MATERIALS, PBRTOOL, ROOT, run_pbrtool


def pbrtool(*args, cwd: Path, check: int | None = 0) -> subprocess.CompletedProcess:
    result = run_pbrtool(*args, cwd=cwd, timeout=600)
    if check is not None:
        assert result.returncode == check, result.stdout + result.stderr
    assert "Traceback" not in result.stderr, result.stderr
    return result


def attributes(path: Path) -> dict:
    import OpenImageIO as oiio  # noqa: PLC0415 - reading outputs back

    image = oiio.ImageInput.open(str(path))
    try:
        return {a.name: a.value for a in image.spec().extra_attribs}
    finally:
        image.close()


def pixels(path: Path) -> np.ndarray:
    import OpenImageIO as oiio  # noqa: PLC0415

    return np.asarray(oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT))


def write_scene(folder: Path, **changes) -> Path:
    (folder / "red.json").write_text(json.dumps({"name": "red", "baseColor": changes.pop("color", [0.8, 0.2, 0.2]),
                                                 "roughness": changes.pop("roughness", 0.6)}))
    scene = {"environment": {"path": "white"}, "materials": ["red.json"], "camera": {"size": 16},
             "output": "out", "quality": "draft", **changes}
    (folder / "scene.json").write_text(json.dumps(scene))
    return folder / "scene.json"


# 1. lint and pbrtool's own outputs ------------------------------------------------------------

@pytest.mark.slow
def test_lint_of_a_folder_skips_what_pbrtool_wrote(tmp_path):
    write_scene(tmp_path)
    pbrtool("bake", "-q", "scene.json", cwd=tmp_path)
    pbrtool("lint", "--format", "json", "-o", "report.json", ".", cwd=tmp_path)
    saved = pbrtool("bake-dfg", "--size", "4", "--json", "-o", "d.exr", cwd=tmp_path).stdout
    (tmp_path / "bake.json").write_text(saved)
    result = pbrtool("lint", "--format", "json", ".", cwd=tmp_path)
    report = json.loads(result.stdout)
    linted = sorted(Path(f["path"]).name for f in report["files"])
    assert linted == ["red.json", "scene.json"]
    assert {Path(s["path"]).name for s in report["skipped"]} == {"manifest.json", "environment_sh.json", "report.json",
                                                                 "bake.json"}
    assert all(s["why"] == "written by pbrtool" for s in report["skipped"])


@pytest.mark.slow
def test_exclude_option_setting_and_gitignore(tmp_path):
    (tmp_path / "wip").mkdir()
    (tmp_path / "wip" / "bad.json").write_text('{"roughness": 5}')
    (tmp_path / "ok.json").write_text('{"roughness": 0.5}')
    assert pbrtool("lint", ".", cwd=tmp_path, check=1).returncode == 1
    assert "1 file linted" in pbrtool("lint", "--exclude", "wip/", ".", cwd=tmp_path).stdout
    (tmp_path / "pyproject.toml").write_text('[tool.pbrtool.lint]\nexclude = ["wip/"]\n')
    assert "1 file linted" in pbrtool("lint", ".", cwd=tmp_path).stdout
    (tmp_path / "pyproject.toml").unlink()
    (tmp_path / ".git").mkdir()  # a repository: its .gitignore applies
    (tmp_path / ".gitignore").write_text("wip/\n")
    assert "1 file linted" in pbrtool("lint", ".", cwd=tmp_path).stdout
    assert pbrtool("lint", "--no-gitignore", ".", cwd=tmp_path, check=1).returncode == 1
    # a file named on the command line is linted whatever the patterns say
    assert pbrtool("lint", "wip/bad.json", cwd=tmp_path, check=1).returncode == 1


# 2. cache keys that hash what a step reads -----------------------------------------------------

def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.slow
@pytest.mark.parametrize("change", [{"color": [0.7, 0.2, 0.2]}, {"roughness": 0.62}])
def test_a_material_edit_redoes_only_the_preview(tmp_path, change):
    write_scene(tmp_path)
    pbrtool("bake", "-q", "scene.json", cwd=tmp_path)
    before = {name: sha(tmp_path / "out" / name) for name in ("dfg.exr", "environment_ibl.exr")}
    write_scene(tmp_path, **change)
    plan = pbrtool("plan", "scene.json", cwd=tmp_path).stdout
    assert "environment_ibl.exr: up to date" in plan and "dfg.exr: up to date" in plan
    assert "preview.exr: compute (why: materials changed)" in plan
    baked = pbrtool("bake", "scene.json", cwd=tmp_path).stdout
    assert "up to date: environment_ibl.exr" in baked and "wrote out/preview.exr" in baked.replace("\\", "/")
    assert before == {name: sha(tmp_path / "out" / name) for name in before}


@pytest.mark.slow
def test_an_incremental_rebake_is_byte_identical_to_a_clean_bake(tmp_path):
    """The rebake reads the up-to-date DFG (float32 EXR), SH (JSON) and levels back; a clean bake
    now hands the later steps the same stored values, so the previews agree to the bit."""
    write_scene(tmp_path, environment={"path": "sky"}, sun={"direction": [0.3, 0.8, 0.5]})
    pbrtool("bake", "-q", "scene.json", cwd=tmp_path)
    write_scene(tmp_path, environment={"path": "sky"}, sun={"direction": [0.3, 0.8, 0.5]}, roughness=0.3)
    assert "up to date: dfg.exr" in pbrtool("bake", "scene.json", cwd=tmp_path).stdout
    write_scene(tmp_path, environment={"path": "sky"}, sun={"direction": [0.3, 0.8, 0.5]}, roughness=0.3,
                output="clean")
    pbrtool("bake", "-q", "scene.json", cwd=tmp_path)
    assert np.array_equal(pixels(tmp_path / "out" / "preview.exr"), pixels(tmp_path / "clean" / "preview.exr"))


# 3. exposure ------------------------------------------------------------------------------------

def ev100_of(output: str) -> float:
    return float(re.search(r"EV100 (-?[\d.]+)", output).group(1))


@pytest.mark.slow
def test_one_exposure_per_environment_whatever_is_rendered(tmp_path):
    runs = [[], [MATERIALS / "gold.json"], [MATERIALS / "plastic.json", "--grid", "roughness=0,0.5,1"]]
    values = {ev100_of(pbrtool("preview", *r, "--env", "studio", "--size", "24", "-o", f"p{i}.exr",
                               cwd=tmp_path).stdout) for i, r in enumerate(runs)}
    assert len(values) == 1
    assert attributes(tmp_path / "p1.exr")["pbrtool:ev100"] == pytest.approx(values.pop(), abs=5e-3)


@pytest.mark.slow
def test_incident_metering_of_a_sun_matches_the_light_meter_formula(tmp_path):
    """With only a sun of E lux (black sky) in front of the sphere, an incident meter reads
    EV100 = log2(E_avg 100 / 250), E_avg the illuminance the white sphere's visible normals get on
    average, E (2/3) for a sun behind the camera (mean of n.l over the disk: 2/3)."""
    result = pbrtool("preview", MATERIALS / "plastic.json", "--env", "white", "--env-scale", "0", "--sun", "0,0,1",
                     "--sun-lux", "100000", "--size", "24", "-o", "s.exr", cwd=tmp_path).stdout
    expected = np.log2(1e5 * 2 / 3 * 100 / 250)
    highlight = np.log2(1e5 / np.pi / (1.2 * 4.0))  # exposure * max W <= 4
    assert ev100_of(result) == pytest.approx(max(expected, highlight), abs=0.02)


@pytest.mark.slow
def test_the_readme_scene_is_neither_clipped_nor_black(tmp_path):
    text = (ROOT / "README.md").read_text()
    (tmp_path / "lookdev").mkdir()
    (tmp_path / "lookdev" / "scene.json").write_text(text.split("## Scenes")[1].split("```json")[1].split("```")[0])
    (tmp_path / "materials").symlink_to(MATERIALS)
    document = json.loads((tmp_path / "lookdev" / "scene.json").read_text())
    document.update(camera={"size": 64}, quality="draft", accuracy=None)
    (tmp_path / "lookdev" / "scene.json").write_text(json.dumps(document))
    pbrtool("bake", "-q", "lookdev/scene.json", cwd=tmp_path)
    png = pixels(tmp_path / "lookdev" / "out" / "preview.png")
    assert (png.max(axis=-1) >= 1.0).mean() < 0.02 and (png.max(axis=-1) <= 2 / 255).mean() < 0.02


# 4. --compare -----------------------------------------------------------------------------------

@pytest.mark.slow
def test_compare_writes_the_reference_and_a_heatmap_and_says_how_noisy(tmp_path):
    result = pbrtool("preview", MATERIALS / "gold.json", "--env", "sky", "--compare", "--size", "48", "-o", "c.exr",
                     "--json", cwd=tmp_path)
    document = json.loads(result.stdout)
    names = {Path(f).name for f in document["files"]}
    assert {"c.exr", "c.png", "c_reference.exr", "c_reference.png", "c_reference_stderr.exr", "c_error.exr",
            "c_error.png"} <= names
    metrics = document["compare"]
    assert metrics["reference_spp"] >= 64
    assert metrics["noise_below_a_third"] == (metrics["reference_noise"] <= metrics["rmse"] / 3)
    assert metrics["rmse_noise_corrected"] <= metrics["rmse"]
    heat = pixels(tmp_path / "c_error.png")
    assert heat.shape[0] == 48 + 40 and heat.shape[1] == 48  # the picture and its colour bar
    text = pbrtool("preview", MATERIALS / "gold.json", "--env", "sky", "--compare", "--size", "32", "-o", "d.exr",
                   cwd=tmp_path).stdout
    assert "wrote d_error.png" in text and ("below a third of the error" in text or "corrected for noise" in text)


# 5. provenance ----------------------------------------------------------------------------------

@pytest.mark.slow
def test_outputs_record_the_command_and_their_inputs(tmp_path):
    pbrtool("env", "sky", "--width", "64", "-o", "sky.exr", cwd=tmp_path)
    args = [MATERIALS / "gold.json", "--env", "sky.exr", "--compare", "--samples", "4", "--size", "16", "-o", "g.exr"]
    pbrtool("preview", *args, cwd=tmp_path)
    header = attributes(tmp_path / "g.exr")
    assert header["pbrtool:command"] == shlex.join(["pbrtool", "preview", *map(str, args)])
    assert f"material {MATERIALS / 'gold.json'} sha256:{sha(MATERIALS / 'gold.json')}" in header["pbrtool:inputs"]
    assert f"environment sky.exr sha256:{sha(tmp_path / 'sky.exr')}" in header["pbrtool:inputs"]
    error = attributes(tmp_path / "g_error.exr")
    assert error["pbrtool:mode"] == "compare" and "fast - reference" in error["pbrtool:content"]
    assert "difference" in error["pbrtool:units"]
    pbrtool("prefilter", "sky.exr", "--size", "16", "-o", "s_ibl.exr", "-q", cwd=tmp_path)
    assert f"sha256:{sha(tmp_path / 'sky.exr')}" in attributes(tmp_path / "s_ibl.exr")["pbrtool:inputs"]


# 6. labels and figures --------------------------------------------------------------------------

@pytest.mark.slow  # real processes
def test_a_one_level_file_labels_its_copies_as_the_mirror(tmp_path):
    pbrtool("env", "sky", "--width", "64", "-o", "sky.exr", cwd=tmp_path)
    pbrtool("prefilter", "sky.exr", "--levels", "1", "--size", "16", "-o", "one.exr", "-q", cwd=tmp_path)
    assert set(np.asarray(attributes(tmp_path / "one.exr")["pbrtool:roughness"]).tolist()) == {0.0}


@pytest.mark.slow
def test_half_dfg_reports_the_error_of_what_it_stores(tmp_path):
    half = pbrtool("bake-dfg", "--half", "--json", "-o", "h.exr", cwd=tmp_path)
    full = pbrtool("bake-dfg", "--json", "-o", "f.exr", cwd=tmp_path)
    reported = json.loads(half.stdout)["estimated_max_error"]
    quantization = np.abs(pixels(tmp_path / "h.exr") - pixels(tmp_path / "f.exr")).max(axis=(0, 1))
    assert reported["x"] >= 0.5 * quantization[0] and reported["y"] >= 0.5 * quantization[1]
    assert reported["x"] > 2 * json.loads(full.stdout)["estimated_max_error"]["x"]


@pytest.mark.slow
@pytest.mark.parametrize("fov", ["20", "40", "90", "120"])
def test_perspective_frames_the_sphere_like_the_orthographic_camera(tmp_path, fov):
    """The silhouette is 1/1.05 of the cell wide whatever the field of view: never cropped."""
    pbrtool("preview", MATERIALS / "plastic.json", "--env", "white", "--fov", fov, "--alpha", "--size", "105",
            "-o", "p.exr", "--no-png", cwd=tmp_path)
    coverage = pixels(tmp_path / "p.exr")[..., 3] > 0.5
    rows, columns = np.flatnonzero(coverage.any(axis=1)), np.flatnonzero(coverage.any(axis=0))
    assert rows[0] >= 1 and columns[0] >= 1 and rows[-1] <= 103 and columns[-1] <= 103
    assert abs(len(columns) - 100) <= 2 and abs(len(rows) - 100) <= 2


# 7. progress ------------------------------------------------------------------------------------

def run_on_a_terminal(args: list[str], cwd: Path) -> tuple[int, bytes]:
    main, secondary = pty.openpty()
    process = subprocess.Popen([PBRTOOL, *map(str, args)], cwd=cwd, stdin=secondary, stdout=secondary,
                               stderr=secondary, close_fds=True)
    os.close(secondary)
    output = b""
    while True:
        try:
            chunk = os.read(main, 65536)
        except OSError:
            break
        if not chunk:
            break
        output += chunk
    os.close(main)
    return process.wait(timeout=300), output


@pytest.mark.slow
def test_reference_progress_moves_on_a_terminal_and_not_elsewhere(tmp_path):
    args = ["preview", MATERIALS / "gold.json", "--mode", "reference", "--samples", "256", "--size", "160",
            "-o", "r.exr"]
    code, output = run_on_a_terminal(args, tmp_path)
    assert code == 0
    assert len(set(re.findall(rb"(\d+)%\|", output))) >= 5  # not 0 -> 100 % at once
    _, quiet = run_on_a_terminal([*args, "-q"], tmp_path)
    assert b"%|" not in quiet
    assert "%|" not in pbrtool(*args, cwd=tmp_path).stderr  # stderr not a terminal


# 8. the sun -------------------------------------------------------------------------------------

@pytest.mark.slow
def test_a_zero_sun_direction_is_refused_everywhere(tmp_path):
    write_scene(tmp_path, sun={"direction": [0, 0, 0]})
    lint = pbrtool("lint", "scene.json", cwd=tmp_path, check=1)
    assert "PBR300" in lint.stdout and "cannot be zero" in lint.stdout
    assert "cannot be zero" in pbrtool("plan", "scene.json", cwd=tmp_path, check=1).stderr
    assert "cannot be zero" in pbrtool("bake", "scene.json", cwd=tmp_path, check=1).stderr
    assert not (tmp_path / "out").exists()  # nothing written, so no NaN anywhere
    assert pbrtool("preview", "--sun", "0,0,0", "--size", "16", cwd=tmp_path, check=2).returncode == 2


@pytest.mark.slow
@pytest.mark.parametrize("kelvin", ["1000", "30000", "40000"])
def test_sun_temperatures_leak_no_library_warning(tmp_path, kelvin):
    result = pbrtool("preview", MATERIALS / "plastic.json", "--env", "white", "--sun", "0,1,1", "--sun-kelvin", kelvin,
                     "--size", "16", "-o", "k.exr", cwd=tmp_path)
    assert "Warning" not in result.stderr and "warn" not in result.stderr.lower()


def test_sun_colour_follows_the_black_body():
    """A black body at 1000 K is red (red >> blue), at 40000 K blue (blue > red), and near D65's
    temperature close to white (tests/render/test_physics.py checks illuminant A's chromaticity)."""
    from pbrtool.render.sun import sun_color

    low, mid, high = sun_color(1000), sun_color(6504), sun_color(40000)
    assert low[0] > 3 * low[2] and high[2] > high[0] and np.allclose(mid, 1.0, atol=0.08)


# 9. messages ------------------------------------------------------------------------------------

@pytest.mark.slow
def test_messages_say_what_is_wrong_in_our_words(tmp_path):
    grid = pbrtool("preview", "--grid", "roughness=0,2", "--size", "16", cwd=tmp_path, check=2).stderr
    assert "roughness=2" in grid and "pydantic" not in grid and "validation error" not in grid
    typo = pbrtool("preview", "--env", "studo", "--size", "16", cwd=tmp_path, check=2).stderr
    assert "did you mean 'studio'" in typo
    assert pbrtool("preview", "--env", "nothere.exr", "--size", "16", cwd=tmp_path, check=2).returncode == 2
    shown = pbrtool("show", MATERIALS / "gold.json", cwd=tmp_path).stdout
    assert not re.search(r"^ior\s+1\.5", shown, re.M) and "dielectric_f0" in shown and "not used" in shown
    assert json.loads(pbrtool("show", "--format", "json", MATERIALS / "gold.json", cwd=tmp_path).stdout)["ior"] is None


# 10. conventions --------------------------------------------------------------------------------

@pytest.mark.parametrize("command", [["lint", MATERIALS / "gold.json"], ["env", "white", "--width", "8"],
                                     ["show", MATERIALS / "gold.json"], ["bake-dfg", "--size", "4"]])
@pytest.mark.slow
def test_quiet_prints_nothing(tmp_path, command):
    result = pbrtool(*command, "-q", cwd=tmp_path)
    assert result.stdout == "" and result.stderr == ""


@pytest.mark.slow
def test_plan_is_quiet_too(tmp_path):
    write_scene(tmp_path)
    assert pbrtool("plan", "-q", "scene.json", cwd=tmp_path).stdout == ""


@pytest.mark.slow
def test_json_output_of_the_commands_that_compute(tmp_path):
    pbrtool("env", "white", "--width", "16", "-o", "w.exr", cwd=tmp_path)
    write_scene(tmp_path)
    for command in (["bake-dfg", "--size", "8", "-o", "d.exr"], ["prefilter", "w.exr", "--size", "8", "-o", "i.exr"],
                    ["preview", "--samples", "4", "--mode", "reference", "--size", "16", "-o", "p.exr"],
                    ["bake", "scene.json"]):
        document = json.loads(pbrtool(*command, "--json", cwd=tmp_path).stdout)
        assert document["command"] == command[0] and document["seconds"] >= 0
        files = document.get("files") or [o["file"] for s in document["scenes"] for o in s["outputs"]]
        assert files


def test_every_option_has_help_and_samples_is_one_name():
    from pbrtool.cli.main import COMMANDS, main

    for name in COMMANDS:
        for parameter in main.get_command(None, name).params:
            if parameter.param_type_name == "option":
                assert parameter.help, (name, parameter.opts)
    preview = main.get_command(None, "preview")
    assert {"--samples", "--spp"} <= {o for p in preview.params for o in p.opts}


@pytest.mark.slow  # real processes
def test_sarif_locations_are_relative_to_srcroot(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "m.json").write_text('{"metallic": 0.5}')
    sarif = json.loads(pbrtool("lint", "--format", "sarif", "sub", cwd=tmp_path).stdout)
    run = sarif["runs"][0]
    assert run["originalUriBaseIds"]["%SRCROOT%"]["uri"] == tmp_path.resolve().as_uri() + "/"
    location = run["results"][0]["locations"][0]["physicalLocation"]["artifactLocation"]
    assert location == {"uri": "sub/m.json", "uriBaseId": "%SRCROOT%"}


def test_shell_completion_is_documented_and_works(tmp_path):
    assert "_PBRTOOL_COMPLETE=bash_source pbrtool" in (ROOT / "README.md").read_text()
    script = subprocess.run([PBRTOOL], env={**os.environ, "_PBRTOOL_COMPLETE": "bash_source"}, capture_output=True,
                            text=True).stdout
    assert "complete" in script and "pbrtool" in script


# 11. contact sheets -----------------------------------------------------------------------------

@pytest.mark.slow
def test_many_materials_wrap_into_rows_with_labels(tmp_path):
    files = sorted(MATERIALS.glob("*.json"))
    assert len(files) == 20
    pbrtool("preview", *files, "--env", "studio", "--size", "64", "-o", "sheet.exr", cwd=tmp_path)
    pbrtool("preview", *files, "--env", "studio", "--size", "64", "-o", "plain.exr", "--no-labels", cwd=tmp_path)
    sheet, plain = pixels(tmp_path / "sheet.png"), pixels(tmp_path / "plain.png")
    assert sheet.shape[:2] == (4 * 64, 5 * 64)  # 20 spheres as 5 x 4, not one row of 20
    for index in range(20):
        row, column = divmod(index, 5)
        corner = (slice(row * 64, row * 64 + 14), slice(column * 64, column * 64 + 60))
        assert np.abs(sheet[corner] - plain[corner]).max() > 0.3, index  # text there
        middle = (slice(row * 64 + 30, row * 64 + 50), slice(column * 64 + 20, column * 64 + 44))
        assert np.array_equal(sheet[middle], plain[middle])  # and only there
