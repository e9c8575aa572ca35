"""pbrtool materials to glTF materials and back, in-process: each property where glTF keeps it,
with the values worked out by hand, and the round trip through gltfio's mapping."""

import json

import pytest

from pbrtool.material.gltf_mapping import map_materials, to_gltf_material
from pbrtool.material.loading import load_material


def material(**properties):
    return load_material(json.dumps(properties)).material


def test_each_property_goes_where_gltf_keeps_it():
    source = material(name="coat", baseColor={"linear": [0.2, 0.4, 0.6]}, metallic=0.0, roughness=0.3,
                      ior=1.6, clearCoat=1.0, clearCoatRoughness=0.1, sheenColor={"linear": [0.1, 0.2, 0.3]},
                      sheenRoughness=0.4, emissive=[50.0, 25.0, 0.0])
    gltf, used = to_gltf_material(source, {"baseColorTexture": 0, "normalTexture": 1})
    assert gltf["name"] == "coat"
    pbr = gltf["pbrMetallicRoughness"]
    assert pbr["baseColorFactor"] == pytest.approx([0.2, 0.4, 0.6, 1.0])
    assert (pbr["metallicFactor"], pbr["roughnessFactor"]) == (0.0, 0.3)
    assert pbr["baseColorTexture"] == {"index": 0} and gltf["normalTexture"] == {"index": 1}
    extensions = gltf["extensions"]
    # beside a clear coat the ior goes alone (see test_a_clear_coat_never_travels_with_the_specular_extension)
    assert extensions["KHR_materials_ior"] == {"ior": 1.6} and "KHR_materials_specular" not in extensions
    assert extensions["KHR_materials_clearcoat"] == {"clearcoatFactor": 1.0, "clearcoatRoughnessFactor": 0.1}
    assert extensions["KHR_materials_sheen"]["sheenColorFactor"] == pytest.approx([0.1, 0.2, 0.3])
    assert extensions["KHR_materials_sheen"]["sheenRoughnessFactor"] == 0.4
    # emissiveFactor is at most 1 in glTF: 50 nits go as factor [1, 0.5, 0] x strength 50
    assert gltf["emissiveFactor"] == pytest.approx([1.0, 0.5, 0.0])
    assert extensions["KHR_materials_emissive_strength"] == {"emissiveStrength": 50.0}
    assert used == sorted(extensions)


def test_small_emissive_needs_no_strength_and_black_none():
    gltf, _ = to_gltf_material(material(emissive=[0.5, 0.25, 0.0]), {})
    assert gltf["emissiveFactor"] == [0.5, 0.25, 0.0] and "extensions" not in gltf
    gltf, _ = to_gltf_material(material(), {})
    assert "emissiveFactor" not in gltf and "name" not in gltf


def test_reflectance_becomes_the_ior_of_the_same_f0():
    gltf, _ = to_gltf_material(material(reflectance=0.35), {})
    ior = gltf["extensions"]["KHR_materials_ior"]["ior"]
    assert ((ior - 1) / (ior + 1)) ** 2 == pytest.approx(0.16 * 0.35 ** 2)
    gltf, _ = to_gltf_material(material(), {})  # the default reflectance is glTF's default IOR 1.5
    assert "extensions" not in gltf


def test_unlit_and_srgb_colors():
    gltf, used = to_gltf_material(material(shadingModel="unlit", baseColor=[0.5, 0.5, 0.5]), {})
    assert used == ["KHR_materials_unlit"] and gltf["extensions"]["KHR_materials_unlit"] == {}
    decoded = ((0.5 + 0.055) / 1.055) ** 2.4  # IEC 61966-2-1
    assert gltf["pbrMetallicRoughness"]["baseColorFactor"] == pytest.approx([decoded] * 3 + [1.0], abs=1e-6)


def test_a_metallic_texture_without_metallic_is_glTF_s_factor_one():
    gltf, _ = to_gltf_material(material(metallicRoughnessTexture="orm.png"), {"metallicRoughnessTexture": 0})
    assert gltf["pbrMetallicRoughness"]["metallicFactor"] == 1.0
    assert gltf["pbrMetallicRoughness"]["metallicRoughnessTexture"] == {"index": 0}


@pytest.mark.parametrize("properties", [
    {"baseColor": {"linear": [0.9, 0.6, 0.2]}, "metallic": 1.0, "roughness": 0.2},
    {"baseColor": [0.5, 0.5, 0.5], "ior": 1.45, "clearCoat": 1.0, "clearCoatRoughness": 0.05},
    {"baseColor": [0.3, 0.2, 0.1], "sheenColor": {"linear": [0.5, 0.4, 0.3]}, "sheenRoughness": 0.7},
    {"shadingModel": "unlit", "baseColor": [0.1, 0.8, 0.2]},
])
def test_round_trip_through_the_gltf_mapping(properties):
    source = material(**properties)
    gltf, used = to_gltf_material(source, {})
    (mapped,) = map_materials({"asset": {"version": "2.0"}, "materials": [gltf], "extensionsUsed": used})
    back = material(**mapped.values)
    assert back.baseColor.rec709() == pytest.approx(source.baseColor.rec709(), abs=1e-9)
    assert back.shadingModel == source.shadingModel and mapped.unsupported == []
    for name in ("emissive", "clearCoat", "clearCoatRoughness", "sheenRoughness", "ior"):
        assert getattr(back, name) == pytest.approx(getattr(source, name)), name
    if source.shadingModel != "unlit":
        assert (back.metallic, back.roughness) == pytest.approx((source.metallic, source.roughness))
    if source.sheenColor is not None:
        assert back.sheenColor.rec709() == pytest.approx(source.sheenColor.rec709())


def test_pointers_of_mapped_properties():
    (mapped,) = map_materials({"asset": {"version": "2.0"}, "materials": [
        {"pbrMetallicRoughness": {"roughnessFactor": 0.5}, "extensions": {
            "KHR_materials_ior": {"ior": 1.4}, "KHR_materials_sheen": {"sheenColorFactor": [1, 0, 0],
                                                                        "sheenRoughnessFactor": 0.2}}}]})
    assert mapped.gltf_pointer("/roughness") == "/materials/0/pbrMetallicRoughness/roughnessFactor"
    assert mapped.gltf_pointer("/ior") == "/materials/0/extensions/KHR_materials_ior/ior"
    sheen = "/materials/0/extensions/KHR_materials_sheen/sheenColorFactor"
    assert mapped.gltf_pointer("/sheenColor/linear/1") == sheen + "/1" and mapped.gltf_pointer("/sheenColor") == sheen
    assert mapped.gltf_pointer("/sheenRoughness") == "/materials/0/extensions/KHR_materials_sheen/sheenRoughnessFactor"
    assert mapped.gltf_pointer("/anisotropy") == "/materials/0"  # not in the glTF: the material itself
    assert mapped.values["metallic"] == 1.0 and mapped.name == "material 0" and "name" not in mapped.values


@pytest.mark.parametrize("entry, problem, says", [
    ({"pbrMetallicRoughness": 3}, "/materials/0/pbrMetallicRoughness", "pbrMetallicRoughness is not an object"),
    ({"extensions": []}, "/materials/0/extensions", "extensions is not an object"),
    ({"pbrMetallicRoughness": {"baseColorTexture": {"index": "0"}}},
     "/materials/0/pbrMetallicRoughness/baseColorTexture", 'a textureInfo needs an integer "index"'),
    ({"extensions": {"KHR_materials_specular": {"specularColorFactor": [1, 1]}}},
     "/materials/0/extensions/KHR_materials_specular/specularColorFactor", "not three numbers"),
])
def test_malformed_materials_are_problems_with_pointers(entry, problem, says):
    (mapped,) = map_materials({"materials": [entry]})
    assert [pointer for pointer, _ in mapped.problems] == [problem] and says in mapped.problems[0][1]


def test_specular_with_a_malformed_base_color_or_ior():
    (short, low) = map_materials({"materials": [
        {"pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5], "metallicFactor": 0.5},
         "extensions": {"KHR_materials_specular": {"specularFactor": 1.0}}},
        {"pbrMetallicRoughness": {"metallicFactor": 0.0},
         "extensions": {"KHR_materials_ior": {"ior": 0.5}, "KHR_materials_specular": {"specularFactor": 1.0}}}]})
    # a base color that is not three numbers counts as white; an IOR below 1 as glTF's 1.5 (f0 4 %)
    assert short.specular[0] == pytest.approx([0.5 + 0.5 * 0.04] * 3)
    assert low.specular[0] == pytest.approx([0.04] * 3)


def test_an_unlit_emissive_has_no_gltf_form():
    """KHR_materials_unlit draws the base colour alone (gltfio too: tests/engine): the emissive of an
    unlit material is neither written nor read."""
    gltf, used = to_gltf_material(material(shadingModel="unlit", emissive=[3.0, 2.0, 1.0]), {})
    assert "emissiveFactor" not in gltf and used == ["KHR_materials_unlit"]
    (mapped,) = map_materials({"materials": [{"emissiveFactor": [1, 0.5, 0], "extensions": {
        "KHR_materials_unlit": {}, "KHR_materials_emissive_strength": {"emissiveStrength": 4}}}]})
    assert "emissive" not in mapped.values


def test_unlit_drops_every_lit_only_property():
    (mapped,) = map_materials({"materials": [{"extensions": {
        "KHR_materials_unlit": {}, "KHR_materials_clearcoat": {"clearcoatFactor": 1, "clearcoatRoughnessFactor": 0.2},
        "KHR_materials_sheen": {"sheenColorFactor": [1, 1, 1], "sheenRoughnessFactor": 0.5},
        "KHR_materials_ior": {"ior": 1.4}}}]})
    assert set(mapped.values) == {"baseColor", "shadingModel"}


def test_alpha_modes_and_a_material_that_is_not_an_object():
    mask, blend, odd = map_materials({"materials": [{"alphaMode": "MASK", "alphaCutoff": 0.3},
                                                    {"alphaMode": "BLEND", "pbrMetallicRoughness": {
                                                        "baseColorFactor": [1, 1, 1, 0.5]}},
                                                    {"alphaMode": "SOMETIMES"}]})
    assert (mask.alpha_mode, mask.alpha_cutoff) == ("MASK", 0.3)
    assert (blend.alpha_mode, blend.base_alpha) == ("BLEND", 0.5)
    assert odd.alpha_mode == "OPAQUE"
    (broken,) = map_materials({"materials": [7]})
    assert broken.values == {} and broken.problems == [("/materials/0", "a material is a JSON object")]
    assert broken.name == "material 0"


@pytest.mark.parametrize("properties, ior", [
    ({"reflectance": 0.5}, None),  # f0 4 %: glTF's default, no extension (its IOR rounds to 1.4999999999999998)
    ({"ior": 1.5}, None),
    ({}, None),
    ({"ior": 1.33}, 1.33),
    ({"reflectance": 0.8}, (1 + 0.32) / (1 - 0.32)),  # f0 = 0.16 r^2 = 0.1024, sqrt 0.32
])
def test_an_ior_is_written_with_the_specular_extension_gltfio_needs(properties, ior):
    """gltfio takes KHR_materials_ior only beside KHR_materials_specular (tests/engine): the ior
    travels with the specular extension at its defaults, and not at all at 1.5."""
    gltf, used = to_gltf_material(material(**properties), {})
    extensions = gltf.get("extensions", {})
    if ior is None:
        assert "KHR_materials_ior" not in extensions and "KHR_materials_specular" not in extensions
    else:
        assert extensions["KHR_materials_ior"]["ior"] == pytest.approx(ior, rel=1e-12)
        assert extensions["KHR_materials_specular"] == {}
        assert {"KHR_materials_ior", "KHR_materials_specular"} <= set(used)
        (mapped,) = map_materials({"asset": {"version": "2.0"}, "materials": [gltf], "extensionsUsed": used})
        assert mapped.values["ior"] == pytest.approx(ior, rel=1e-12) and "reflectance" not in mapped.values


@pytest.mark.parametrize("ior", [None, 1.33, 1.8])
def test_sheen_travels_with_the_specular_extension_and_its_f0(ior):
    """gltfio draws sheen right only beside KHR_materials_specular (tests/engine); the f0 of an ior
    goes into specularColorFactor (glTF: f0 = 0.04 specularColor at ior 1.5), and reads back as it."""
    source = material(sheenColor=[0.5, 0.5, 0.5], **({} if ior is None else {"ior": ior}))
    gltf, used = to_gltf_material(source, {})
    specular = gltf["extensions"]["KHR_materials_specular"]
    f0 = 0.04 if ior is None else ((ior - 1) / (ior + 1)) ** 2
    assert specular.get("specularColorFactor", [1.0] * 3) == pytest.approx([f0 / 0.04] * 3)
    (mapped,) = map_materials({"asset": {"version": "2.0"}, "materials": [gltf], "extensionsUsed": used})
    back = material(**mapped.values)
    assert 0.16 * back.reflectance**2 == pytest.approx(f0, rel=1e-9)


@pytest.mark.parametrize("properties", [{"ior": 1.33}, {"reflectance": 0.8, "metallic": 1.0},
                                        {"sheenColor": [0.5] * 3}])
def test_a_clear_coat_never_travels_with_the_specular_extension(properties):
    """gltfio's specular materials draw a coated metal almost black (tests/engine): beside a clear
    coat the ior goes alone, whatever else the material has."""
    gltf, used = to_gltf_material(material(clearCoat=0.5, **properties), {})
    assert "KHR_materials_specular" not in gltf["extensions"] and "KHR_materials_specular" not in used
    assert gltf["extensions"]["KHR_materials_clearcoat"]["clearcoatFactor"] == 0.5
    if "ior" in properties:
        assert gltf["extensions"]["KHR_materials_ior"] == {"ior": 1.33}
