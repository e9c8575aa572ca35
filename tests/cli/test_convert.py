"""`pbrtool convert`, as users run it: pbrtool JSON to glTF and back keeps every value the two
formats share; the glTF is a well-formed sphere (checked here from the bytes, and by Khronos'
glTF validator where it is installed)."""

import json
import shutil
import struct
import subprocess

import numpy as np
import pytest

from pbrtool.material.loading import load_material
from tests.common import MATERIALS, fast_lane_keeps, run_pbrtool
from tests.gltf_files import png_bytes

SHARED = {
    "metallic": 1.0, "roughness": 0.3, "clearCoat": 1.0, "clearCoatRoughness": 0.2,
    "sheenColor": {"linear": [0.2, 0.1, 0.05]}, "sheenRoughness": 0.6, "emissive": [30.0, 10.0, 0.0],
    "baseColor": {"acescg": [0.929, 0.788, 0.374]}, "name": "coated gold",
}


def read_glb(data: bytes) -> tuple[dict, bytes]:
    magic, version, length = struct.unpack_from("<4sII", data)
    assert (magic, version, length) == (b"glTF", 2, len(data))
    json_length, json_type = struct.unpack_from("<I4s", data, 12)
    document = json.loads(data[20:20 + json_length])
    bin_length, bin_type = struct.unpack_from("<I4s", data, 20 + json_length)
    assert (json_type, bin_type) == (b"JSON", b"BIN\0")
    return document, data[28 + json_length:28 + json_length + bin_length]


def accessor(document, blob, index):
    acc = document["accessors"][index]
    view = document["bufferViews"][acc["bufferView"]]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[acc["type"]]
    dtype = {5126: np.float32, 5125: np.uint32}[acc["componentType"]]
    values = np.frombuffer(blob, dtype, acc["count"] * width, view.get("byteOffset", 0) + acc.get("byteOffset", 0))
    return values.reshape(acc["count"], width)


@pytest.mark.slow
def test_json_to_glb_and_back_keeps_the_shared_values(tmp_path):
    (tmp_path / "coated.json").write_text(json.dumps(SHARED))
    first = run_pbrtool("convert", "coated.json", "-o", "coated.glb", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    back = run_pbrtool("convert", "coated.glb", "-o", "back.json", cwd=tmp_path)
    assert back.returncode == 0, back.stderr
    original = load_material(json.dumps(SHARED)).material
    again = load_material((tmp_path / "back.json").read_bytes()).material
    assert again.baseColor.rec709() == pytest.approx(original.baseColor.rec709(), abs=1e-6)
    assert again.sheenColor.rec709() == pytest.approx(original.sheenColor.rec709(), abs=1e-6)
    for name in ("metallic", "roughness", "clearCoat", "clearCoatRoughness", "sheenRoughness", "emissive", "name"):
        assert getattr(again, name) == pytest.approx(getattr(original, name), abs=1e-6), name


@pytest.mark.slow
def test_reflectance_travels_as_an_ior(tmp_path):
    (tmp_path / "plastic.json").write_text(json.dumps({"baseColor": [0.5, 0.5, 0.5], "reflectance": 0.35}))
    assert run_pbrtool("convert", "plastic.json", "-o", "plastic.gltf", cwd=tmp_path).returncode == 0
    ior = json.loads((tmp_path / "plastic.gltf").read_text())["materials"][0]["extensions"]["KHR_materials_ior"]["ior"]
    f0 = 0.16 * 0.35 ** 2  # Filament's reflectance remapping
    assert ((ior - 1) / (ior + 1)) ** 2 == pytest.approx(f0)
    assert run_pbrtool("convert", "plastic.gltf", "-o", "back.json", cwd=tmp_path).returncode == 0
    back = json.loads((tmp_path / "back.json").read_text())
    assert ((back["ior"] - 1) / (back["ior"] + 1)) ** 2 == pytest.approx(f0)


@pytest.mark.slow
def test_the_glb_is_a_sphere_with_its_textures(tmp_path):
    texels = np.zeros((8, 8, 3), np.uint8)
    texels[..., 1] = 128
    png_bytes(texels, tmp_path, "orm.png")
    (tmp_path / "m.json").write_text(json.dumps({"baseColor": [0.5, 0.5, 0.5], "metallicRoughnessTexture": "orm.png"}))
    assert run_pbrtool("convert", "m.json", "-o", "m.glb", cwd=tmp_path).returncode == 0
    document, blob = read_glb((tmp_path / "m.glb").read_bytes())
    primitive = document["meshes"][0]["primitives"][0]
    positions = accessor(document, blob, primitive["attributes"]["POSITION"])
    normals = accessor(document, blob, primitive["attributes"]["NORMAL"])
    uvs = accessor(document, blob, primitive["attributes"]["TEXCOORD_0"])
    indices = accessor(document, blob, primitive["indices"]).ravel()
    assert np.allclose(np.linalg.norm(positions, axis=1), 1, atol=1e-6) and np.allclose(normals, positions)
    assert uvs.min() >= 0 and uvs.max() <= 1 and indices.max() < len(positions) and len(indices) % 3 == 0
    # every triangle faces outwards (counter-clockwise seen from outside, glTF's front face)
    a, b, c = (positions[indices[i::3]] for i in range(3))
    normal = np.cross(b - a, c - a)
    big = np.linalg.norm(normal, axis=1) > 1e-9
    assert np.all(np.sum(normal[big] * (a + b + c)[big], axis=1) > 0)
    view = document["bufferViews"][document["images"][0]["bufferView"]]
    embedded = blob[view["byteOffset"]:view["byteOffset"] + view["byteLength"]]
    assert embedded == (tmp_path / "orm.png").read_bytes()
    assert document["materials"][0]["pbrMetallicRoughness"]["metallicRoughnessTexture"]["index"] == 0


@pytest.mark.skipif(shutil.which("node") is None, reason="needs Node.js and npm's gltf-validator")
def test_khronos_validator_accepts_the_output(tmp_path):
    probe = subprocess.run(["node", "-e", "require('gltf-validator')"], capture_output=True, cwd=tmp_path)
    if probe.returncode != 0:
        pytest.skip("npm's gltf-validator is not installed")
    assert run_pbrtool("convert", MATERIALS / "gold.json", "-o", "gold.glb", cwd=tmp_path).returncode == 0
    script = ("const v=require('gltf-validator');const fs=require('fs');"
              "v.validateBytes(new Uint8Array(fs.readFileSync('gold.glb'))).then(r=>"
              "console.log(r.issues.numErrors+' '+r.issues.numWarnings))")
    result = subprocess.run(["node", "-e", script], capture_output=True, text=True, cwd=tmp_path)
    assert result.stdout.split() == ["0", "0"]


@pytest.mark.parametrize("args, words", fast_lane_keeps(keep=0, cases=[
    (["gold.json", "-o", "gold.png"], "name a .gltf or .glb output"),
    (["gold.json", "-o", "gold.json"], "is the file being converted"),
    (["two.gltf", "-o", "one.json"], "has 2 materials ('a', 'b'); choose one with --material"),
    (["two.gltf", "--material", "c", "-o", "one.json"], "has no material 'c'"),
    (["two.gltf", "-o", "one.glb"], "name a .json output"),
]))
def test_usage_errors_are_one_line(tmp_path, args, words):
    shutil.copy(MATERIALS / "gold.json", tmp_path / "gold.json")
    (tmp_path / "two.gltf").write_text(json.dumps({"asset": {"version": "2.0"},
                                                   "materials": [{"name": "a"}, {"name": "b"}]}))
    result = run_pbrtool("convert", *args, cwd=tmp_path)
    assert result.returncode == 2 and words in result.stderr and "Traceback" not in result.stderr


def test_a_material_chosen_by_name_and_what_cannot_travel_is_said(tmp_path):
    (tmp_path / "two.gltf").write_text(json.dumps({"asset": {"version": "2.0"}, "materials": [
        {"name": "a"}, {"name": "glass", "pbrMetallicRoughness": {"metallicFactor": 0},
                        "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1}}}]}))
    result = run_pbrtool("convert", "two.gltf", "--material", "glass", "-o", "glass.json", cwd=tmp_path)
    assert result.returncode == 0 and "KHR_materials_transmission was not converted" in result.stderr
    assert json.loads((tmp_path / "glass.json").read_text())["metallic"] == 0


def test_an_unlit_materials_emissive_is_named_not_dropped_in_silence(tmp_path):
    (tmp_path / "sign.json").write_text(json.dumps({"shadingModel": "unlit", "baseColor": [0.2, 0.3, 0.4],
                                                    "emissive": [5.0, 2.0, 1.0]}))
    result = run_pbrtool("convert", "sign.json", "-o", "sign.glb", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "emissive was not converted: glTF's KHR_materials_unlit draws the base colour alone" in result.stderr
    document, _ = read_glb((tmp_path / "sign.glb").read_bytes())
    assert document["materials"][0].get("emissiveFactor", [0, 0, 0]) == [0, 0, 0]
    assert "KHR_materials_emissive_strength" not in document["materials"][0]["extensions"]
