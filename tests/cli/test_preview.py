import json
import shutil

import numpy as np
import pytest
from click.testing import CliRunner

from pbrtool.cli.main import main
from pbrtool.io.images import read_attributes, read_image
from tests.common import DATA, MATERIALS, ROOT, run_pbrtool


def run(*args):
    return CliRunner().invoke(main, list(args))


def test_default_chart_writes_exr_and_png(here):
    result = run("preview", "--env", "white", "--size", "16")
    assert result.exit_code == 0, result.output
    assert "wrote preview.exr" in result.output and "wrote preview.png" in result.output
    image, spec = read_image(here / "preview.exr")
    assert image.shape == (32, 80, 3) and spec.format == "float"
    picture, spec = read_image(here / "preview.png")
    assert picture.shape == (32, 80, 3) and spec.format == "uint8"
    assert read_attributes(here / "preview.exr")["pbrtool:spheres"] == 10


def test_white_furnace_through_the_command(here, tmp_path):
    (tmp_path / "chrome.json").write_text(json.dumps({"baseColor": [1, 1, 1], "metallic": 1, "roughness": 0.6}))
    assert run("preview", "chrome.json", "--env", "white", "--size", "24", "-q").exit_code == 0
    image, _ = read_image(here / "preview.exr")
    assert np.allclose(image, 1.0, atol=1e-3)  # background and sphere alike


def test_material_grid_alpha_and_reference(here, tmp_path):
    material = tmp_path / "m.json"
    material.write_text(json.dumps({"baseColor": [0.8, 0.3, 0.2], "roughness": 0.5}))
    result = run("preview", str(material), "--env", "sky", "--size", "16", "--grid", "roughness=0.1,0.9",
                 "--grid", "metallic=0,1", "--alpha", "--mode", "reference", "--spp", "8", "-o", "m.exr")
    assert result.exit_code == 0, result.output
    image, _ = read_image(here / "m.exr")
    assert image.shape == (32, 32, 4)
    assert image[0, 0, 3] == 0 and image[8, 8, 3] == 1
    assert (here / "m_stderr.exr").exists() and (here / "m.png").exists()


def test_compare_reports_metrics(here):
    result = run("preview", "--env", "sky", "--size", "16", "--compare", "--spp", "8", "--grid", "roughness=0.3")
    assert result.exit_code == 0, result.output
    assert "RMSE" in result.output and "PSNR" in result.output
    assert (here / "preview_error.exr").exists()


def test_sun_and_exposure(here):
    dark = run("preview", "--env", "white", "--env-scale", "0", "--size", "16", "--grid", "roughness=0.5",
               "-o", "dark.exr", "-q")
    sunny = run("preview", "--env", "white", "--env-scale", "0", "--size", "16", "--grid", "roughness=0.5",
                "--sun", "0,1,1", "--sun-lux", "1000", "--ev100", "10", "-o", "sun.exr", "-q")
    assert dark.exit_code == sunny.exit_code == 0
    assert read_image(here / "dark.exr")[0].max() == 0
    lit = read_image(here / "sun.exr")[0]
    # Lambert's peak is E/pi at n.l = 1; the nearest pixel of a 16-pixel sphere sees n.l of about 0.8 and
    # the specular lobe at roughness 0.5 adds a fraction of it: a sun divided by pi, or not, lands outside
    assert 0.5 * 1000 / np.pi < lit.max() < 1.5 * 1000 / np.pi and np.all(np.isfinite(lit))
    assert read_attributes(here / "sun.exr")["pbrtool:ev100"] == 10


def test_prebaked_ibl(here):
    assert run("env", "sky", "--width", "128", "-o", "sky.exr").exit_code == 0
    assert run("prefilter", "sky.exr", "-o", "sky_ibl.exr", "--size", "16", "-q").exit_code == 0
    result = run("preview", "--env", "sky.exr", "--ibl", "sky_ibl.exr", "--size", "16", "-o", "both.exr", "-q")
    assert result.exit_code == 0, result.output
    assert run("preview", "--env", "sky.exr", "--size", "16", "-o", "env.exr", "-q").exit_code == 0
    both, alone = read_image(here / "both.exr")[0], read_image(here / "env.exr")[0]
    # --env names the background: the corners (no sphere) are the environment's own pixels
    assert np.array_equal(both[0, 0], alone[0, 0]) and np.array_equal(both[-1, -1], alone[-1, -1])


@pytest.fixture
def white_ibl(here):
    assert run("env", "white", "--width", "64", "-o", "white.exr").exit_code == 0
    assert run("prefilter", "white.exr", "-o", "white_ibl.exr", "--size", "16", "-q").exit_code == 0
    return "white_ibl.exr"


@pytest.mark.parametrize("scale", [1.0, 2.5])
def test_the_ibl_file_alone_is_the_whole_light(here, white_ibl, tmp_path, scale):
    """Without --env, the --ibl file gives the specular levels, the SH diffuse and the background
    (not the default studio): a white furnace through the file alone, times --env-scale."""
    (tmp_path / "chrome.json").write_text(json.dumps({"baseColor": [1, 1, 1], "metallic": 1, "roughness": 0.6}))
    # a white dielectric with single scattering: E + (1 - E) SH = 1 exactly when SH is 1
    (tmp_path / "white.json").write_text(json.dumps({"baseColor": {"linear": [1, 1, 1]}, "roughness": 0.4}))
    for name, extra in (("chrome", []), ("white", ["--no-energy-compensation"])):
        result = run("preview", f"{name}.json", "--ibl", white_ibl, "--size", "24", "--env-scale", str(scale),
                     "-o", f"{name}.exr", "-q", *extra)
        assert result.exit_code == 0, result.output
        image, _ = read_image(here / f"{name}.exr")
        assert np.allclose(image, scale, atol=2e-3 * scale), (name, image.min(), image.max())


@pytest.mark.slow
def test_reference_and_compare_use_the_ibl_files_environment(here, white_ibl, tmp_path):
    (tmp_path / "chrome.json").write_text(json.dumps({"baseColor": [1, 1, 1], "metallic": 1, "roughness": 0.3}))
    result = run("preview", "chrome.json", "--ibl", white_ibl, "--size", "16", "--compare", "--spp", "256")
    assert result.exit_code == 0, result.output
    reference = read_image(here / "preview.exr")[0]
    assert np.allclose(reference, 1.0, atol=5e-3)


def test_an_ibl_file_that_is_not_a_prefiltered_file_exits_one(here):
    assert run("env", "white", "--width", "64", "-o", "white.exr").exit_code == 0
    result = run("preview", "--ibl", "white.exr", "--size", "16")
    assert result.exit_code == 1 and "pbrtool prefilter" in result.output


def test_an_ibl_file_with_latlong_levels_lights_like_the_cube(here):
    """prefilter's own --layout latlong output is read too (its levels resampled to cubes)."""
    assert run("env", "sky", "--width", "128", "-o", "sky.exr").exit_code == 0
    for layout in ("latlong", "cube"):
        assert (
            run("prefilter", "sky.exr", "--layout", layout, "--size", "16", "-o", f"{layout}.exr", "-q").exit_code == 0
        )
        assert run("preview", "--ibl", f"{layout}.exr", "--size", "16", "-o", f"p_{layout}.exr", "-q").exit_code == 0
    latlong, cube = (read_image(here / f"p_{layout}.exr")[0] for layout in ("latlong", "cube"))
    assert np.median(np.abs(latlong - cube) / np.maximum(cube, 1e-3)) < 0.05  # the sun aside
    (here / "broken.exr").write_bytes(b"not an image at all")
    result = run("preview", "--ibl", "broken.exr", "--size", "16")
    assert result.exit_code == 1 and "broken.exr" in result.output and "Traceback" not in result.output


@pytest.mark.parametrize(
    "args",
    [
        ["--grid", "shininess=1,2"],
        ["--grid", "roughness=a"],
        ["--grid", "roughness=2"],
        ["--sun", "1,2"],
        ["--aperture", "2"],
        ["--mode", "magic"],
        ["nothere.json"],
        ["--seed", "-1"],
    ],
)
def test_usage_errors(here, args):
    assert run("preview", "--env", "white", "--size", "16", *args).exit_code == 2


def test_bad_material_and_environment_exit_one(here, tmp_path):
    (tmp_path / "bad.json").write_text('{"roughness": 3}')
    result = run("preview", "bad.json", "--env", "white", "--size", "16")
    assert result.exit_code == 1 and "pbrtool lint" in result.output
    (tmp_path / "env.exr").write_text("not an image")
    result = run("preview", "--env", "env.exr", "--size", "16")
    assert result.exit_code == 1 and "preset" in result.output


@pytest.mark.parametrize("preset", ["studio", "sky", "white"])
def test_env_presets_are_latlong_environments(here, preset):
    result = run("env", preset, "--width", "64")
    assert result.exit_code == 0 and f"wrote {preset}.exr" in result.output
    image, spec = read_image(here / f"{preset}.exr")
    assert image.shape == (32, 64, 3) and np.all(np.isfinite(image)) and image.min() >= 0
    assert spec.get_string_attribute("textureformat") == "LatLong Environment"


def test_read_ibl_reads_level_zero_and_the_levels_the_materials_need(here, white_ibl):
    from pbrtool.jobs.lighting import read_ibl
    from pbrtool.material.schema import Material

    smooth = read_ibl(here / white_ibl, [Material(roughness=0.0)])  # lod 0.35: levels 0 and 1
    assert [level is not None for level in smooth.levels] == [True, True, False, False, False]
    coated = read_ibl(here / white_ibl, [Material(roughness=1.0, clearCoat=1, clearCoatRoughness=0.5)])
    assert [level is not None for level in coated.levels] == [True, False, False, True, True]
    assert all(level is not None for level in read_ibl(here / white_ibl).levels)


def test_read_ibl_without_pbrtool_sh_projects_level_zero(here):
    from pbrtool.ibl import envmap
    from pbrtool.io.environments import write_environment_levels
    from pbrtool.jobs.lighting import read_ibl
    from pbrtool.shading import sh

    levels = [envmap.cube_to_image(np.full((6, 16 >> k, 16 >> k, 3), 0.75, np.float32)) for k in range(5)]
    write_environment_levels(
        here / "old.exr",
        levels,
        "cube",
        attributes={"pbrtool:levels": 5, "pbrtool:roughness": [0.0, 0.13, 0.29, 0.5, 1.0]},
    )
    lighting = read_ibl(here / "old.exr", scale=2.0)
    d = np.random.default_rng(0).normal(size=(50, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    assert np.allclose(sh.evaluate(lighting.sh_coefficients, d), 1.5, rtol=2e-3)
    assert np.allclose(lighting.levels[4], 1.5)


@pytest.mark.slow
def test_reference_mode_gives_the_same_image_on_one_or_two_workers(tmp_path):
    """--jobs 1 and --jobs 2 on a captured map (KernerEnvLatLong), with a textured glTF material and
    a constant one: the same pixels and standard errors, to the byte (only the recorded command differs)."""
    shutil.copy(ROOT / "tests" / "data" / "gltf" / "BoxTextured.glb", tmp_path / "box.glb")
    images = {}
    for jobs in (1, 2):
        result = run_pbrtool("preview", "box.glb", MATERIALS / "gold.json", "--env", DATA / "KernerEnvLatLong.exr",
                             "--mode", "reference", "--spp", "8", "--size", "48", "--jobs", jobs,
                             "-o", f"r{jobs}.exr", cwd=tmp_path)
        assert result.returncode == 0, result.stderr
        images[jobs] = [read_image(tmp_path / name)[0].tobytes() for name in (f"r{jobs}.exr", f"r{jobs}_stderr.exr")]
    assert images[1] == images[2]
    attributes = [read_attributes(tmp_path / f"r{jobs}.exr") for jobs in (1, 2)]
    assert attributes[0]["pbrtool:command"] != attributes[1]["pbrtool:command"]
