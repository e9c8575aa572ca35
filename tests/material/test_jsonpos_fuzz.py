"""Property tests: the position-keeping parser agrees with the standard library on any JSON, and
linting any bytes yields findings, never an exception."""

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pbrtool.lint.config import LintConfig
from pbrtool.lint.engine import lint_bytes
from pbrtool.material.jsonpos import JsonSyntaxError, parse_json

scalars = st.none() | st.booleans() | st.integers(-10**20, 10**20) | \
    st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=20)
documents = st.recursive(scalars, lambda children: st.lists(children, max_size=5) |
                         st.dictionaries(st.text(max_size=10), children, max_size=5), max_leaves=30)


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(documents, st.sampled_from([None, 2]), st.booleans())
def test_values_match_the_standard_library(value, indent, ascii_only):
    text = json.dumps(value, indent=indent, ensure_ascii=ascii_only)
    assert parse_json(text).value == json.loads(text)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=200))
def test_any_bytes_lint_without_an_exception(data):
    report = lint_bytes("fuzz.json", data, LintConfig())
    for finding in report.findings:
        assert finding.line >= 1 and finding.column >= 1 and finding.rule.startswith("PBR")


@settings(max_examples=200, deadline=None)
@given(documents)
def test_any_json_document_lints_without_an_exception(value):
    report = lint_bytes("doc.json", json.dumps(value).encode(), LintConfig())
    assert all(f.rule.startswith("PBR") for f in report.findings)


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=60))
def test_text_either_parses_like_json_or_raises_a_positioned_error(text):
    try:
        expected = json.loads(text)
    except (ValueError, RecursionError):
        expected = "error"
    try:
        got = parse_json(text).value
    except JsonSyntaxError as error:
        assert error.line >= 1 and error.column >= 1
        got = "error"
    if expected == "error":
        assert got == "error"  # never more lenient than the standard
    elif got != "error":
        assert got == expected or (got != got and expected != expected)  # NaN compares unequal


scene_values = st.recursive(scalars | st.sampled_from(["white", "sky", "studio", "m.json", "out", "../..", "/",
                                                       "a\u0000b", "."]),
                            lambda children: st.lists(children, max_size=4) |
                            st.dictionaries(st.sampled_from(["path", "rotation", "scale", "size", "ev100", "fov",
                                                             "direction", "lux", "kelvin", "roughness", "metallic",
                                                             "baseColor", "name", "x"]), children, max_size=4),
                            max_leaves=20)
scenes = st.dictionaries(st.sampled_from(["environment", "materials", "camera", "sun", "output", "quality",
                                          "accuracy", "half", "name", "description", "extra"]),
                         scene_values, max_size=7)


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(scenes)
def test_any_scene_document_loads_or_is_a_scene_error(tmp_path_factory, document):
    """Scene files as a hostile user writes them: each loads, or fails with SceneError (a message with
    its file and position), never another exception; lint reports it as findings."""
    from pbrtool.scene.loading import SceneError, load_scene

    folder = tmp_path_factory.mktemp("scene")
    (folder / "m.json").write_text('{"roughness": 0.5}')
    path = folder / "scene.json"
    path.write_text(json.dumps(document))
    try:
        loaded = load_scene(path)
    except SceneError as error:
        assert str(error).startswith(str(path))
    else:
        assert loaded.plan().steps
    report = lint_bytes(str(path), path.read_bytes(), LintConfig())
    assert all(f.rule.startswith("PBR") for f in report.findings)
