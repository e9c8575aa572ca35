"""JSON parsing that remembers where every value is (line and column by JSON pointer).

Python's `json` module gives values but not positions; lint messages need `file:line:col` for
any JSON pointer. This parser reuses the standard library's string scanner and number pattern
(so escapes and number syntax are exactly the standard's) and only adds the structure walk.
It accepts `NaN`, `Infinity` and `-Infinity` (as Python's json does) so that the schema can
reject them with a pointer, and limits nesting depth instead of overflowing the stack.
"""

from __future__ import annotations

import json.decoder
import json.scanner
from dataclasses import dataclass, field
from typing import Any

__all__ = ["JsonSyntaxError", "ParsedJson", "parse_json", "pointer_escape", "MAX_DEPTH"]

MAX_DEPTH = 64
_WHITESPACE = " \t\n\r"
_CONSTANTS = {
    "true": True,
    "false": False,
    "null": None,
    "NaN": float("nan"),
    "Infinity": float("inf"),
    "-Infinity": float("-inf"),
}


class JsonSyntaxError(ValueError):
    """A document that is not JSON, with the 1-based line and column of the problem."""

    def __init__(self, message: str, line: int, column: int):
        super().__init__(message)
        self.message = message
        self.line = line
        self.column = column


@dataclass
class ParsedJson:
    """A parsed document: its value, and positions of values and object keys by JSON pointer."""

    value: Any
    value_positions: dict[str, tuple[int, int]] = field(default_factory=dict)
    key_positions: dict[str, tuple[int, int]] = field(default_factory=dict)

    def position(self, pointer: str, *, key: bool = False) -> tuple[int, int]:
        """Line and column of `pointer` (its key with `key=True`), else of its nearest parent."""
        table = self.key_positions if key else self.value_positions
        while True:
            if pointer in table:
                return table[pointer]
            if pointer in self.value_positions:
                return self.value_positions[pointer]
            if not pointer:
                return (1, 1)
            pointer = pointer.rsplit("/", 1)[0]


def pointer_escape(token: str) -> str:
    """Escape one reference token for a JSON pointer (RFC 6901)."""
    return token.replace("~", "~0").replace("/", "~1")


class _Parser:
    def __init__(self, text: str):
        self.text = text
        self.line_starts = [0]
        for i, ch in enumerate(text):
            if ch == "\n":
                self.line_starts.append(i + 1)
        self.result = ParsedJson(None)

    def where(self, index: int) -> tuple[int, int]:
        lo, hi = 0, len(self.line_starts)
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if self.line_starts[mid] <= index:
                lo = mid
            else:
                hi = mid
        return lo + 1, index - self.line_starts[lo] + 1

    def fail(self, message: str, index: int) -> JsonSyntaxError:
        line, column = self.where(min(index, len(self.text)))
        return JsonSyntaxError(message, line, column)

    def skip(self, i: int) -> int:
        text = self.text
        while i < len(text) and text[i] in _WHITESPACE:
            i += 1
        return i

    def parse(self) -> ParsedJson:
        i = self.skip(0)
        if i == len(self.text):
            raise self.fail("the file is empty; a material is a JSON object such as {}", i)
        value, i = self.value(i, "", 0)
        i = self.skip(i)
        if i != len(self.text):
            raise self.fail("unexpected text after the end of the JSON document", i)
        self.result.value = value
        return self.result

    def value(self, i: int, pointer: str, depth: int) -> tuple[Any, int]:
        text = self.text
        if i >= len(text):
            raise self.fail("unexpected end of file: the document is truncated", i)
        self.result.value_positions[pointer] = self.where(i)
        ch = text[i]
        if ch == "{" or ch == "[":
            if depth >= MAX_DEPTH:
                raise self.fail(f"nesting deeper than {MAX_DEPTH} levels", i)
            if ch == "{":
                return self.object(i + 1, pointer, depth + 1)
            return self.array(i + 1, pointer, depth + 1)
        if ch == '"':
            return self.string(i)
        match = json.scanner.NUMBER_RE.match(text, i)
        if match and match.group():
            integer, fraction, exponent = match.groups()
            if fraction or exponent:
                return float(integer + (fraction or "") + (exponent or "")), match.end()
            if len(integer) > 300:  # beyond any float; Python refuses to convert 4300+ digits at all
                raise self.fail(f"a number of {len(integer)} digits; no material value needs more than a few", i)
            return int(integer), match.end()
        for word, constant in _CONSTANTS.items():
            if text.startswith(word, i):
                return constant, i + len(word)
        raise self.fail(f"expected a value, found {text[i]!r}", i)

    def string(self, i: int) -> tuple[str, int]:
        try:
            return json.decoder.scanstring(self.text, i + 1, True)
        except json.JSONDecodeError as error:
            raise self.fail(error.msg.lower(), error.pos) from None

    def object(self, i: int, pointer: str, depth: int) -> tuple[dict, int]:
        members: dict[str, Any] = {}
        i = self.skip(i)
        if i < len(self.text) and self.text[i] == "}":
            return members, i + 1
        while True:
            i = self.skip(i)
            if i >= len(self.text):
                raise self.fail("unexpected end of file inside an object: the document is truncated", i)
            if self.text[i] != '"':
                hint = " (trailing commas are not allowed in JSON)" if self.text[i] == "}" else ""
                raise self.fail(f"expected a quoted key{hint}", i)
            key_at = i
            key, i = self.string(i)
            child = f"{pointer}/{pointer_escape(key)}"
            if key in members:
                raise self.fail(f"duplicate key {key!r}", key_at)
            self.result.key_positions[child] = self.where(key_at)
            i = self.skip(i)
            if i >= len(self.text) or self.text[i] != ":":
                raise self.fail("expected ':' after the key", i)
            members[key], i = self.value(self.skip(i + 1), child, depth)
            i = self.skip(i)
            if i < len(self.text) and self.text[i] == ",":
                i += 1
                continue
            if i < len(self.text) and self.text[i] == "}":
                return members, i + 1
            if i >= len(self.text):
                raise self.fail("unexpected end of file inside an object: the document is truncated", i)
            raise self.fail("expected ',' or '}' in the object", i)

    def array(self, i: int, pointer: str, depth: int) -> tuple[list, int]:
        items: list[Any] = []
        i = self.skip(i)
        if i < len(self.text) and self.text[i] == "]":
            return items, i + 1
        while True:
            i = self.skip(i)
            if i < len(self.text) and self.text[i] == "]":
                raise self.fail("expected a value (trailing commas are not allowed in JSON)", i)
            item, i = self.value(i, f"{pointer}/{len(items)}", depth)
            items.append(item)
            i = self.skip(i)
            if i < len(self.text) and self.text[i] == ",":
                i += 1
                continue
            if i < len(self.text) and self.text[i] == "]":
                return items, i + 1
            if i >= len(self.text):
                raise self.fail("unexpected end of file inside an array: the document is truncated", i)
            raise self.fail("expected ',' or ']' in the array", i)


def parse_json(data: bytes | str) -> ParsedJson:
    """Parse a JSON document (bytes are UTF-8, a leading BOM allowed), keeping positions."""
    if isinstance(data, bytes):
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError as error:
            line = data[: error.start].count(b"\n") + 1
            column = error.start - (data.rfind(b"\n", 0, error.start) + 1) + 1
            raise JsonSyntaxError(
                f"the file is not UTF-8 text (byte 0x{data[error.start]:02x}); save it as UTF-8",
                line,
                column,
            ) from None
    else:
        text = data
    return _Parser(text).parse()
