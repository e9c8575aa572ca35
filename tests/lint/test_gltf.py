"""glTF assets linted through gltfio's mapping: pointers into the glTF, line:column in .gltf,
.gltf and .glb of one asset alike, textures texel by texel, extensions pbrtool cannot check."""

import json

import numpy as np
import pytest

from pbrtool.lint.assets import lint_gltf
from pbrtool.lint.config import LintConfig
from pbrtool.lint.engine import lint_bytes
from pbrtool.material.gltf_mapping import map_materials
from tests.gltf_files import data_uri, embed_images_in_glb, glb_bytes, png_bytes


def findings(path, **config):
    return lint_gltf(str(path), LintConfig(**config)).findings


def asset(materials, **extra):
    return {"asset": {"version": "2.0"}, "materials": materials, **extra}


def test_metallic_defaults_to_one_as_in_gltf(tmp_path):
    # a glTF material with only a grey baseColorFactor is a rough *metal* (metallicFactor's default is 1)
    path = tmp_path / "grey.gltf"
    path.write_text(json.dumps(asset([{"pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.2, 0.2, 1]}}]), indent=2))
    (found,) = findings(path)
    assert (found.rule, found.pointer) == ("PBR202", "/materials/0/pbrMetallicRoughness/baseColorFactor")
    text = path.read_text().splitlines()
    assert '"baseColorFactor"' in text[found.line - 1]  # the line really holds the property


@pytest.mark.parametrize("material, rule, pointer", [
    ({"pbrMetallicRoughness": {"metallicFactor": 0.0}, "extensions": {"KHR_materials_ior": {"ior": 1.2}}},
     "PBR204", "/materials/0/extensions/KHR_materials_ior/ior"),
    # specular 0.3 of f0 4 %: f0 1.2 %, reflectance sqrt(0.012 / 0.16) = 0.27 < 0.35
    ({"pbrMetallicRoughness": {"metallicFactor": 0.0},
      "extensions": {"KHR_materials_specular": {"specularFactor": 0.3}}},
     "PBR204", "/materials/0/extensions/KHR_materials_specular"),
    ({"pbrMetallicRoughness": {"metallicFactor": 0.0},
      "extensions": {"KHR_materials_clearcoat": {"clearcoatFactor": 0.5, "clearcoatRoughnessFactor": 0.2}}},
     "PBR206", "/materials/0/extensions/KHR_materials_clearcoat/clearcoatFactor"),
    ({"pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 0.01}},
     "PBR205", "/materials/0/pbrMetallicRoughness/roughnessFactor"),
    ({"pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 2}},
     "PBR103", "/materials/0/pbrMetallicRoughness/roughnessFactor"),
    ({"pbrMetallicRoughness": {"metallicFactor": 0.5}}, "PBR203", "/materials/0/pbrMetallicRoughness/metallicFactor"),
    ({"pbrMetallicRoughness": {"metallicFactor": 0.0}, "extensions": {"KHR_materials_transmission": {}}},
     "PBR213", "/materials/0/extensions/KHR_materials_transmission"),
    ({"pbrMetallicRoughness": {"metallicFactor": 0.0}, "extensions": {"KHR_materials_anisotropy": {}}},
     "PBR213", "/materials/0/extensions/KHR_materials_anisotropy"),
    ({"pbrMetallicRoughness": {"metallicFactor": 0.0},
      "extensions": {"KHR_materials_sheen": {"sheenColorFactor": [0.02, 0.3, 0.9]}}}, None, None),
])
def test_each_property_is_checked_where_gltf_keeps_it(tmp_path, material, rule, pointer):
    material["pbrMetallicRoughness"].setdefault("baseColorFactor", [0.5, 0.5, 0.5, 1])  # glTF's white: too bright
    path = tmp_path / "m.gltf"
    path.write_text(json.dumps(asset([material]), indent=1))
    found = findings(path)
    if rule is None:
        assert found == []
        return
    assert [(f.rule, f.pointer) for f in found] == [(rule, pointer)]
    assert found[0].line > 1


def test_gltfio_specular_mapping():
    (mapped,) = map_materials(asset([{
        "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.6, 0.4, 1], "metallicFactor": 0.25},
        "extensions": {"KHR_materials_ior": {"ior": 1.5},
                       "KHR_materials_specular": {"specularFactor": 0.5, "specularColorFactor": [1, 0.5, 30]}}}]))
    # f0 = base m + min(f0_ior c, 1) s (1 - m), f90 = m + s (1 - m), f0_ior = 0.04 at IOR 1.5
    dielectric = [min(0.04 * c, 1.0) * 0.5 for c in (1, 0.5, 30)]
    f0 = [b * 0.25 + d * 0.75 for b, d in zip((0.8, 0.6, 0.4), dielectric)]
    assert mapped.specular[0] == pytest.approx(f0) and mapped.specular[1] == pytest.approx(0.25 + 0.5 * 0.75)
    # pbrtool's reflectance holds the mean dielectric f0, up to its ceiling (reflectance 1: f0 16 %)
    assert 0.16 * mapped.values["reflectance"] ** 2 == pytest.approx(min(sum(dielectric) / 3, 0.16))


def test_emissive_strength_and_unlit():
    (lit, unlit) = map_materials(asset([
        {"emissiveFactor": [1, 0.5, 0], "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 40}}},
        {"pbrMetallicRoughness": {"metallicFactor": 0.0}, "extensions": {"KHR_materials_unlit": {}}}]))
    assert lit.values["emissive"] == [40, 20, 0]
    assert unlit.values["shadingModel"] == "unlit" and "metallic" not in unlit.values


def textured_asset(tmp_path):
    base = np.full((32, 32, 4), 128, np.uint8)
    base[:, :8, :3] = 15  # a quarter too dark
    base[..., 3] = 255
    mr = np.zeros((32, 32, 3), np.uint8)
    mr[..., 1] = 180
    images = [png_bytes(base, tmp_path, "b.png"), png_bytes(mr, tmp_path, "mr.png")]
    document = asset([
        {"name": "rock", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0},
                                                   "metallicRoughnessTexture": {"index": 1}},
         "extensions": {"KHR_materials_volume": {"thicknessFactor": 1}}},
        {"name": "brass", "pbrMetallicRoughness": {"baseColorFactor": [0.1, 0.1, 0.1, 1], "roughnessFactor": 0.5}},
    ], textures=[{"source": 0}, {"source": 1}], images=[{"uri": data_uri(images[0])}, {"uri": data_uri(images[1])}],
        extensionsUsed=["KHR_materials_volume"])
    return document, images


def test_gltf_and_glb_of_one_asset_give_the_same_findings(tmp_path):
    document, images = textured_asset(tmp_path)
    (tmp_path / "rock.gltf").write_text(json.dumps(document, indent=2))
    glb_document, blob = embed_images_in_glb(document, images)
    (tmp_path / "rock.glb").write_bytes(glb_bytes(glb_document, blob))
    as_text = findings(tmp_path / "rock.gltf")
    as_binary = findings(tmp_path / "rock.glb")

    def key(f):
        return (f.rule, f.pointer, f.message, json.dumps(f.counts))

    assert sorted(map(key, as_text)) == sorted(map(key, as_binary))
    rules = {f.rule: f for f in as_text}
    assert set(rules) == {"PBR221", "PBR213", "PBR202"}
    dark = rules["PBR221"]
    assert dark.pointer == "/materials/0/pbrMetallicRoughness/baseColorTexture"
    assert dark.counts == {"texels": 256, "covered": 1024, "share": 0.25, "region": [0, 0, 7, 31]}
    assert "25.0 %" in dark.message and "x 0-7, y 0-31" in dark.message


def test_texel_tolerance_decides(tmp_path):
    document, _ = textured_asset(tmp_path)
    (tmp_path / "rock.gltf").write_text(json.dumps(document))
    assert "PBR221" in {f.rule for f in findings(tmp_path / "rock.gltf", texel_tolerance=0.24)}
    assert "PBR221" not in {f.rule for f in findings(tmp_path / "rock.gltf", texel_tolerance=0.25)}


def test_a_textured_factor_is_judged_per_texel_not_as_a_constant(tmp_path):
    # baseColorFactor 0.1 alone is too dark for a dielectric; times a white texture it still is, texel by texel
    white = png_bytes(np.full((4, 4, 3), 255, np.uint8), tmp_path)
    document = asset([{"pbrMetallicRoughness": {"baseColorFactor": [0.01, 0.01, 0.01, 1], "metallicFactor": 0,
                                                "baseColorTexture": {"index": 0}}}],
                     textures=[{"source": 0}], images=[{"uri": data_uri(white)}])
    (tmp_path / "t.gltf").write_text(json.dumps(document))
    assert [f.rule for f in findings(tmp_path / "t.gltf")] == ["PBR221"]


@pytest.mark.parametrize("content, words", [
    (b"glTF\x02\x00\x00\x00", "shorter than its 20-byte header"),
    (b"{not json", "not valid glTF JSON"),
    (json.dumps({"asset": {"version": "1.0"}}).encode(), "pbrtool reads glTF 2.0"),
    (b"\xff\xfe\x00", "neither a GLB file nor UTF-8"),
])
def test_a_damaged_file_is_one_error(tmp_path, content, words):
    path = tmp_path / "bad.glb"
    path.write_bytes(content)
    (found,) = findings(path)
    assert found.rule == "PBR107" and found.severity == "error" and words in found.message


def test_a_missing_or_broken_texture_is_an_error(tmp_path):
    document = asset([{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicRoughnessTexture":
                                                {"index": 1}}}],
                     textures=[{"source": 0}, {"source": 1}], images=[{"uri": "missing.png"},
                                                                      {"uri": data_uri(b"not a png")}])
    (tmp_path / "m.gltf").write_text(json.dumps(document))
    found = [f for f in findings(tmp_path / "m.gltf") if f.rule == "PBR108"]
    assert [f.pointer for f in found] == ["/materials/0/pbrMetallicRoughness/baseColorTexture",
                                          "/materials/0/pbrMetallicRoughness/metallicRoughnessTexture"]
    assert "missing.png" in found[0].message


def test_an_occlusion_strength_outside_its_range_is_named(tmp_path):
    path = tmp_path / "ao.gltf"
    path.write_text(json.dumps(asset([{"pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1],
                                                                "metallicFactor": 0},
                                       "occlusionTexture": {"index": 0, "strength": 2}}])))
    found = [f for f in findings(path) if f.rule == "PBR107"]
    assert [f.pointer for f in found] == ["/materials/0/occlusionTexture/strength"]


def test_a_pbrtool_metallic_texture_is_used_at_full_strength(tmp_path):
    # with a metallicRoughnessTexture and no metallic, the factor is 1 (glTF's), not the constant default 0
    png_bytes(np.full((4, 4, 3), 100, np.uint8), tmp_path, "grey.png")
    metal = np.zeros((4, 4, 3), np.uint8)
    metal[..., 1:] = 255
    png_bytes(metal, tmp_path, "metal.png")
    document = {"baseColor": [1, 1, 1], "baseColorTexture": "grey.png", "metallicRoughnessTexture": "metal.png"}
    path = tmp_path / "m.json"
    rules = {f.rule for f in lint_bytes(str(path), json.dumps(document).encode(), LintConfig()).findings}
    assert rules == {"PBR223"}  # a dark metal (luma 100)
    document["metallic"] = 0.0
    rules = {f.rule for f in lint_bytes(str(path), json.dumps(document).encode(), LintConfig()).findings}
    assert rules == set()  # told metallic 0: a dielectric of 100 sRGB, which is fine


def test_a_bad_color_component_points_at_the_gltf_factor(tmp_path):
    path = tmp_path / "neg.gltf"
    path.write_text(json.dumps(asset([{"pbrMetallicRoughness": {"baseColorFactor": [0.5, -0.5, 0.5, 1]}}]), indent=1))
    (found,) = findings(path)
    assert (found.rule, found.pointer) == ("PBR103", "/materials/0/pbrMetallicRoughness/baseColorFactor/1")
    assert "-0.5" in path.read_text().splitlines()[found.line - 1]


def test_a_ktx2_texture_is_not_checked_and_says_so(tmp_path):
    document = asset([{"pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1], "metallicFactor": 0,
                                                "baseColorTexture": {"index": 0}}}],
                     textures=[{"extensions": {"KHR_texture_basisu": {"source": 0}}}],
                     images=[{"uri": "base.ktx2", "mimeType": "image/ktx2"}], extensionsUsed=["KHR_texture_basisu"])
    (tmp_path / "k.gltf").write_text(json.dumps(document))
    (found,) = findings(tmp_path / "k.gltf")
    assert (found.rule, found.severity) == ("PBR213", "info") and "KHR_texture_basisu image" in found.message
    assert found.pointer == "/materials/0/pbrMetallicRoughness/baseColorTexture"
