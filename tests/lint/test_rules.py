"""Each rule: a material that triggers it, and a close one that does not."""

import json

import pytest

from pbrtool.lint.config import LintConfig
from pbrtool.lint.engine import lint_bytes
from pbrtool.lint.registry import RULES


def rule_ids(material: dict, **config) -> list[str]:
    report = lint_bytes("m.json", json.dumps(material).encode(), LintConfig(**config))
    return [f.rule for f in report.findings]


CASES = [
    # rule, triggers, does not trigger
    ("PBR201", {"baseColor": [0.1, 0.5, 0.5]}, {"baseColor": [0.2, 0.5, 0.5]}),  # 26 < 50 <= 51
    ("PBR201", {"baseColor": [0.5, 0.5, 0.95]}, {"baseColor": [0.5, 0.5, 0.94]}),  # 242 > 240 >= 240
    ("PBR201", {"baseColor": {"linear": [0.02, 0.5, 0.5]}}, {"baseColor": {"linear": [0.04, 0.5, 0.5]}}),
    # an unlit material's color is emitted as it is, not reflected: no albedo range applies
    ("PBR201", {"shadingModel": "cloth", "baseColor": [0.1] * 3}, {"shadingModel": "unlit", "baseColor": [0.1] * 3}),
    ("PBR202", {"metallic": 1, "baseColor": [0.5, 0.5, 0.5]}, {"metallic": 1, "baseColor": [0.7, 0.7, 0.7]}),
    ("PBR202", {"metallic": 1, "baseColor": "#a9a9a9"}, {"metallic": 1, "baseColor": "#aaaaaa"}),  # 169 < 170 <= 170
    ("PBR203", {"metallic": 0.5, "baseColor": [0.8, 0.8, 0.8]}, {"metallic": 1, "baseColor": [0.8, 0.8, 0.8]}),
    ("PBR204", {"reflectance": 0.3, "baseColor": [0.5] * 3}, {"reflectance": 0.35, "baseColor": [0.5] * 3}),
    ("PBR204", {"ior": 1.2, "baseColor": [0.5] * 3}, {"ior": 1.4, "baseColor": [0.5] * 3}),
    # a pure metal's f0 is its baseColor: its reflectance is ignored (PBR208 says so), not too low
    ("PBR204", {"metallic": 0.99, "reflectance": 0.2, "baseColor": [0.9] * 3},
     {"metallic": 1, "reflectance": 0.2, "baseColor": [0.9] * 3}),
    ("PBR205", {"roughness": 0.02, "baseColor": [0.5] * 3}, {"roughness": 0.045, "baseColor": [0.5] * 3}),
    (
        "PBR205",
        {"clearCoat": 1, "clearCoatRoughness": 0.0, "baseColor": [0.5] * 3},
        {"clearCoat": 1, "clearCoatRoughness": 0.1, "baseColor": [0.5] * 3},
    ),
    (
        "PBR206",
        {"clearCoat": 0.5, "clearCoatRoughness": 0.1, "baseColor": [0.5] * 3},
        {"clearCoat": 1, "clearCoatRoughness": 0.1, "baseColor": [0.5] * 3},
    ),
    (
        "PBR207",
        {"ior": 1.5, "reflectance": 0.7, "baseColor": [0.5] * 3},
        {"ior": 1.5, "reflectance": 0.5, "baseColor": [0.5] * 3},
    ),
    ("PBR208", {"metallic": 1, "reflectance": 0.5, "baseColor": [0.9] * 3}, {"metallic": 1, "baseColor": [0.9] * 3}),
    (
        "PBR208",
        {"metallic": 1, "ior": 1.5, "baseColor": [0.9] * 3},
        {"metallic": 0, "ior": 1.5, "baseColor": [0.5] * 3},
    ),
    (
        "PBR209",
        {"anisotropy": 0.5, "anisotropyDirection": [1, 1, 0], "baseColor": [0.5] * 3},
        {"anisotropy": 0.5, "anisotropyDirection": [0.6, 0.8, 0], "baseColor": [0.5] * 3},
    ),
    (
        "PBR209",
        {"anisotropy": 0.5, "anisotropyDirection": [0.6, 0, 0.8], "baseColor": [0.5] * 3},
        {"anisotropy": 0.5, "anisotropyDirection": [1, 0, 0], "baseColor": [0.5] * 3},
    ),
    (  # z within the 1e-3 tolerance, the tolerance itself included
        "PBR209",
        {"anisotropy": 0.5, "anisotropyDirection": [1, 0, 0.0011], "baseColor": [0.5] * 3},
        {"anisotropy": 0.5, "anisotropyDirection": [1, 0, 0.001], "baseColor": [0.5] * 3},
    ),
    (
        "PBR209",
        {"anisotropy": 0.5, "anisotropyDirection": [0, 0, 0], "baseColor": [0.5] * 3},
        {"anisotropy": 0.5, "baseColor": [0.5] * 3},
    ),
    (
        "PBR210",
        {"shadingModel": "cloth", "metallic": 0, "baseColor": [0.5] * 3},
        {"shadingModel": "cloth", "baseColor": [0.5] * 3},
    ),
    (
        "PBR210",
        {"shadingModel": "unlit", "roughness": 0.5, "baseColor": [0.5] * 3},
        {"shadingModel": "unlit", "emissive": [10, 10, 10], "baseColor": [0.5] * 3},
    ),
    (
        "PBR211",
        {"clearCoatRoughness": 0.3, "baseColor": [0.5] * 3},
        {"clearCoat": 1, "clearCoatRoughness": 0.3, "baseColor": [0.5] * 3},
    ),
    (
        "PBR211",
        {"sheenRoughness": 0.3, "baseColor": [0.5] * 3},
        {"sheenColor": [0.5] * 3, "sheenRoughness": 0.3, "baseColor": [0.5] * 3},
    ),
    (
        "PBR211",
        {"anisotropyDirection": [1, 0, 0], "baseColor": [0.5] * 3},
        {"anisotropy": 0.5, "anisotropyDirection": [1, 0, 0], "baseColor": [0.5] * 3},
    ),
    ("PBR212", {"metallic": 1, "baseColor": {"linear": [1.01, 0.8, 0.4]}},
     {"metallic": 1, "baseColor": {"linear": [1.0, 0.8, 0.4]}}),
    ("PBR212", {"sheenColor": {"acescg": [0.02, 0.3, 0.9]}, "baseColor": [0.5] * 3},
     {"sheenColor": {"acescg": [0.3, 0.3, 0.3]}, "baseColor": [0.5] * 3}),
]

# what each triggering case above says: (pointer, words of the message, words of the fix), written by
# hand: sRGB 0.1 is 26/255; f0 = 0.16 r^2 = 1.44 % at r = 0.3; f0 = (0.2/2.2)^2 = 0.83 % at IOR 1.2;
# |(1, 1, 0)| = 1.414; IOR 1.5 is reflectance sqrt(0.04/0.16) = 0.5
SAYS = [
    ("/baseColor", "darker than 50", "raise every channel"),
    ("/baseColor", "brighter than 240 sRGB; no real non-metal reflects that much diffusely", "lower every channel"),
    ("/baseColor", "darker than 50", "raise every channel"), ("/baseColor", "darker than 50", "raise every channel"),
    ("/baseColor", "below 170 (67 %); only oxidized or dirty metal is that dark", "measured metal"),
    ("/baseColor", "luminosity is 169 sRGB", "measured metal"), ("/metallic", "metallic is 0.5", "use 0 or 1"),
    ("/reflectance", "f0 1.44 %", "reflectance >= 0.35"), ("/ior", "f0 0.83 %", "reflectance >= 0.35"),
    ("/reflectance", "reflectance 0.200 (f0 0.64 %", "reflectance >= 0.35"),
    ("/roughness", "roughness 0.02 is below the desktop renderer's clamp", "set roughness to 0.045"),
    ("/clearCoatRoughness", "clearCoatRoughness 0 is below", "set clearCoatRoughness to 0.045"),
    ("/clearCoat", "clearCoat is 0.5", "use 0 or 1"),
    ("/reflectance", "ior 1.5 means reflectance 0.500, but reflectance is 0.7", "remove one of them"),
    ("/reflectance", "reflectance is ignored by a pure metal", "remove reflectance"),
    ("/ior", "ior is ignored by a pure metal", "remove ior"),
    ("/anisotropyDirection", "length 1.414", "[0.7071, 0.7071, 0]"),
    ("/anisotropyDirection/2", "z = 0.8", "set z to 0"), ("/anisotropyDirection/2", "z = 0.0011", "set z to 0"),
    ("/anisotropyDirection", "zero vector", "[1, 0, 0]"),
    ("/metallic", "ignored by the 'cloth' shading model", "remove metallic"),
    ("/roughness", "ignored by the 'unlit' shading model", "remove roughness"),
    ("/clearCoatRoughness", "clearCoat is 0", "remove clearCoatRoughness"),
    ("/sheenRoughness", "has no effect: there is no sheenColor", "remove sheenRoughness"),
    ("/anisotropyDirection", "anisotropy is 0", "remove anisotropyDirection"),
    ("/baseColor", "[1.010, 0.800, 0.400], outside [0, 1]", "use [1.000, 0.800, 0.400]"),
    ("/sheenColor", "the renderer shades with [0.000,", "to see what the renderer shows"),
]


@pytest.mark.parametrize("rule_id, triggers, clean", CASES)
def test_rule_triggers_and_does_not(rule_id, triggers, clean):
    assert rule_id in rule_ids(triggers)
    assert rule_id not in rule_ids(clean)


@pytest.mark.parametrize("case, says", list(zip(CASES, SAYS, strict=True)))
def test_each_finding_points_at_its_property_and_says_why(case, says):
    rule_id, triggers, _ = case
    pointer, message, fix = says
    report = lint_bytes("m.json", json.dumps(triggers).encode(), LintConfig())
    found = [f for f in report.findings if f.rule == rule_id]
    assert [f.pointer for f in found] == [pointer]
    assert message in found[0].message and fix in found[0].fix and found[0].line >= 1


def test_every_lint_rule_has_a_case():
    lint_rules = {r.id for r in RULES.values() if r.kind == "material" and r.id < "PBR300"}  # PBR3xx: scenes
    assert lint_rules == {case[0] for case in CASES}


def test_tolerant_profile_widens_the_dielectric_range():
    dark = {"baseColor": [0.15, 0.5, 0.5]}  # 38 sRGB: bad strict, fine tolerant (30)
    assert "PBR201" in rule_ids(dark, profile="strict")
    assert "PBR201" not in rule_ids(dark, profile="tolerant")
    assert "PBR201" in rule_ids({"baseColor": [0.1, 0.5, 0.5]}, profile="tolerant")


def test_mobile_target_clamps_higher():
    material = {"roughness": 0.06, "baseColor": [0.5] * 3}
    assert "PBR205" not in rule_ids(material, target="desktop")
    assert "PBR205" in rule_ids(material, target="mobile")


def test_low_reflectance_message_gives_the_implied_ior():
    report = lint_bytes("m.json", b'{"reflectance": 0.25, "baseColor": [0.5, 0.5, 0.5]}', LintConfig())
    (finding,) = report.findings
    # f0 = 0.16 * 0.25^2 = 0.01 -> IOR = (1 + 0.1) / (1 - 0.1) = 1.2222
    assert "IOR 1.222" in finding.message and "1.00 %" in finding.message


def test_gold_from_filament_is_bright_enough():
    """Filament's gold f0 (1.00, 0.85, 0.57) has a dark blue channel but a bright luminosity."""
    assert "PBR202" not in rule_ids({"metallic": 1, "baseColor": "#ffd891"})


def test_default_reflectance_is_not_reported_on_a_metal():
    assert rule_ids({"metallic": 1, "baseColor": [0.9, 0.9, 0.9]}) == []


def test_findings_point_at_the_line_of_the_value():
    text = b'{\n  "baseColor": [0.5, 0.5, 0.5],\n  "metallic": 0.3\n}'
    (finding,) = lint_bytes("m.json", text, LintConfig()).findings
    assert (finding.rule, finding.line, finding.column, finding.pointer) == ("PBR203", 3, 15, "/metallic")


def findings_of(material: dict, rule_id: str) -> list[tuple[str, str, str]]:
    report = lint_bytes("m.json", json.dumps({"baseColor": [0.5] * 3, **material}).encode(), LintConfig())
    return [(f.pointer, f.message, f.fix) for f in report.findings if f.rule == rule_id]


def test_anisotropy_direction_findings_word_for_word():
    """The whole message and fix, as users read them: (1.2, 0, 1.6) has length 2 and z = 1.6, so both
    hits, and the unit vector to use is (0.6, 0, 0.8)."""
    rule = next(r.id for r in RULES.values() if r.name == "anisotropy-direction")
    assert findings_of({"anisotropy": 0.5, "anisotropyDirection": [0, 0, 0]}, rule) == [
        ("/anisotropyDirection", "anisotropyDirection is the zero vector: it has no direction",
         "use a unit tangent-space vector such as [1, 0, 0]")]
    assert sorted(findings_of({"anisotropy": 0.5, "anisotropyDirection": [1.2, 0, 1.6]}, rule)) == [
        ("/anisotropyDirection", "anisotropyDirection has length 2, not 1", "use [0.6, 0, 0.8]"),
        ("/anisotropyDirection/2", "anisotropyDirection has z = 1.6; the direction lies in the tangent plane (z = 0)",
         "set z to 0 and renormalize x, y")]


def test_clear_coat_finding_word_for_word():
    rule = next(r.id for r in RULES.values() if r.name == "clear-coat-not-binary")
    assert findings_of({"clearCoat": 0.5}, rule) == [
        ("/clearCoat", "clearCoat is 0.5; a coat is there (1) or not (0)",
         "use 0 or 1; in between only for a coat that is wearing off")]


def _only(material: dict) -> list[tuple[str, str, str, str]]:
    report = lint_bytes("m.json", json.dumps(material).encode(), LintConfig())
    return [(f.rule, f.pointer, f.message, f.fix) for f in report.findings]


def test_more_findings_word_for_word():
    assert _only({"baseColor": "#101010"}) == [
        ("PBR201", "/baseColor", "dielectric baseColor (16, 16, 16) has a channel darker than 50 sRGB (strict); "
         "no real non-metal is that dark", "raise every channel to at least 50 sRGB (charcoal is about 50)")]
    assert _only({"baseColor": [0.5] * 3, "ior": 1.5, "reflectance": 0.7}) == [
        ("PBR207", "/reflectance", "ior 1.5 means reflectance 0.500, but reflectance is 0.7; pbrtool uses ior",
         "remove one of them (keep ior above 2.333, where reflectance cannot reach)")]
    assert _only({"baseColor": "#606060", "metallic": 1}) == [
        ("PBR202", "/baseColor", "metal baseColor luminosity is 96 sRGB, below 170 (67 %); only oxidized or dirty "
         "metal is that dark", "use a measured metal f0 (see materials/) or make it a dielectric (metallic 0)")]
    assert _only({"baseColor": [0.5] * 3, "metallic": 0.5}) == [
        ("PBR203", "/metallic", "metallic is 0.5; real surfaces are metal (1) or not (0)",
         "use 0 or 1; values in between only for transitions such as rust or dirt")]
    assert _only({"baseColor": [0.5] * 3, "clearCoatRoughness": 0.3}) == [
        ("PBR211", "/clearCoatRoughness", "clearCoatRoughness has no effect: clearCoat is 0",
         "remove clearCoatRoughness, or enable its lobe")]
    assert _only({"baseColor": [0.5] * 3, "anisotropyDirection": [1, 0, 0]}) == [
        ("PBR211", "/anisotropyDirection", "anisotropyDirection has no effect: anisotropy is 0",
         "remove anisotropyDirection, or enable its lobe")]


def test_the_dielectric_range_includes_its_ends():
    """50-240 sRGB: 50 and 240 are fine, 49 and 241 are not (#32 is 50, #f0 is 240)."""
    assert _only({"baseColor": "#323232"}) == [] and _only({"baseColor": "#f0f0f0"}) == []
    assert [f[0] for f in _only({"baseColor": "#313131"})] == ["PBR201"]
    assert [f[0] for f in _only({"baseColor": "#f1f1f1"})] == ["PBR201"]


def test_an_unlit_materials_roughness_is_ignored_not_clamped():
    assert [f[0] for f in _only({"shadingModel": "unlit", "baseColor": [0.5] * 3, "roughness": 0.01})] == ["PBR210"]
