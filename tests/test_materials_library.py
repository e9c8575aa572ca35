"""The shipped library: every material lints clean under the strict profile."""

from pathlib import Path

import pytest

from pbrtool.lint.config import LintConfig
from pbrtool.lint.engine import lint_bytes
from pbrtool.material.loading import load_material

LIBRARY = sorted((Path(__file__).parents[1] / "materials").glob("*.json"))
METALS = {"silver", "aluminum", "titanium", "iron", "platinum", "gold", "brass", "copper"}
DIELECTRICS = {"water", "plastic", "glass", "skin", "hair", "teeth", "gem"}


def test_library_has_the_design_table():
    names = {p.stem for p in LIBRARY}
    assert METALS | DIELECTRICS <= names


@pytest.mark.parametrize("path", LIBRARY, ids=lambda p: p.stem)
def test_lints_clean_and_says_its_source(path):
    report = lint_bytes(str(path), path.read_bytes(), LintConfig(profile="strict"))
    assert report.findings == []
    assert load_material(path.read_bytes()).material.description
