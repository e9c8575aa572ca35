"""glTF assets and textured materials through the command line, as users run it."""

import json
import shutil

import numpy as np
import OpenImageIO as oiio
import pytest

from tests.common import MATERIALS, ROOT, run_pbrtool
from tests.gltf_files import data_uri, embed_images_in_glb, glb_bytes, png_bytes


@pytest.fixture
def rock(tmp_path):
    """A .glb with a textured material (a quarter of its texels too dark) and a plain one."""
    base = np.full((32, 32, 3), 128, np.uint8)
    base[:, :8] = 15
    mr = np.zeros((32, 32, 3), np.uint8)
    mr[..., 1] = 180
    images = [png_bytes(base, tmp_path, "base.png"), png_bytes(mr, tmp_path, "mr.png")]
    document = {"asset": {"version": "2.0"}, "materials": [
        {"name": "rock", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0},
                                                  "metallicRoughnessTexture": {"index": 1}}},
        {"name": "paint", "pbrMetallicRoughness": {"baseColorFactor": [0.4, 0.1, 0.1, 1], "metallicFactor": 0,
                                                   "roughnessFactor": 0.5}}],
        "textures": [{"source": 0}, {"source": 1}], "images": [{"uri": data_uri(i)} for i in images]}
    glb_document, blob = embed_images_in_glb(document, images)
    (tmp_path / "rock.glb").write_bytes(glb_bytes(glb_document, blob))
    return tmp_path


@pytest.mark.slow
def test_lint_a_glb_with_heatmaps(rock):
    result = run_pbrtool("lint", "rock.glb", "--heatmap", "maps", "--format", "json", cwd=rock)
    assert result.returncode == 0, result.stderr  # warnings only
    report = json.loads(result.stdout)
    (dark,) = [f for f in report["files"][0]["findings"] if f["rule"] == "PBR221"]
    assert dark["counts"]["share"] == 0.25 and dark["pointer"] == "/materials/0/pbrMetallicRoughness/baseColorTexture"
    written = sorted(p.name for p in (rock / "maps").iterdir())
    assert written == ["rock_0_rock_baseColor.png", "rock_0_rock_metallicRoughness.png"]
    heat = oiio.ImageBuf(str(rock / "maps" / "rock_0_rock_baseColor.png")).get_pixels(oiio.UINT8)
    assert tuple(heat[5, 3]) == (255, 0, 0) and tuple(heat[5, 20]) == (63, 63, 63)


@pytest.mark.slow
def test_texel_tolerance_on_the_command_line_and_in_pyproject(rock):
    assert "PBR221" not in run_pbrtool("lint", "rock.glb", "--texel-tolerance", "30%", cwd=rock).stdout
    (rock / "pyproject.toml").write_text('[tool.pbrtool.lint]\ntexel-tolerance = "30%"\n')
    assert "PBR221" not in run_pbrtool("lint", "rock.glb", cwd=rock).stdout
    assert "PBR221" in run_pbrtool("lint", "rock.glb", "--texel-tolerance", "0.2", cwd=rock).stdout
    bad = run_pbrtool("lint", "rock.glb", "--texel-tolerance", "150%", cwd=rock)
    assert bad.returncode == 2 and "is not a share" in bad.stderr and "Traceback" not in bad.stderr


@pytest.mark.slow
def test_lint_a_folder_finds_gltf_and_glb(rock):
    (rock / "sub").mkdir()
    (rock / "sub" / "a.gltf").write_text(json.dumps({"asset": {"version": "2.0"}, "materials": [
        {"pbrMetallicRoughness": {"roughnessFactor": 3}}]}))
    result = run_pbrtool("lint", ".", cwd=rock)
    assert result.returncode == 1 and "sub/a.gltf:" in result.stdout and "rock.glb:" in result.stdout
    assert "2 files linted" in result.stdout


@pytest.mark.slow
def test_preview_a_glb_material_by_name(rock):
    result = run_pbrtool("preview", "rock.glb", "--material", "rock", "--size", "32", "-o", "rock.exr", cwd=rock)
    assert result.returncode == 0, result.stderr
    assert (rock / "rock.exr").exists() and (rock / "rock.png").exists()
    both = run_pbrtool("preview", "rock.glb", "--size", "32", "--mode", "reference", "--spp", "4", "-o", "all.exr",
                       cwd=rock)
    assert both.returncode == 0 and "2 spheres" in both.stdout
    missing = run_pbrtool("preview", "rock.glb", "--material", "marble", "-o", "x.exr", cwd=rock)
    assert missing.returncode == 2 and "no glTF material named 'marble'" in missing.stderr


@pytest.mark.slow
def test_a_textured_pbrtool_material(rock):
    png_bytes(np.full((4, 4, 3), 10, np.uint8), rock, "dark.png")
    (rock / "m.json").write_text(json.dumps({"baseColor": [1, 1, 1], "baseColorTexture": "dark.png"}))
    result = run_pbrtool("lint", "m.json", cwd=rock)
    assert "PBR221" in result.stdout and "100.0 %" in result.stdout and "PBR201" not in result.stdout
    (rock / "gone.json").write_text(json.dumps({"baseColor": [0.5, 0.5, 0.5], "baseColorTexture": "nowhere.png"}))
    gone = run_pbrtool("lint", "gone.json", cwd=rock)
    assert gone.returncode == 1 and "PBR108" in gone.stdout and "nowhere.png" in gone.stdout
    shown = run_pbrtool("preview", "m.json", "--size", "32", "-o", "m.exr", cwd=rock)
    assert shown.returncode == 0, shown.stderr


@pytest.mark.slow
def test_lint_reports_the_same_bytes_on_one_or_two_workers(rock):
    """A folder of glTF assets and materials (the library, Khronos' BoxTextured, the rock): the
    JSON and SARIF reports and the heatmaps of --jobs 1 and --jobs 2 are identical."""
    shutil.copytree(MATERIALS, rock / "library")
    shutil.copy(ROOT / "tests" / "data" / "gltf" / "BoxTextured.glb", rock / "library" / "box.glb")
    outputs = {}
    for jobs in (1, 2):
        for form in ("json", "sarif"):
            result = run_pbrtool("lint", ".", "--format", form, "--jobs", jobs, "--heatmap", f"maps{jobs}",
                                 cwd=rock)
            assert result.returncode == 0, result.stderr
            outputs[(jobs, form)] = result.stdout
        outputs[(jobs, "maps")] = {p.name: p.read_bytes() for p in (rock / f"maps{jobs}").iterdir()}
    assert outputs[(1, "json")] == outputs[(2, "json")] and outputs[(1, "sarif")] == outputs[(2, "sarif")]
    assert outputs[(1, "maps")] == outputs[(2, "maps")] and len(outputs[(1, "maps")]) == 3
    assert json.loads(outputs[(1, "json")])["summary"]["files"] == 22  # 20 materials and 2 assets


@pytest.mark.slow
def test_lint_on_a_dask_cluster_reports_what_lint_here_does(rock):
    """--scheduler on a real Dask cluster (a LocalCluster of 2 worker processes, its workers in
    other folders): the JSON report's bytes are those of a local lint, paths as given."""
    distributed = pytest.importorskip("distributed")
    shutil.copytree(MATERIALS, rock / "library")
    (rock / "library" / "broken.json").write_text('{"roughness": 7}')
    local = run_pbrtool("lint", ".", "--format", "json", "--jobs", "1", cwd=rock)
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=None)
    try:
        remote = run_pbrtool("lint", ".", "--format", "json", "--scheduler", cluster.scheduler_address, cwd=rock,
                             timeout=120)
    finally:
        cluster.close()
    assert local.returncode == remote.returncode == 1  # the broken file: an error finding
    assert remote.stdout == local.stdout and '"path": "library/broken.json"' in remote.stdout
