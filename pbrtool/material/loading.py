"""Loading material files: JSON with positions, then the schema, with errors users can act on.

Every problem becomes a `SchemaIssue` with a kind (a stable class of error), the JSON pointer of
the value, its line and column, a message and a fix. Nothing here raises anything else for any
input bytes.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass

from pydantic import ValidationError

from pbrtool.errors import InputError
from pbrtool.material.jsonpos import JsonSyntaxError, ParsedJson, parse_json, pointer_escape
from pbrtool.material.schema import COLOR_TAGS, PROPERTY_NAMES, Material

__all__ = ["SchemaIssue", "MaterialError", "LoadedMaterial", "load_material", "ISSUE_KINDS"]

# kind -> what it means (the lint layer gives each a rule id)
ISSUE_KINDS = {
    "invalid-json": "the file is not a JSON object (syntax, encoding, truncation, nesting)",
    "unknown-property": "a key that the material model does not have",
    "wrong-type": "a value of the wrong JSON type",
    "out-of-range": "a number outside its mathematical domain",
    "not-finite": "NaN or an infinite number (1e400 overflows to infinity)",
    "wrong-length": "an array with the wrong number of components",
    "invalid-value": "a string that is not one of the allowed forms",
}


@dataclass(frozen=True)
class SchemaIssue:
    kind: str
    pointer: str
    line: int
    column: int
    message: str
    fix: str


class MaterialError(InputError):
    """A material file that could not be loaded; `issues` says every reason."""

    def __init__(self, issues: list[SchemaIssue]):
        super().__init__("; ".join(f"{i.pointer or '/'}: {i.message}" for i in issues))
        self.issues = issues


@dataclass(frozen=True)
class LoadedMaterial:
    material: Material
    document: ParsedJson


def _pointer(loc: tuple) -> str:
    return "".join(f"/{pointer_escape(str(part))}" for part in loc if part not in COLOR_TAGS)


def _suggest(key: str, known: list[str]) -> str:
    lowered = {name.lower(): name for name in known}
    if key.lower() in lowered:
        return lowered[key.lower()]
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    close = close or difflib.get_close_matches(key.lower(), list(lowered), n=1, cutoff=0.6)
    return lowered.get(close[0], close[0]) if close else ""


def _describe(error: dict, pointer: str, known: list[str]) -> tuple[str, str, str]:
    """(kind, message, fix) for one pydantic error."""
    kind_of = error["type"]
    value = error.get("input")
    ctx = error.get("ctx", {})
    name = pointer.lstrip("/") or "the document"
    if kind_of == "extra_forbidden":
        key = pointer.rsplit("/", 1)[-1]
        guess = _suggest(key, known)
        fix = f"did you mean {guess!r}?" if guess else f"remove it; known properties: {', '.join(known)}"
        return "unknown-property", f"unknown property {key!r}", fix
    if kind_of == "finite_number":
        return "not-finite", f"{name} is {value!r}, not a finite number", "write a finite number"
    if kind_of in ("greater_than_equal", "less_than_equal", "greater_than", "less_than"):
        bounds = {"greater_than_equal": ">=", "less_than_equal": "<=", "greater_than": ">", "less_than": "<"}
        limit = next(iter(ctx.values())) if ctx else "?"
        return "out-of-range", f"{name} is {value!r}; it must be {bounds[kind_of]} {limit}", "use a value in range"
    if kind_of in ("too_short", "too_long"):
        expected = ctx.get("min_length") if kind_of == "too_short" else ctx.get("max_length")
        actual = ctx.get("actual_length", len(value) if isinstance(value, list) else "?")
        return "wrong-length", f"{name} has {actual} components; it needs {expected}", "write [r, g, b] / [x, y, z]"
    if kind_of == "string_pattern_mismatch" and pointer.endswith("Texture"):
        return "invalid-value", f"{name} is {value!r}: a path cannot hold control characters", "remove them"
    if kind_of == "string_pattern_mismatch":
        return (
            "invalid-value",
            f"{name} is {value!r}, not a '#rrggbb' hex color",
            'write six hex digits, e.g. "#ffd891"',
        )
    if kind_of == "literal_error":
        return (
            "invalid-value",
            f"{name} is {value!r}; it must be one of {ctx.get('expected')}",
            "use one of the listed values",
        )
    if kind_of == "color_type":
        return ("wrong-type", f"{name} is {value!r}, not a color",
                'write "#rrggbb", [r, g, b], {"linear"|"acescg": [r, g, b]} or {"space": NAME, "rgb": [r, g, b]}')
    if kind_of == "value_error":
        text = str(ctx.get("error", error["msg"]))
        message, _, fix = text.partition("; ")
        return "invalid-value", f"{name}: {message}", fix or "see the material format in the README"
    if kind_of in ("float_type", "float_parsing"):
        return "wrong-type", f"{name} is {value!r}, not a number", "write a JSON number (no quotes, not true/false)"
    if kind_of in ("string_type",):
        return "wrong-type", f"{name} is {value!r}, not a string", "write a quoted string"
    if kind_of in ("list_type",):
        return "wrong-type", f"{name} is {value!r}, not an array", "write an array such as [1, 0, 0]"
    if kind_of in ("model_type", "model_attributes_type", "dict_type"):
        return "wrong-type", f"{name} is {value!r}, not an object", "write a JSON object"
    if kind_of == "string_too_short":
        return "invalid-value", f"{name} is empty", "write a non-empty string or remove the property"
    return "invalid-value", f"{name}: {error['msg']}", "see the material format in the README"


def load_material(data: bytes | str) -> LoadedMaterial:
    """Parse and validate one material file's contents; raise MaterialError on any problem."""
    try:
        document = parse_json(data)
    except JsonSyntaxError as error:
        raise MaterialError(
            [SchemaIssue("invalid-json", "", error.line, error.column, error.message, "fix the JSON syntax")]
        ) from None
    if not isinstance(document.value, dict):
        kind = {list: "array", str: "string", int: "number", float: "number", bool: "boolean"}.get(
            type(document.value), "null"
        )
        raise MaterialError(
            [
                SchemaIssue(
                    "invalid-json",
                    "",
                    1,
                    1,
                    f"the document is a JSON {kind}, not an object",
                    'a material is one JSON object: {"baseColor": ..., "roughness": ...}',
                )
            ]
        )
    try:
        material = Material.model_validate(document.value)
    except ValidationError as error:
        issues = []
        known = list(PROPERTY_NAMES)
        for item in error.errors():
            pointer = _pointer(item["loc"])
            kind, message, fix = _describe(item, pointer, known)
            line, column = document.position(pointer, key=kind == "unknown-property")
            issues.append(SchemaIssue(kind, pointer, line, column, message, fix))
        raise MaterialError(issues) from None
    return LoadedMaterial(material, document)
