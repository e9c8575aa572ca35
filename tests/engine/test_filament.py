"""pbrtool's engine outputs in the engine: Filament's WebAssembly build (npm `filament`, pinned in
tests/engine/package.json) in headless Chromium (tests/engine/README.md).

Every Filament folder `pbrtool prefilter --format ktx` writes loads (each pixel format, mirrored
and not, IBL and skybox) with no abort and no warning pbrtool could avoid, and a sphere `pbrtool
convert` wrote, lit by that folder as the README's recipe says (reflections from the IBL file, SH
through irradianceSh(3, sh), intensity 1, exposure 1), renders what `pbrtool preview --mode fast
--target mobile` shows (Filament's web build clamps roughness at 0.089, as on Android and iOS):
per-pixel luminance over the sphere, median <= 0.5 %, p90 <= 2 %, on two captured maps.
The reference is the engine's own render; nothing here computes shading.
"""

from __future__ import annotations

import base64
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from tests.common import DATA, MATERIALS, ROOT, run_pbrtool
from tests.engine import harness
from tests.io import ktx_reference

pytestmark = pytest.mark.slow

SIZE = 128  # pixels per sphere: the engine's anti-aliasing of low roughness is modelled at any size
MAPS = {"kerner": DATA / "KernerEnvLatLong.exr", "stage": DATA / "StageEnvLatLong.exr"}
GLTF_DATA = ROOT / "tests" / "data" / "gltf"
COPPER = [0.955, 0.638, 0.538]  # linear f0 (materials/copper.json's measured value, rounded)

# name: (material, what it exercises); plastic is the library's own file
MATERIAL_CASES = {
    "metal_r0": ({"baseColor": {"linear": COPPER}, "metallic": 1, "roughness": 0.0}, "mirror, clamped to 0.089"),
    "metal_r03": ({"baseColor": {"linear": COPPER}, "metallic": 1, "roughness": 0.3}, "metal"),
    "metal_r1": ({"baseColor": {"linear": COPPER}, "metallic": 1, "roughness": 1.0}, "rough metal"),
    "plastic": (json.loads((MATERIALS / "plastic.json").read_text()), "materials/plastic.json"),
    "black": ({"baseColor": [0, 0, 0], "metallic": 0, "roughness": 0.4}, "specular only"),
    "white_diffuse": ({"baseColor": [1, 1, 1], "metallic": 0, "roughness": 1.0, "reflectance": 0.0},
                      "f0 0 (KHR_materials_ior 1)"),
    "clear_coat": ({"baseColor": [0.2, 0.3, 0.8], "metallic": 0, "roughness": 0.6, "clearCoat": 1.0,
                    "clearCoatRoughness": 0.1}, "KHR_materials_clearcoat"),
    "coated_metal": ({"baseColor": [1.0, 0.78, 0.34], "metallic": 1, "roughness": 0.4, "clearCoat": 0.5,
                      "clearCoatRoughness": 0.2, "reflectance": 0.8}, "clear coat over gold, reflectance set"),
    "sheen": ({"baseColor": [0.3, 0.1, 0.4], "metallic": 0, "roughness": 0.7, "sheenColor": [0.6, 0.6, 0.6],
               "sheenRoughness": 0.5}, "KHR_materials_sheen, with KHR_materials_specular"),
    "sheen_ior_1_33": ({"baseColor": [0.3, 0.1, 0.4], "metallic": 0, "roughness": 0.7, "sheenColor": [0.6, 0.6, 0.6],
                        "sheenRoughness": 0.5, "ior": 1.33}, "sheen, f0 as KHR_materials_specular's colour"),
    "unlit": ({"shadingModel": "unlit", "baseColor": [0.8, 0.4, 0.2]}, "KHR_materials_unlit"),
    "ior_1_33": ({"baseColor": [0.1, 0.3, 0.2], "metallic": 0, "roughness": 0.3, "ior": 1.33}, "KHR_materials_ior"),
    "reflectance_0_8": ({"baseColor": [0.2, 0.2, 0.2], "metallic": 0, "roughness": 0.3, "reflectance": 0.8},
                        "f0 10 %: KHR_materials_ior with KHR_materials_specular"),
}
GOAL = (0.005, 0.02)  # median, p90
LIMITS: dict = {}  # measured exceptions to the goal, each stated in the README ("In Filament"): none


def luminance(rgb: np.ndarray) -> np.ndarray:
    return rgb @ np.array([0.2126, 0.7152, 0.0722])


def sphere_mask(size: int, radius: float = 0.95) -> np.ndarray:
    """Pixels well inside the silhouette of pbrtool's orthographic preview camera (half extent 1.05)."""
    centers = -1.05 + 2.1 * (np.arange(size) + 0.5) / size
    x, y = np.meshgrid(centers, -centers)
    return x * x + y * y < radius * radius


def relative_errors(engine: np.ndarray, preview: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
    """Median and 90th percentile of |engine - preview| / preview over the mask, in luminance."""
    a, b = luminance(engine)[mask], luminance(preview)[mask]
    relative = np.abs(a - b) / np.maximum(b, 1e-6)
    return float(np.median(relative)), float(np.percentile(relative, 90))


def read_exr(path: Path) -> np.ndarray:
    import OpenImageIO as oiio

    return oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT)[..., :3]


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("engine")


@pytest.fixture(scope="module")
def filament(work):
    reason = harness.missing()
    if reason is not None:
        if os.environ.get("CI"):  # .ci/run installs them: in CI a missing engine is a failure
            pytest.fail(reason)
        pytest.skip(reason)
    engine = harness.Filament(work)
    yield engine
    engine.close()


def ok(result) -> None:
    assert result.returncode == 0, result.stderr


@pytest.fixture(scope="module")
def folders(work) -> dict[str, Path]:
    """Each captured map's default Filament folder, as users make it."""
    out = {}
    for name, path in MAPS.items():
        ok(run_pbrtool("prefilter", path, "--format", "ktx", "-o", name, "-q", cwd=work))
        out[name] = work / name
    return out


def preview(work: Path, material: Path, folder: Path, output: str, *extra, size: int = SIZE) -> np.ndarray:
    ok(run_pbrtool("preview", material, "--ibl", folder, "--size", size, "--target", "mobile", "-o", output,
                   "--no-png", "-q", *extra, cwd=work))
    return read_exr(work / output)


def convert(work: Path, material: Path, output: str) -> Path:
    ok(run_pbrtool("convert", material, "-o", output, cwd=work))
    return work / output


def engine_warnings(render) -> list[str]:
    return [m for m in render.messages if m.startswith(("warn", "error"))]


@pytest.mark.parametrize("map_name", list(MAPS))
@pytest.mark.parametrize("name", list(MATERIAL_CASES))
def test_a_converted_material_renders_in_filament_as_the_fast_preview_shows(work, filament, folders, name, map_name):
    material = work / f"{name}.json"
    material.write_text(json.dumps(MATERIAL_CASES[name][0]))
    glb = convert(work, material, f"{name}.glb")
    expected = preview(work, material, folders[map_name], f"{name}_{map_name}.exr")
    render = filament.render(gltf=glb, folder=folders[map_name], size=SIZE)
    assert engine_warnings(render) == []
    median, p90 = relative_errors(render.radiance, expected, sphere_mask(SIZE))
    limit = LIMITS.get((name, map_name), GOAL)
    assert median <= limit[0] and p90 <= limit[1], (median, p90)


def test_the_emissive_strength_reaches_filament_squared(work, filament, folders):
    """gltfio 1.53.4 multiplies the emissive colour by KHR_materials_emissive_strength twice (the
    README says so): the engine shows the preview of the emissive times the strength once more."""
    material = {"baseColor": [0.5, 0.5, 0.5], "metallic": 0, "roughness": 0.5, "emissive": [3.0, 1.0, 0.5]}
    (work / "emissive.json").write_text(json.dumps(material))
    glb = convert(work, work / "emissive.json", "emissive.glb")
    document = json.loads(glb.read_bytes()[20:20 + int.from_bytes(glb.read_bytes()[12:16], "little")])
    strength = document["materials"][0]["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"]
    assert strength == 3.0
    squared = dict(material, emissive=[e * strength for e in material["emissive"]])
    (work / "emissive_squared.json").write_text(json.dumps(squared))
    expected = preview(work, work / "emissive_squared.json", folders["kerner"], "emissive_squared.exr")
    render = filament.render(gltf=glb, folder=folders["kerner"], size=SIZE)
    median, p90 = relative_errors(render.radiance, expected, sphere_mask(SIZE))
    assert median <= 0.005 and p90 <= 0.02, (median, p90)
    as_written = preview(work, work / "emissive.json", folders["kerner"], "emissive.exr")
    assert relative_errors(render.radiance, as_written, sphere_mask(SIZE))[0] > 0.5  # not what glTF says


def test_gltfio_draws_a_clear_coat_over_an_ior_as_if_at_1_5(work, filament, folders):
    """Beside KHR_materials_clearcoat, gltfio 1.53.4 does not read KHR_materials_ior (the README
    says so): the engine shows the material as the preview shows it at ior 1.5, which is not the
    preview of the ior that `convert` wrote."""
    coat = {"baseColor": [0.2, 0.3, 0.8], "metallic": 0, "roughness": 0.6, "clearCoat": 1.0, "clearCoatRoughness": 0.1}
    (work / "coat_ior.json").write_text(json.dumps(dict(coat, ior=1.33)))
    (work / "coat_default.json").write_text(json.dumps(coat))
    glb = convert(work, work / "coat_ior.json", "coat_ior.glb")
    render = filament.render(gltf=glb, folder=folders["kerner"], size=SIZE)
    at_default = preview(work, work / "coat_default.json", folders["kerner"], "coat_default.exr")
    median, p90 = relative_errors(render.radiance, at_default, sphere_mask(SIZE))
    assert median <= 0.005 and p90 <= 0.02, (median, p90)
    as_written = preview(work, work / "coat_ior.json", folders["kerner"], "coat_ior.exr")
    assert relative_errors(render.radiance, as_written, sphere_mask(SIZE))[0] > 0.03


def test_a_textured_asset_renders_in_filament_as_the_fast_preview_shows(work, filament, folders):
    """BoxTextured.glb's material (a base-colour texture), on pbrtool's sphere: the asset converted
    to pbrtool's JSON and back to a sphere, against `pbrtool preview BoxTextured.glb`. At 256
    pixels, where its 256 x 256 texture is hardly minified: the engine filters textures by the
    pixel's footprint (mipmaps), the preview reads them bilinearly at the pixel's uv, which on the
    box's sharp lettering at 128 pixels makes a p90 of 2.4 % (README, "In Filament")."""
    size = 256
    asset = work / "BoxTextured.glb"
    shutil.copy(GLTF_DATA / "BoxTextured.glb", asset)
    box = work / "box"
    box.mkdir()
    ok(run_pbrtool("convert", asset, "-o", box / "box.json", cwd=work))
    glb = convert(work, box / "box.json", "box_sphere.glb")
    expected = preview(work, asset, folders["kerner"], "box.exr", size=size)
    render = filament.render(gltf=glb, folder=folders["kerner"], size=size)
    assert engine_warnings(render) == []
    median, p90 = relative_errors(render.radiance, expected, sphere_mask(size))
    assert median <= 0.005 and p90 <= 0.02, (median, p90)


@pytest.mark.parametrize("pixel_format", ["r11f_g11f_b10f", "rgb16f", "rgba16f", "rgb32f"])
@pytest.mark.parametrize("mirror", [True, False])
def test_every_filament_folder_loads_and_lights_as_the_preview_reads_it(work, filament, pixel_format, mirror):
    name = f"kerner_{pixel_format}_{'m' if mirror else 'n'}"
    ok(run_pbrtool("prefilter", MAPS["kerner"], "--format", "ktx", "--pixel-format", pixel_format, "--size", 64,
                   *([] if mirror else ["--no-mirror"]), "-o", name, "-q", cwd=work))
    material = work / "metal.json"
    material.write_text(json.dumps(MATERIAL_CASES["metal_r03"][0]))
    glb = convert(work, material, "metal.glb")
    render = filament.render(gltf=glb, folder=work / name, size=SIZE)
    # filament.js (createIblFromKtx1) expects 0x822F, not RGB16F's 0x881B, among its float formats:
    # its own constant, whatever the file says; the texture loads and renders all the same
    allowed = {"rgb16f": "0x881b", "rgba16f": "0x881a"}.get(pixel_format)
    assert [m for m in engine_warnings(render) if allowed is None or allowed not in m] == []
    expected = preview(work, material, work / name, f"{name}.exr")
    median, p90 = relative_errors(render.radiance, expected, sphere_mask(SIZE))
    assert median <= 0.005 and p90 <= 0.02, (median, p90)


def test_cmgens_folder_is_the_control(work, filament, folders):
    """The same map through cmgen (where installed): it loads, and pbrtool's preview of it agrees too."""
    if shutil.which("cmgen") is None:
        if os.environ.get("CI"):
            pytest.fail("cmgen is not installed (Debian: libfilament-tools)")
        pytest.skip("cmgen is not installed")
    shutil.copy(MAPS["kerner"], work / "kerner_cmgen.exr")
    import subprocess

    subprocess.run(["cmgen", "-x", "cmgen_out", "-f", "ktx", "--size", "256", "kerner_cmgen.exr"], cwd=work,
                   check=True, capture_output=True, timeout=300)
    folder = work / "cmgen_out"
    material = work / "metal.json"
    material.write_text(json.dumps(MATERIAL_CASES["metal_r03"][0]))
    glb = convert(work, material, "metal.glb")
    render = filament.render(gltf=glb, folder=folder, ibl=folder / "cmgen_out_ibl.ktx",
                             sky=folder / "cmgen_out_skybox.ktx", size=SIZE)
    assert engine_warnings(render) == []
    expected = preview(work, material, folder, "cmgen.exr")
    median, p90 = relative_errors(render.radiance, expected, sphere_mask(SIZE))
    assert median <= 0.005 and p90 <= 0.02, (median, p90)


@pytest.mark.parametrize("map_name", list(MAPS))
def test_the_background_at_a_field_of_view_is_the_skybox(work, filament, folders, map_name):
    material = work / "plastic.json"
    shutil.copy(MATERIALS / "plastic.json", material)
    glb = convert(work, material, "plastic.glb")
    expected = preview(work, material, folders[map_name], f"fov_{map_name}.exr", "--fov", 45)
    render = filament.render(gltf=glb, folder=folders[map_name], size=SIZE, fov=45.0)
    outside = ~sphere_mask(SIZE, 1.15)  # the perspective sphere fills the same 1/1.05 of the cell
    median, _ = relative_errors(render.radiance, expected, outside)
    assert median <= 0.01, median
    median, p90 = relative_errors(render.radiance, expected, sphere_mask(SIZE, 0.9))
    assert median <= 0.005 and p90 <= 0.02, (median, p90)


@pytest.mark.parametrize("name", ["metal_r03", "plastic", "white_diffuse"])
def test_a_lossy_maps_folder_lights_filament_as_the_preview_reads_it(work, filament, name):
    """drei's park preset (DWAB, 16 % of its blue energy in ringing) on defaults: its folder, clamped
    where written, loads with no warning; the sphere and the skybox behind it are what the preview
    shows from the same folder, and no pixel is negative."""
    lossy = ROOT / "tests" / "data" / "lossy" / "park.exr"
    if not (work / "park").is_dir():
        ok(run_pbrtool("prefilter", lossy, "--format", "ktx", "-o", "park", "-q", cwd=work))
    material = work / f"{name}.json"
    material.write_text(json.dumps(MATERIAL_CASES[name][0]))
    glb = convert(work, material, f"{name}_park.glb")
    expected = preview(work, material, work / "park", f"{name}_park.exr", "--fov", 45)
    render = filament.render(gltf=glb, folder=work / "park", size=SIZE, fov=45.0)
    assert engine_warnings(render) == [] and render.radiance.min() >= 0
    median, p90 = relative_errors(render.radiance, expected, sphere_mask(SIZE, 0.9))
    assert median <= GOAL[0] and p90 <= GOAL[1], (median, p90)
    median, _ = relative_errors(render.radiance, expected, ~sphere_mask(SIZE, 1.15))
    assert median <= 0.01, median


def test_the_specifications_gltype_aborts_filament_and_pbrtools_loads(work, filament):
    """KTX 1.1's own glType for R11F_G11F_B10F (0x8C3B) aborts Filament: pbrtool writes 0x8C3A, and
    the same file patched back to the specification's value does abort (so the check can fail)."""
    ok(run_pbrtool("prefilter", MAPS["kerner"], "--format", "ktx", "--size", 32, "-o", "spec", "-q", cwd=work))
    ibl = work / "spec" / "spec_ibl.ktx"
    data = bytearray(ibl.read_bytes())
    assert int.from_bytes(data[16:20], "little") == 0x8C3A
    data[16:20] = (0x8C3B).to_bytes(4, "little")
    data[20:24] = (4).to_bytes(4, "little")
    patched = work / "spec" / "patched_ibl.ktx"
    patched.write_bytes(bytes(data))
    with pytest.raises(harness.EngineError, match="Aborted"):
        filament.render(ibl=patched, size=16)
    filament.render(ibl=ibl, size=16)


def test_which_viewers_take_the_ktx2_cube(work, filament):
    """`--format ktx2` (uncompressed RGBA16F, as glTF-IBL-Sampler writes) in the viewers the tests
    run, as the README states it. Khronos' libktx, the KTX reader the glTF Sample Viewer ships,
    uploads it to WebGL 2 as a cube map whose every face of every level, read back from the GPU,
    holds the file's texels (decoded here by tests/io/ktx_reference) in their face order, and the
    same radiance as the Filament folder of the same map (which Filament renders right); drawn
    behind a pinhole camera it is the preview's background. three.js
    r188's KTX2Loader reads uncompressed formats into a 2D DataTexture whatever faceCount says
    (three.js #27501); Filament's Ktx2Reader takes BasisU only. Either changing is news for the README."""
    ok(run_pbrtool("prefilter", MAPS["kerner"], "--format", "ktx2", "--size", 64, "-o", "k.ktx2", "-q", cwd=work))
    ok(run_pbrtool("prefilter", MAPS["kerner"], "--format", "ktx", "--pixel-format", "rgb32f", "--size", 64,
                   "-o", "k1", "-q", cwd=work))
    stored = ktx_reference.read_ktx2(work / "k.ktx2")
    uploaded = filament.probe_ktx2("libktx", work / "k.ktx2", levels=len(stored.levels))
    assert "error" not in uploaded, uploaded
    assert uploaded["cube"] and uploaded["glError"] == 0 and uploaded["width"] == 64
    for k, faces in enumerate(uploaded["levels"]):
        size = 64 >> k
        gpu = np.stack([np.frombuffer(base64.b64decode(face), np.float32).reshape(size, size, 4) for face in faces])
        assert np.array_equal(gpu, stored.levels[k].astype(np.float32)), k  # rows as stored, +X first
    folder = ktx_reference.read_ktx1(work / "k1" / "k1_ibl.ktx")
    for mine, theirs in zip(stored.levels, folder.levels, strict=True):
        assert np.allclose(mine[..., :3], theirs, rtol=2e-3, atol=1e-6)  # half against float32
    # drawn: the cube libktx uploaded, sampled by the GPU behind a 45-degree pinhole, is the preview's
    # background of the same file (and not its mirror image)
    ok(run_pbrtool("prefilter", MAPS["kerner"], "--format", "ktx2", "-o", "k256.ktx2", "-q", cwd=work))
    shutil.copy(MATERIALS / "plastic.json", work / "plastic.json")
    expected = preview(work, work / "plastic.json", work / "k256.ktx2", "ktx2_fov.exr", "--fov", 45)
    drawn = filament.probe_ktx2("libktx-sky", work / "k256.ktx2", levels=SIZE, fov=45.0)
    assert drawn.get("cube") is True, drawn
    sky = np.frombuffer(base64.b64decode(drawn["pixels"]), np.float32).reshape(SIZE, SIZE, 4)[::-1, :, :3]
    outside = ~sphere_mask(SIZE, 1.15)
    assert relative_errors(sky, expected, outside)[0] <= 0.005
    assert relative_errors(sky[:, ::-1], expected, outside)[0] > 0.02
    three = filament.probe_ktx2("three", work / "k.ktx2")
    assert "error" not in three, three
    assert (three["kind"], three["cube"], three["width"], three["height"], three["levels"]) == (
        "DataTexture", False, 64, 64, 5)
    assert three["texels"] == 6 * 64 * 64 * 4  # all six faces, RGBA, in the one 2D level
    engine = filament.probe_ktx2("filament", work / "k.ktx2")
    assert engine.get("loaded") is False, engine
