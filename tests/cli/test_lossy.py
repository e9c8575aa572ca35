"""Lossy maps from the command line, as a user runs it on drei's presets (tests/data/lossy):
accepted on defaults, one line on stderr, every written texel non-negative, level 0 the map's
area average; the preview and a scene's bake likewise."""

import json
import subprocess
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from pbrtool.io.filament_ibl import read_filament_ibl
from tests.common import PBRTOOL
from tests.ibl import texel_reference as reference

LOSSY = Path(__file__).resolve().parents[1] / "data" / "lossy"
PARK = LOSSY / "park.exr"  # 16 % of its blue energy in ringing, down to -1,880 beside the sun

pytestmark = pytest.mark.slow  # real processes


def run(*arguments, cwd):
    return subprocess.run([PBRTOOL, *map(str, arguments)], capture_output=True, text=True, cwd=cwd)


def mip_levels(path: Path) -> list[np.ndarray]:
    """Every mip level of an OpenEXR file, read with OpenImageIO directly."""
    image = oiio.ImageInput.open(str(path))
    levels, level = [], 0
    while image.seek_subimage(0, level):
        spec = image.spec()
        levels.append(np.asarray(image.read_image(0, level, 0, 3, oiio.FLOAT)).reshape(spec.height, spec.width, 3))
        level += 1
    image.close()
    return levels


def area_average(size: int, texels) -> tuple[np.ndarray, np.ndarray]:
    """The source texels averaged (weighted by solid angle) over the cells of OpenEXR's
    edge-sampled cube strip of face `size`, in tests/ibl/texel_reference.cube_texels' order: each
    texel goes to the face of its largest component and the position nearest (a, b), the other two
    components over that one's magnitude. (averages, whether a cell got any texel)."""
    directions, omega, radiance = texels
    major = np.argmax(np.abs(directions), axis=1)
    rows = np.arange(len(directions))
    magnitude = np.abs(directions[rows, major])
    face = 2 * major + (directions[rows, major] < 0)
    others = np.array([[1, 2], [0, 2], [0, 1]])[major]
    a = directions[rows, others[:, 0]] / magnitude
    b = directions[rows, others[:, 1]] / magnitude
    i = np.rint((a + 1) / 2 * (size - 1)).astype(int)
    j = np.rint((b + 1) / 2 * (size - 1)).astype(int)
    cell = (face * size + j) * size + i
    weight = np.bincount(cell, omega, minlength=6 * size * size)
    total = np.stack([np.bincount(cell, omega * radiance[:, c], minlength=6 * size * size) for c in range(3)], 1)
    return total / np.maximum(weight, 1e-300)[:, None], weight > 0


def test_a_lossy_map_prefilters_on_defaults_with_one_line_and_no_negative_texel(tmp_path):
    process = run("prefilter", PARK, "-o", tmp_path / "park_ibl.exr", cwd=tmp_path)
    assert process.returncode == 0, process.stderr
    lines = process.stderr.splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"{PARK}: 148 negative texels (down to -1.88e+03, 16 % of a channel's energy")
    assert "used as they are; " in lines[0] and "written texels came out negative and were clamped to 0" in lines[0]
    levels = mip_levels(tmp_path / "park_ibl.exr")
    assert len(levels) >= 5 and min(float(level.min()) for level in levels) == 0.0


def test_level_0_is_the_area_average_of_the_signed_map(tmp_path):
    """Level 0 (the mirror) of the OpenEXR cube: non-negative, and within 1 % (median) of the
    source's own area average over each texel's cell (ringing and all, clamped only where written)."""
    process = run("prefilter", PARK, "--size", "64", "-o", tmp_path / "p.exr", cwd=tmp_path)
    assert process.returncode == 0, process.stderr
    level = mip_levels(tmp_path / "p.exr")[0]
    assert level.min() >= 0
    expected, covered = area_average(64, reference.texels_of(PARK))
    _, _, written = reference.cube_texels(level.astype(np.float64))
    errors = reference.relative_error(written[covered], expected[covered])
    assert np.median(errors) <= 0.01
    assert (expected[covered] < 0).any()  # the map's ringing reaches level 0: clamped there, not before


@pytest.mark.parametrize("options", [["--layout", "latlong", "--quality", "high", "--size", "32"],
                                     ["--quality", "draft", "--size", "32", "--sanitize"]])
def test_other_layouts_and_qualities_write_no_negative_texel(tmp_path, options):
    process = run("prefilter", PARK, *options, "-o", tmp_path / "s.exr", "--json", cwd=tmp_path)
    assert process.returncode == 0, process.stderr
    report = json.loads(process.stdout)
    assert report["sanitized_pixels"] == 0  # --sanitize leaves ringing alone
    assert "used as they are" in report["note"] and f"{report['clamped_texels']} written texels" in report["note"]
    assert min(float(level.min()) for level in mip_levels(tmp_path / "s.exr")) >= 0.0


def test_sanitize_does_not_change_a_lossy_maps_outputs(tmp_path):
    plain = run("prefilter", LOSSY / "sky.exr", "--size", "16", "-o", tmp_path / "a.exr", cwd=tmp_path)
    sanitized = run("prefilter", LOSSY / "sky.exr", "--size", "16", "--sanitize", "-o", tmp_path / "b.exr",
                    cwd=tmp_path)
    assert plain.returncode == sanitized.returncode == 0
    assert all(np.array_equal(a, b) for a, b in zip(mip_levels(tmp_path / "a.exr"), mip_levels(tmp_path / "b.exr"),
                                                    strict=True))


def test_the_filament_folder_and_its_skybox_hold_no_negative_texel(tmp_path):
    process = run("prefilter", PARK, "--format", "ktx", "--size", "64", "--irradiance", tmp_path / "irr.ktx",
                  "-o", tmp_path / "park", cwd=tmp_path)
    assert process.returncode == 0, process.stderr
    folder = read_filament_ibl(tmp_path / "park")
    assert min(float(level.min()) for level in folder.levels) >= 0
    skybox = read_filament_ibl(tmp_path / "park" / "park_skybox.ktx").levels[0]
    assert skybox.min() >= 0 and np.array_equal(skybox, folder.levels[0])


def test_a_map_that_is_not_radiance_is_refused_in_one_line_and_taken_with_sanitize(tmp_path):
    image = reference.read_pixels(LOSSY / "studio.exr").astype(np.float32)
    path = tmp_path / "flipped.exr"
    output = oiio.ImageOutput.create(str(path))
    output.open(str(path), oiio.ImageSpec(image.shape[1], image.shape[0], 3, oiio.FLOAT))
    output.write_image(-image)
    output.close()
    refused = run("prefilter", path, "--size", "16", cwd=tmp_path)
    assert refused.returncode == 1 and len(refused.stderr.splitlines()) == 1 and "Traceback" not in refused.stderr
    assert "not radiance" in refused.stderr and "--sanitize" in refused.stderr
    taken = run("prefilter", path, "--size", "16", "--sanitize", "-o", tmp_path / "f.exr", cwd=tmp_path)
    assert taken.returncode == 0 and "sanitized" in taken.stderr


@pytest.mark.parametrize("mode", ["fast", "reference"])
def test_the_preview_under_a_lossy_map_writes_no_negative_pixel(tmp_path, mode):
    library = Path(__file__).resolve().parents[2] / "materials"
    process = run("preview", library / "gold.json", library / "plastic.json", "--env", PARK, "--mode", mode,
                  "--size", "48", "--samples", "16", "-o", tmp_path / "p.exr", cwd=tmp_path)
    assert process.returncode == 0, process.stderr
    assert len(process.stderr.splitlines()) == 1  # as prefilter says it: what was kept, what was clamped
    assert process.stderr.startswith(f"{PARK}: 148 negative texels") and "used as they are; " in process.stderr
    assert "written pixel" in process.stderr
    image = mip_levels(tmp_path / "p.exr")[0]
    assert image.min() >= 0 and image.max() > 0


def test_a_scene_bakes_under_a_lossy_map_within_the_goals(tmp_path):
    (tmp_path / "park.exr").write_bytes(PARK.read_bytes())
    scene = {"environment": {"path": "park.exr"}, "materials": [{"name": "grey", "baseColor": [0.5] * 3,
                                                                  "roughness": 0.5, "metallic": 1.0}],
             "camera": {"size": 16}, "output": "out", "quality": "default"}
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    process = run("bake", tmp_path / "scene.json", cwd=tmp_path)
    assert process.returncode == 0, process.stderr
    notes = [line for line in process.stdout.splitlines() if "negative texels" in line]
    assert len(notes) == 1 and "used as they are; environment_ibl.exr: " in notes[0] and "; preview: " in notes[0]
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    entry = next(e for e in manifest["outputs"] if e["file"].endswith("_ibl.exr"))
    error = entry["error"]  # against brute force on the signed texels, read bilinearly as a renderer reads them
    assert error["measured"] and error["median_relative"] <= 0.005 and error["p90_relative"] <= 0.02, error
    assert min(float(level.min()) for level in mip_levels(tmp_path / "out" / entry["file"])) >= 0
    assert mip_levels(tmp_path / "out" / "preview.exr")[0].min() >= 0
