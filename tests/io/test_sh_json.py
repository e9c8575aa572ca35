"""SH coefficient files (`prefilter --sh`, scene bakes): the document's fields, the round trip at
its 9 decimals, and files that are not such a document refused by name."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pbrtool import __version__
from pbrtool.errors import InputError
from pbrtool.io.sh_json import read_sh_json, sh_document, write_sh_json
from tests.common import refused

# Ramamoorthi and Hanrahan 2001's order: band l, then m from -l to l
ORDER = [(0, 0), (1, -1), (1, 0), (1, 1), (2, -2), (2, -1), (2, 0), (2, 1), (2, 2)]


def coefficients(seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-2.0, 2.0, (9, 3))


def test_the_document_says_its_convention_order_and_source():
    values = coefficients()
    document = sh_document(values, "pbrtool prefilter sky.exr --sh sky_sh.json")
    assert document["pbrtool"] == {"version": __version__, "command": "pbrtool prefilter sky.exr --sh sky_sh.json"}
    assert [(b["index"], b["l"], b["m"]) for b in document["basis"]] == [(i, l, m) for i, (l, m) in enumerate(ORDER)]
    assert all(isinstance(b["Y"], str) and b["Y"] for b in document["basis"])
    assert "Ramamoorthi and Hanrahan 2001" in document["convention"] and "+Y up" in document["frame"]
    assert document["coefficients"] == [[round(float(v), 9) for v in row] for row in values]
    assert all(isinstance(v, float) for row in document["coefficients"] for v in row)


def test_a_written_file_reads_back_to_9_decimals(tmp_path):
    values = coefficients(1)
    write_sh_json(tmp_path / "sh.json", values, "test")
    text = (tmp_path / "sh.json").read_text()
    assert text.endswith("}\n") and text.startswith('{\n  "pbrtool"')  # indented, one line a field
    assert json.loads(text)["pbrtool"]["command"] == "test"
    read = read_sh_json(tmp_path / "sh.json")
    assert read.shape == (9, 3) and read.dtype == np.float64
    assert np.abs(read - values).max() <= 5e-10


@pytest.mark.parametrize(("text", "says"), [
    ("not json", "not an SH file written by pbrtool"),
    ('{"coefficients": 3}', "holds \\(\\) coefficients, not 9 x RGB"),
    ('{"other": []}', "not an SH file written by pbrtool"),
    ('[1, 2]', "not an SH file written by pbrtool"),
    (json.dumps({"coefficients": [[1, 2, 3]] * 8}), "holds \\(8, 3\\) coefficients"),
    (json.dumps({"coefficients": [["a", "b", "c"]] * 9}), "not an SH file written by pbrtool"),
    (json.dumps({"coefficients": [[1, 2, 3]] * 8 + [[1, 2, float("nan")]]}), "not finite numbers"),
    (json.dumps({"coefficients": [[1, 2, 3]] * 8 + [[float("inf"), 2, 3]]}), "not finite numbers"),
])
def test_a_file_that_is_not_nine_rgb_coefficients_is_refused(tmp_path, text, says):
    refused(read_sh_json, tmp_path / "sh.json", text, says, InputError)


def test_a_missing_or_undecodable_file_is_refused(tmp_path):
    with pytest.raises(InputError, match="not an SH file written by pbrtool"):
        read_sh_json(tmp_path / "missing.json")
    (tmp_path / "latin.json").write_bytes(b'{"coefficients": "\xe9"}')
    with pytest.raises(InputError, match="not an SH file written by pbrtool"):
        read_sh_json(tmp_path / "latin.json")
