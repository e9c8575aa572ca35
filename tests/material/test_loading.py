import pytest

from pbrtool.material.color import Color
from pbrtool.material.loading import MaterialError, load_material


def issues_of(text):
    with pytest.raises(MaterialError) as caught:
        load_material(text)
    return caught.value.issues


def test_defaults_follow_filament():
    material = load_material("{}").material
    assert material.baseColor == Color((1.0, 1.0, 1.0), "srgb")
    assert (material.metallic, material.roughness, material.reflectance) == (0.0, 1.0, 0.5)
    assert (material.clearCoat, material.clearCoatRoughness, material.anisotropy) == (0.0, 0.0, 0.0)
    assert material.anisotropyDirection == [1.0, 0.0, 0.0]
    assert material.ambientOcclusion == 1.0
    assert material.shadingModel == "lit"
    assert material.ior is None and material.sheenColor is None
    assert not material.is_set("roughness")


@pytest.mark.parametrize(
    "written, expected",
    [
        ('"#ffd891"', Color((1.0, 0xD8 / 255, 0x91 / 255), "srgb")),
        ("[1, 0.85, 0.57]", Color((1.0, 0.85, 0.57), "srgb")),
        ('{"srgb": [0.5, 0.5, 0.5]}', Color((0.5, 0.5, 0.5), "srgb")),
        ('{"linear": [0.2, 0.3, 0.4]}', Color((0.2, 0.3, 0.4), "linear")),
    ],
)
def test_color_forms(written, expected):
    assert load_material(f'{{"baseColor": {written}}}').material.baseColor == expected


@pytest.mark.parametrize(
    "text, kind, pointer",
    [
        ('{"baseColor": [0.1, 0.2, 1.5]}', "out-of-range", "/baseColor/2"),
        ('{"roughness": -0.1}', "out-of-range", "/roughness"),
        ('{"ior": 0.9}', "out-of-range", "/ior"),
        ('{"anisotropy": -1.5}', "out-of-range", "/anisotropy"),
        ('{"emissive": [0, -1, 0]}', "out-of-range", "/emissive/1"),
        ('{"metallic": NaN}', "not-finite", "/metallic"),
        ('{"metallic": 1e400}', "not-finite", "/metallic"),
        ('{"anisotropyDirection": [Infinity, 0, 0]}', "not-finite", "/anisotropyDirection/0"),
        ('{"roughness": "0.5"}', "wrong-type", "/roughness"),
        ('{"roughness": true}', "wrong-type", "/roughness"),
        ('{"baseColor": 7}', "wrong-type", "/baseColor"),
        ('{"baseColor": {"linear": [1, "a", 0]}}', "wrong-type", "/baseColor/linear/1"),
        ('{"baseColor": [1, 1]}', "wrong-length", "/baseColor"),
        ('{"baseColor": {"srgb": [1, 1, 1, 1]}}', "wrong-length", "/baseColor/srgb"),
        ('{"baseColor": "#ffd89"}', "invalid-value", "/baseColor"),
        ('{"shadingModel": "subsurface"}', "invalid-value", "/shadingModel"),
        ('{"name": ""}', "invalid-value", "/name"),
        ('{"metalic": 1}', "unknown-property", "/metalic"),
        ('{"baseColor": {"srgb": [1, 1, 1], "alpha": 1}}', "unknown-property", "/baseColor/alpha"),
        ("[1, 2, 3]", "invalid-json", ""),
        ('{"a": }', "invalid-json", ""),
    ],
)
def test_every_schema_error_class_names_its_pointer(text, kind, pointer):
    issues = issues_of(text)
    assert [(i.kind, i.pointer) for i in issues] == [(kind, pointer)]


def test_unknown_key_suggests_the_property_meant():
    (issue,) = issues_of('{"clearcoat": 1}')
    assert "clearCoat" in issue.fix
    (issue,) = issues_of('{"rougness": 1}')
    assert "roughness" in issue.fix


def test_issue_positions_point_into_the_file():
    text = '{\n  "roughness": 0.5,\n  "baseColor": [0.1, 0.2,\n      7]\n}'
    (issue,) = issues_of(text)
    assert (issue.pointer, issue.line, issue.column) == ("/baseColor/2", 4, 7)
    (issue,) = issues_of('{"roughness": 1,\n  "metalic": 1}')
    assert (issue.line, issue.column) == (2, 3)  # the key, not its value


def test_all_problems_are_reported_at_once():
    issues = issues_of('{"roughness": 2, "metallic": "x", "colour": 1}')
    assert sorted(i.pointer for i in issues) == ["/colour", "/metallic", "/roughness"]


def test_with_changes_keeps_what_was_set_and_validates():
    material = load_material('{"baseColor": {"linear": [0.2, 0.3, 0.4]}, "roughness": 0.3}').material
    changed = material.with_changes(metallic=1.0)
    assert changed.baseColor == material.baseColor and changed.roughness == 0.3 and changed.metallic == 1.0
    assert changed.is_set("metallic") and not changed.is_set("reflectance")
    with pytest.raises(ValueError):
        material.with_changes(roughness=2.0)
