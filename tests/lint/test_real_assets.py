"""A glTF asset nobody on the project wrote (tests/data/gltf/BoxTextured.glb, Khronos' sample):
its texel findings agree with a count made here from its embedded PNG, decoded by OpenImageIO
and judged with Filament's thresholds written out."""

import json
import struct

import numpy as np
import OpenImageIO as oiio

from pbrtool.lint.assets import lint_gltf
from pbrtool.lint.config import LintConfig
from tests.common import ROOT

BOX = ROOT / "tests" / "data" / "gltf" / "BoxTextured.glb"


def glb_parts(data: bytes):
    json_length = struct.unpack_from("<I", data, 12)[0]
    document = json.loads(data[20:20 + json_length])
    bin_length = struct.unpack_from("<I", data, 20 + json_length)[0]
    return document, data[28 + json_length:28 + json_length + bin_length]


def test_box_textured_counts_match_a_direct_count(tmp_path):
    document, blob = glb_parts(BOX.read_bytes())
    material = document["materials"][0]["pbrMetallicRoughness"]
    assert material["metallicFactor"] == 0 and material["baseColorFactor"] == [1, 1, 1, 1]  # a plain dielectric
    image = document["images"][document["textures"][material["baseColorTexture"]["index"]]["source"]]
    view = document["bufferViews"][image["bufferView"]]
    png = tmp_path / "logo.png"
    png.write_bytes(blob[view.get("byteOffset", 0):view.get("byteOffset", 0) + view["byteLength"]])
    texels = oiio.ImageBuf(str(png)).get_pixels(oiio.UINT8)[..., :3].astype(int)  # sRGB codes
    covered = texels.shape[0] * texels.shape[1]  # alphaMode OPAQUE: every texel
    dark = int(np.count_nonzero(texels.min(-1) < 50))
    bright = int(np.count_nonzero(texels.max(-1) > 240))
    found = {f.rule: f.counts for f in lint_gltf(str(BOX), LintConfig()).findings}
    assert found["PBR221"]["texels"] == dark and found["PBR221"]["covered"] == covered
    assert found["PBR222"]["texels"] == bright
    assert set(found) == {"PBR221", "PBR222"}  # no metal, no metallic texture: nothing else applies


def test_a_web_page_saved_as_glb_is_one_error(tmp_path):
    page = tmp_path / "DamagedHelmet.glb"  # what a failed download of a sample asset really gave
    page.write_text("\n\n<!DOCTYPE html>\n<html lang=\"en\"><head></head></html>\n")
    (finding,) = lint_gltf(str(page), LintConfig()).findings
    assert finding.rule == "PBR107" and "HTML" in finding.message
