"""The DFG table's files in-process, each parsed here as its compiler or reader would take it:
the C header and the GLSL include (every value, the float32 the table holds), cmgen's `.inc`
(the half-float bits, four texels a line), the 8-bit picture (read by OpenImageIO), and the
OpenEXR table that scene bakes read back (written here by OpenImageIO directly)."""

from __future__ import annotations

import re

import numpy as np
import OpenImageIO as oiio
import pytest

from pbrtool.errors import InputError
from pbrtool.io.dfg_files import (
    read_dfg_exr,
    write_dfg_cmgen,
    write_dfg_exr,
    write_dfg_glsl,
    write_dfg_header,
    write_dfg_png,
)
from tests.common import write_raw_exr

ATTRIBUTES = {"pbrtool:table": "dfg", "pbrtool:layout": "rows: roughness"}
# a C floating constant with the f suffix: a fraction or an exponent (C11 section 6.4.4.2)
C_FLOAT = re.compile(r"-?(\d+\.\d*|\.\d+|\d+(?=e))(e[-+]?\d+)?f")


def table(size: int = 4, channels: int = 2, seed: int = 0) -> np.ndarray:
    """float64 values that are not float32 ones, with exact 0 and 1 among them."""
    image = np.random.default_rng(seed).uniform(0.0, 1.0, (size, size, channels))
    image[0, 0, 0], image[-1, -1, -1] = 0.0, 1.0
    return image


def float32_to_9_digits(printed: np.ndarray, image: np.ndarray) -> bool:
    """Whether each printed number is its texel's float32 value to 9 significant digits (within
    half a unit of the 9th digit), not the float64 value's: those differ by up to 2^-24 of it."""
    stored = image.astype(np.float32).astype(np.float64).ravel()
    return bool(np.all(np.abs(printed - stored) <= 5e-9 * np.abs(stored)))


def body_values(text: str, start: str, end: str) -> list[str]:
    return text.split(start, 1)[1].rsplit(end, 1)[0].replace("\n", " ").replace(",", " ").split()


@pytest.mark.parametrize("channels", [2, 3])
def test_the_c_header_holds_every_texel_as_a_float32_constant(tmp_path, channels):
    image = table(channels=channels)
    write_dfg_header(tmp_path / "dfg.h", image, ATTRIBUTES, half=False)
    text = (tmp_path / "dfg.h").read_text()
    lines = text.split("\n")
    assert lines[:5] == ["// pbrtool:table: dfg", "// pbrtool:layout: rows: roughness", "#pragma once",
                         "#define PBRTOOL_DFG_SIZE 4", f"#define PBRTOOL_DFG_CHANNELS {channels}"]
    assert lines[5] == f"const float PBRTOOL_DFG_LUT[{16 * channels}] = {{" and text.endswith("\n};\n")
    tokens = body_values(text, "= {", "};")
    assert all(C_FLOAT.fullmatch(token) for token in tokens)
    assert "0.0f" in tokens and "1.0f" in tokens
    printed = np.array([float(token[:-1]) for token in tokens])
    assert float32_to_9_digits(printed, image)
    assert np.array_equal(printed.astype(np.float32), image.astype(np.float32).ravel())  # 9 digits suffice
    assert all(len(line.split(",")) - 1 <= 8 for line in lines if line.startswith("    "))


def test_the_half_header_holds_the_ieee_half_bits(tmp_path):
    image = table(channels=2)
    write_dfg_header(tmp_path / "dfg.h", image, {}, half=True)
    text = (tmp_path / "dfg.h").read_text()
    assert text.startswith("#pragma once\n") and "const unsigned short PBRTOOL_DFG_LUT[32] = {" in text
    bits = [int(token, 16) for token in body_values(text, "= {", "};")]
    assert bits == image.astype(np.float32).astype(np.float16).view(np.uint16).ravel().tolist()


def test_the_glsl_include_is_a_float_array_constructor_of_the_float32_values(tmp_path):
    image = table(channels=2, seed=1)
    write_dfg_glsl(tmp_path / "dfg.glsl", image, ATTRIBUTES)
    text = (tmp_path / "dfg.glsl").read_text()
    lines = text.split("\n")
    assert lines[:5] == ["// pbrtool:table: dfg", "// pbrtool:layout: rows: roughness",
                         "const int PBRTOOL_DFG_SIZE = 4;", "const int PBRTOOL_DFG_CHANNELS = 2;",
                         "const float PBRTOOL_DFG_LUT[32] = float[32]("]
    assert text.endswith("\n);\n") and not lines[-3].endswith(",")  # GLSL allows no trailing comma
    printed = np.array([float(token) for token in body_values(text, "float[32](", ");")])
    assert float32_to_9_digits(printed, image)
    assert np.array_equal(printed.astype(np.float32), image.astype(np.float32).ravel())


@pytest.mark.parametrize("channels", [2, 3])
def test_cmgens_include_holds_half_bits_four_texels_a_line(tmp_path, channels):
    """The half floats of the float32 texels, as the OpenEXR table's half channels hold them: one
    texel is 1 + 2^-11 + 2^-40, which float32 rounds to the tie 1 + 2^-11 and half then to even,
    1.0 (rounded straight from float64 it would be 1 + 2^-10)."""
    image = table(size=4, channels=channels, seed=2)
    image[1, 2, 0] = 1.0 + 2.0**-11 + 2.0**-40
    write_dfg_cmgen(tmp_path / "dfg.inc", image, "pbrtool bake-dfg --format cmgen")
    lines = (tmp_path / "dfg.inc").read_text().split("\n")
    layout = "x, y, cloth" if channels == 3 else "x, y"
    assert lines[:3] == ["// generated with: pbrtool bake-dfg --format cmgen",
                         f"// DFG LUT stored as an RG16F texture, in GL order (4x4, {layout}; pbrtool: texel centers)",
                         ""]
    rows = [line for line in lines[3:] if line]
    assert len(rows) == 4 and all(re.fullmatch(r"    (0x[0-9a-f]{4}, )+", row) for row in rows)
    bits = [int(token, 16) for row in rows for token in row.replace(",", " ").split()]
    assert all(len(row.split(", ")) - 1 == 4 * channels for row in rows)
    assert bits == image.astype(np.float32).astype(np.float16).view(np.uint16).ravel().tolist()
    assert bits[(1 * 4 + 2) * channels] == 0x3C00  # 1.0


@pytest.mark.parametrize("channels", [2, 3])
def test_the_picture_is_the_values_times_255_clipped(tmp_path, channels):
    image = table(channels=channels, seed=3) * 1.4 - 0.2  # some below 0, some above 1
    write_dfg_png(tmp_path / "dfg.png", image)
    picture = oiio.ImageBuf(str(tmp_path / "dfg.png"))
    assert picture.spec().nchannels == 3 and picture.spec().format == oiio.UINT8
    pixels = picture.get_pixels(oiio.UINT8)
    expected = np.zeros((4, 4, 3))
    expected[..., :channels] = np.round(np.clip(image, 0.0, 1.0) * 255.0)
    assert np.array_equal(pixels, expected.astype(np.uint8))


def exr(path, image: np.ndarray, table_name: str | None = "dfg") -> None:
    write_raw_exr(path, image, attributes=None if table_name is None else {"pbrtool:table": table_name})


def test_a_table_reads_back_as_float64(tmp_path):
    image = table(channels=3, seed=4)
    exr(tmp_path / "dfg.exr", image)
    read = read_dfg_exr(tmp_path / "dfg.exr")
    assert read.dtype == np.float64 and np.array_equal(read, image.astype(np.float32).astype(np.float64))


@pytest.mark.parametrize(("image", "table_name"), [
    (table(), None), (table(), "lut"), (np.zeros((4, 8, 2)), "dfg"), (np.zeros((8, 4, 2)), "dfg")])
def test_an_exr_that_is_not_a_square_dfg_table_is_refused(tmp_path, image, table_name):
    exr(tmp_path / "x.exr", image, table_name)
    with pytest.raises(InputError, match="x.exr: not a DFG table written by pbrtool bake-dfg"):
        read_dfg_exr(tmp_path / "x.exr")


def test_a_missing_table_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="missing.exr"):
        read_dfg_exr(tmp_path / "missing.exr")


@pytest.mark.parametrize(("size", "channels", "half"), [(4, 2, False), (4, 3, False), (2, 3, False), (4, 2, True)])
def test_the_exr_table_has_r_g_and_b_for_cloth_in_float32_unless_half(tmp_path, size, channels, half):
    """Also the smallest table bake-dfg makes, 2 x 2, narrower than its three channels."""
    image = table(size=size, channels=channels, seed=5)
    if half:
        write_dfg_exr(tmp_path / "dfg.exr", image, ATTRIBUTES, half=True)
    else:
        write_dfg_exr(tmp_path / "dfg.exr", image, ATTRIBUTES)
    source = oiio.ImageInput.open(str(tmp_path / "dfg.exr"))
    spec = source.spec()
    assert list(spec.channelnames) == ["R", "G", "B"][:channels]
    assert spec.format == (oiio.HALF if half else oiio.FLOAT)
    assert spec.get_string_attribute("pbrtool:table") == "dfg"
    pixels = source.read_image(oiio.FLOAT)
    source.close()
    stored = image.astype(np.float32)
    assert np.array_equal(pixels, stored.astype(np.float16).astype(np.float32) if half else stored)
