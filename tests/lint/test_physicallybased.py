"""The PhysicallyBased database's 110 measured materials (tests/data/physicallybased, written by
nobody on this project) as pbrtool materials: every one loads, in linear Rec.709 and in ACEScg,
and the base-color findings are exactly those Filament's rules give, computed here from the
database's linear values with the IEC 61966-2-1 curve written out."""

import json

import pytest

from pbrtool.lint.config import LintConfig
from pbrtool.lint.engine import lint_bytes
from tests.common import ROOT

DATABASE = json.loads((ROOT / "tests" / "data" / "physicallybased" / "PhysicallyBasedMaterial.json").read_text())


def encode(v: float) -> float:
    v = min(max(v, 0.0), 1.0)  # the renderer's clamp
    return 12.92 * v if v <= 0.0031308 else 1.055 * v ** (1 / 2.4) - 0.055


def expected_base_rules(linear, metallic) -> set[str]:
    encoded = [encode(v) for v in linear]
    srgb8 = [round(255 * v) for v in encoded]
    rules = set()
    if metallic > 0.5:
        if 255 * (0.2126 * encoded[0] + 0.7152 * encoded[1] + 0.0722 * encoded[2]) < 170:
            rules.add("PBR202")
    elif min(srgb8) < 50 or max(srgb8) > 240:
        rules.add("PBR201")
    if max(linear) > 1.001 or min(linear) < -0.001:  # the out-of-gamut rule forgives 1e-3 of rounding
        rules.add("PBR212")
    return rules


def as_pbrtool(entry: dict, space: str) -> dict:
    colors = {c["colorSpace"]: c["color"] for c in entry["color"]}
    material = {"name": entry["name"], "baseColor": {"linear" if space == "srgb-linear" else "acescg": colors[space]},
                "metallic": entry["metalness"], "roughness": entry["roughness"]}
    if "ior" in entry and entry["metalness"] == 0:
        material["ior"] = entry["ior"][0] if isinstance(entry["ior"], list) else entry["ior"]
    return material


CASES = [(entry["name"], space, as_pbrtool(entry, space)) for entry in DATABASE
         for space in ("srgb-linear", "acescg") if space in {c["colorSpace"] for c in entry["color"]}]


def test_the_whole_database_is_here():
    assert len(DATABASE) == 110 and len(CASES) == 110 + 32


@pytest.mark.parametrize("name, space, material", CASES, ids=[f"{n}-{s}" for n, s, _ in CASES])
def test_every_material_loads_and_its_base_color_findings_follow_filament(name, space, material):
    report = lint_bytes(f"{name}.json", json.dumps(material).encode(), LintConfig())
    rules = [f.rule for f in report.findings]
    assert not [r for r in rules if r < "PBR200"], report.findings  # no schema error: every one loads
    base = {f.rule for f in report.findings if f.pointer == "/baseColor"}
    if space == "srgb-linear":
        assert base == expected_base_rules(material["baseColor"]["linear"], material["metallic"])
    else:
        # the database's own Rec.709 column is the reference for the converted ACEScg value
        entry = next(e for e in DATABASE if e["name"] == name)
        linear = next(c["color"] for c in entry["color"] if c["colorSpace"] == "srgb-linear")
        near_edge = any(abs(255 * encode(v) - t) < 3 for v in linear for t in (49.5, 240.5)) or abs(
            max(linear) - 1) < 0.02
        if not near_edge:  # a 3-digit rounding in the table can move a value across a threshold
            assert base == expected_base_rules(linear, material["metallic"])


def test_gold_is_a_plausible_metal_out_of_gamut():
    gold = next(m for n, s, m in CASES if n == "Gold" and s == "acescg")
    report = lint_bytes("gold.json", json.dumps(gold).encode(), LintConfig())
    assert {f.rule for f in report.findings if f.pointer == "/baseColor"} == {"PBR212"}
