import json

import pytest

from pbrtool.material.jsonpos import MAX_DEPTH, JsonSyntaxError, parse_json

VALID_DOCUMENTS = [
    '{"a": 1, "b": [1, 2.5, -3e-2, true, false, null], "c": {"d": "x\\u00e9\\n"}}',
    "[]",
    '  {"nested": [[[]], {}]}  ',
    '"just a string"',
    '{"unicode": "\u00fc\u00df\u2603", "escaped \\"key\\"": 0}',
]


@pytest.mark.parametrize("text", VALID_DOCUMENTS)
def test_values_match_the_standard_library(text):
    """The standard library's json is the reference for what a document means."""
    assert parse_json(text).value == json.loads(text)


def test_positions_are_line_and_column_of_each_value_and_key():
    text = '{\n  "baseColor": [0.1,\n     0.2, 0.3],\n  "roughness": 1\n}'
    parsed = parse_json(text)
    assert parsed.value_positions["/baseColor"] == (2, 16)
    assert parsed.value_positions["/baseColor/1"] == (3, 6)
    assert parsed.value_positions["/roughness"] == (4, 16)
    assert parsed.key_positions["/roughness"] == (4, 3)
    # a pointer with no entry falls back to its nearest parent
    assert parsed.position("/baseColor/7") == (2, 16)


def test_pointer_tokens_are_escaped():
    parsed = parse_json('{"a/b": {"c~d": 1}}')
    assert "/a~1b/c~0d" in parsed.value_positions


@pytest.mark.parametrize(
    "text, fragment, where",
    [
        ("", "empty", (1, 1)),
        ("   \n ", "empty", (2, 2)),
        ('{"a": 1', "truncated", (1, 8)),
        ('{"a": [1, 2', "truncated", (1, 12)),
        ('{"a": 1,}', "trailing commas", (1, 9)),
        ("[1, 2,]", "trailing commas", (1, 7)),
        ('{"a": 1} x', "after the end", (1, 10)),
        ("{a: 1}", "quoted key", (1, 2)),
        ('{"a" 1}', "':'", (1, 6)),
        ('{"a": tru}', "expected a value", (1, 7)),
        ('{"a": "unterminated}', "unterminated", (1, 7)),
        ('{"a": 1, "a": 2}', "duplicate key", (1, 10)),
    ],
)
def test_syntax_errors_say_what_and_where(text, fragment, where):
    with pytest.raises(JsonSyntaxError) as caught:
        parse_json(text)
    assert fragment in caught.value.message
    assert (caught.value.line, caught.value.column) == where


def test_deep_nesting_is_an_error_not_a_crash():
    with pytest.raises(JsonSyntaxError, match="nesting deeper"):
        parse_json("[" * 10_000 + "]" * 10_000)
    # exactly the limit is fine
    assert parse_json("[" * MAX_DEPTH + "]" * MAX_DEPTH).value is not None


def test_not_utf8_names_the_byte_and_its_place():
    with pytest.raises(JsonSyntaxError) as caught:
        parse_json(b'{"name":\n "caf\xe9"}')
    assert "0xe9" in caught.value.message
    assert (caught.value.line, caught.value.column) == (2, 6)


def test_utf8_byte_order_mark_is_accepted():
    assert parse_json(b'\xef\xbb\xbf{"a": 1}').value == {"a": 1}


def test_non_finite_numbers_parse_so_the_schema_can_point_at_them():
    value = parse_json('{"a": NaN, "b": Infinity, "c": -Infinity, "d": 1e400}').value
    assert value["a"] != value["a"]
    assert value["b"] == value["d"] == float("inf")
    assert value["c"] == float("-inf")
