"""Colors in any RGB space: conversions checked against matrices written out from the standards
and against the PhysicallyBased database's own two columns; out-of-gamut colors are findings."""

import json

import numpy as np
import pytest

from pbrtool.lint.config import LintConfig
from pbrtool.lint.engine import lint_bytes
from pbrtool.material.loading import MaterialError, load_material
from tests.common import ROOT

PHYSICALLY_BASED = ROOT / "tests" / "data" / "physicallybased" / "PhysicallyBasedMaterial.json"

# ACES S-2014-004 (ACEScg), AP1 -> XYZ, ACES white point (x, y) = (0.32168, 0.33767)
AP1_TO_XYZ = np.array([[0.6624541811, 0.1340042065, 0.1561876870],
                       [0.2722287168, 0.6740817658, 0.0536895174],
                       [-0.0055746495, 0.0040607335, 1.0103391003]])
# CIECAM02's chromatic adaptation matrix (Moroney et al. 2002)
CAT02 = np.array([[0.7328, 0.4296, -0.1624], [-0.7036, 1.6975, 0.0061], [0.0030, 0.0136, 0.9834]])


def xyz_white(x, y):
    return np.array([x / y, 1.0, (1 - x - y) / y])


def primaries_to_xyz(primaries, white):
    """RGB -> XYZ from chromaticities (SMPTE RP 177): columns scaled so that RGB (1, 1, 1) is the white."""
    columns = np.array([xyz_white(x, y) for x, y in primaries]).T
    return columns * np.linalg.solve(columns, xyz_white(*white))


REC709_TO_XYZ = primaries_to_xyz([(0.64, 0.33), (0.30, 0.60), (0.15, 0.06)], (0.3127, 0.3290))


def acescg_to_rec709(rgb):
    """Von Kries in CAT02's cone space from the ACES white to D65, then XYZ -> Rec.709."""
    source, target = CAT02 @ xyz_white(0.32168, 0.33767), CAT02 @ xyz_white(0.3127, 0.3290)
    adapt = np.linalg.inv(CAT02) @ np.diag(target / source) @ CAT02
    return np.linalg.solve(REC709_TO_XYZ, adapt @ AP1_TO_XYZ @ np.asarray(rgb, float))


def rec709(document) -> np.ndarray:
    return np.array(load_material(json.dumps({"baseColor": document})).material.baseColor.rec709())


@pytest.mark.parametrize("rgb", [[0.929, 0.788, 0.374], [0.18, 0.18, 0.18], [0.05, 0.6, 0.9], [1.0, 0.0, 0.0]])
def test_acescg_matches_the_standard_matrices(rgb):
    assert rec709({"acescg": rgb}) == pytest.approx(acescg_to_rec709(rgb), abs=2e-4)


def test_a_named_space_matches_its_primaries():
    # Rec.2020 (ITU-R BT.2020) and Rec.709 share D65: no adaptation, only the primaries change
    rec2020 = primaries_to_xyz([(0.708, 0.292), (0.170, 0.797), (0.131, 0.046)], (0.3127, 0.3290))
    rgb = [0.3, 0.6, 0.1]
    expected = np.linalg.solve(REC709_TO_XYZ, rec2020 @ rgb)
    assert rec709({"space": "ITU-R BT.2020", "rgb": rgb}) == pytest.approx(expected, abs=2e-4)


def test_an_encoded_space_is_decoded_first():
    # 'sRGB' with encoded values is the plain sRGB form: IEC 61966-2-1's curve, written out
    value = 0.5
    expected = ((value + 0.055) / 1.055) ** 2.4
    # (colour-science builds its sRGB space from the standard's rounded matrix: 1e-4 from Rec.709's)
    assert rec709({"space": "sRGB", "rgb": [value] * 3, "encoded": True}) == pytest.approx([expected] * 3, abs=1e-4)
    assert rec709({"space": "sRGB", "rgb": [value] * 3}) == pytest.approx([value] * 3, abs=1e-4)


def test_the_database_columns_agree_with_our_conversion():
    """PhysicallyBased lists 32 materials in both linear Rec.709 and ACEScg (rounded to 3 digits,
    converted by its own pipeline): ours from its ACEScg column lands on its Rec.709 column."""
    errors = []
    for entry in json.loads(PHYSICALLY_BASED.read_text()):
        columns = {c["colorSpace"]: c["color"] for c in entry["color"]}
        if "acescg" in columns:
            errors.append(np.abs(rec709({"acescg": columns["acescg"]}) - columns["srgb-linear"]).max())
    assert len(errors) == 32
    assert np.median(errors) < 3e-3 and max(errors) < 0.025


def test_gold_is_loaded_and_clamped_not_refused():
    material = load_material(json.dumps({"baseColor": {"linear": [1.059, 0.773, 0.307]}, "metallic": 1})).material
    assert material.baseColor.linear() == pytest.approx((1.0, 0.773, 0.307))
    assert material.baseColor.gamut_excess() == pytest.approx(0.059)
    inside = load_material(json.dumps({"baseColor": {"linear": [0.2, 0.5, 0.9]}})).material.baseColor
    assert inside.gamut_excess() == 0.0
    report = lint_bytes("gold.json", json.dumps({"baseColor": {"acescg": [0.929, 0.788, 0.374]}, "metallic": 1,
                                                 "roughness": 0.3}).encode(), LintConfig())
    (finding,) = report.findings
    assert (finding.rule, finding.severity, finding.pointer) == ("PBR212", "warning", "/baseColor")
    assert "[1.000, 0.773" in finding.message and "0.06" in finding.message and "clamped" in finding.message


@pytest.mark.parametrize("document, kind", [
    ({"linear": [-0.1, 0.5, 0.5]}, "out-of-range"),
    ({"acescg": [0.5, float("nan"), 0.5]}, "not-finite"),
    ({"space": "Display P4", "rgb": [0.5, 0.5, 0.5]}, "invalid-value"),
    ({"space": "ACEScg", "rgb": [0.5, 0.5]}, "wrong-length"),
    ({"acescg": [0.5, 0.5, 0.5], "extra": 1}, "unknown-property"),
    ({"srgb": [1.2, 0.5, 0.5]}, "out-of-range"),  # an encoded value above 1 is not a color
])
def test_impossible_colors_stay_schema_errors(document, kind):
    with pytest.raises(MaterialError) as raised:
        load_material(json.dumps({"baseColor": document}).replace("NaN", "NaN"))
    assert [issue.kind for issue in raised.value.issues] == [kind]


def test_an_unknown_space_names_the_close_one():
    with pytest.raises(MaterialError) as raised:
        load_material(json.dumps({"baseColor": {"space": "DisplayP3", "rgb": [0.5, 0.5, 0.5]}}))
    assert "'Display P3'" in raised.value.issues[0].fix


@pytest.mark.parametrize("document", [{"acescg": [0.2, 0.3, 0.4]}, {"space": "Display P3", "rgb": [0.2, 0.3, 0.4]},
                                      {"space": "sRGB", "rgb": [0.2, 0.3, 0.4], "encoded": True}])
def test_colors_are_written_back_as_given(document):
    material = load_material(json.dumps({"baseColor": document})).material
    assert material.model_dump(exclude_unset=True)["baseColor"] == document
