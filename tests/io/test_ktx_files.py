"""pbrtool's KTX 1.1 and KTX 2.0 files against files put together field by field from the
specifications by tests/io/ktx_reference.py (which imports nothing from pbrtool):

- the writers' output equals those files byte for byte, in every format, with odd face sizes
  (row padding), key/value pairs of every length modulo 4, and none;
- the readers (which `preview --ibl` and Filament IBL folders go through) give back every header
  field, key/value pair and texel of those files;
- a damaged file (cut anywhere, or with a field no reader can follow) is refused with an
  InputError that says what is wrong, never another exception.
"""

from __future__ import annotations

import re
import struct

import numpy as np
import pytest

from pbrtool.errors import InputError
from pbrtool.io.ktx import (
    decode_r11g11b10f,
    encode_r11g11b10f,
    format_limit,
    read_ktx1,
    read_ktx2,
    text_value,
    write_ktx1,
    write_ktx2,
)
from tests.common import refused
from tests.io import ktx_reference as ref

# OpenGL enums (glcorearb.h), written here from the header
GL_RGB, GL_RGBA = 0x1907, 0x1908
GL_FLOAT, GL_HALF_FLOAT = 0x1406, 0x140B
GL_R11F_G11F_B10F, GL_RGB16F, GL_RGBA16F, GL_RGB32F, GL_RGBA8 = 0x8C3A, 0x881B, 0x881A, 0x8815, 0x8058
# pbrtool's name: glType, glTypeSize, glFormat (= glBaseInternalFormat), glInternalFormat (KTX 1.1 section 2).
# R11F_G11F_B10F departs from KTX 1.1 (glType UNSIGNED_INT_10F_11F_11F_REV 0x8C3B, glTypeSize 4): glType is
# the sized format with glTypeSize 1, as cmgen writes it, the only form Filament's Ktx1Reader uploads
# (tests/engine shows the other abort the engine)
KTX1 = {"r11f_g11f_b10f": (GL_R11F_G11F_B10F, 1, GL_RGB, GL_R11F_G11F_B10F),
        "rgb16f": (GL_HALF_FLOAT, 2, GL_RGB, GL_RGB16F),
        "rgba16f": (GL_HALF_FLOAT, 2, GL_RGBA, GL_RGBA16F),
        "rgb32f": (GL_FLOAT, 4, GL_RGB, GL_RGB32F)}
# VkFormat (vulkan_core.h): VK_FORMAT_R16G16B16A16_SFLOAT, VK_FORMAT_R32G32B32A32_SFLOAT; typeSize
KTX2 = {"rgba16f": (97, 2), "rgba32f": (109, 4)}
# pairs whose byte sizes (key, NUL, value) are 5, 2, 3, 8, 6 and 16: every remainder modulo 4;
# a value may hold NULs of its own
PAIRS = [("abc", b"d"), ("k", b""), ("ab", b""), ("key", b"valu"), ("bin", b"x\0"),
         ("sh", b"0.5 0.25 0.1\0")]


def ktx1_words(name: str, size: int, levels: int, **changes) -> dict:
    gl_type, type_size, gl_format, internal = KTX1[name]
    words = {"endianness": 0x04030201, "glType": gl_type, "glTypeSize": type_size, "glFormat": gl_format,
             "glInternalFormat": internal, "glBaseInternalFormat": gl_format, "pixelWidth": size,
             "pixelHeight": size, "pixelDepth": 0, "numberOfArrayElements": 0, "numberOfFaces": 6,
             "numberOfMipmapLevels": levels}
    return {**words, **changes}


def ktx2_words(name: str, size: int, levels: int, **changes) -> dict:
    vk_format, type_size = KTX2[name]
    words = {"vkFormat": vk_format, "typeSize": type_size, "pixelWidth": size, "pixelHeight": size, "pixelDepth": 0,
             "layerCount": 0, "faceCount": 6, "levelCount": levels, "supercompressionScheme": 0}
    return {**words, **changes}


def sizes(size: int) -> list[int]:
    return [max(size >> k, 1) for k in range(size.bit_length())]


def random_texels(name: str, size: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """Six faces of random finite codes in a format: (their bytes [6, S, S, bytes a texel], their
    values [6, S, S, channels] as the reference decodes them)."""
    if name == "r11f_g11f_b10f":
        shape = (6, size, size)
        words = (rng.integers(0, 31 << 6, shape) | (rng.integers(0, 31 << 6, shape) << 11)
                 | (rng.integers(0, 31 << 5, shape) << 22)).astype("<u4")
        return words.view(np.uint8).reshape(6, size, size, 4), ref.decode_r11g11b10(words)
    channels = 4 if name.startswith("rgba") else 3
    if name.endswith("16f"):
        bits = (rng.integers(0, 0x7C00, (6, size, size, channels)) | (rng.integers(0, 2, (6, size, size, channels))
                                                                         << 15)).astype("<u2")
        return bits.view(np.uint8).reshape(6, size, size, 2 * channels), ref.decode_half(bits)
    values = (rng.standard_normal((6, size, size, channels)) * 100.0).astype("<f4")
    return values.view(np.uint8).reshape(6, size, size, 4 * channels), values.astype(np.float64)


def ktx1_faces(texels: np.ndarray) -> list[bytes]:
    return [ref.padded_rows(texels[f]) for f in range(6)]


def ktx2_level(texels: np.ndarray) -> bytes:
    return texels.tobytes()  # faces in order, no row padding (KTX 2.0 section 3.16)


def positive_rgb(rng, size: int, high: float = 50.0) -> np.ndarray:
    return rng.uniform(0.0, high, (6, size, size, 3))


# --- the writers, byte for byte ---------------------------------------------------------------

@pytest.mark.parametrize("name", list(KTX1))
@pytest.mark.parametrize("pairs", [PAIRS, []], ids=["key-values", "none"])
def test_ktx1_writer_gives_the_specifications_bytes(tmp_path, name, pairs):
    """Texels chosen among the format's own values (r11f: decoded from random codes; half floats:
    float16-exact), so that the file's bytes are defined: faces 5, 2, 1 (odd rows padded to 4
    bytes), the level's imageSize one face, key/values padded after each pair. The levels are
    given with a fourth channel, which the RGB formats drop and RGBA16F replaces by 1."""
    rng = np.random.default_rng(len(pairs))
    levels, files = [], []
    for size in sizes(5):
        if name == "r11f_g11f_b10f":
            raw, values = random_texels(name, size, rng)
        else:
            values = positive_rgb(rng, size).astype(np.float16 if name.endswith("16f") else np.float32)
            rgba = np.concatenate([values, np.ones(values.shape[:3] + (1,), values.dtype)], axis=-1)
            stored = rgba if name.startswith("rgba") else values
            raw = stored.astype("<f2" if name.endswith("16f") else "<f4").view(np.uint8).reshape(6, size, size, -1)
        alpha = np.full(values.shape[:3] + (1,), 0.25)
        levels.append(np.concatenate([values.astype(np.float32), alpha.astype(np.float32)], axis=-1))
        files.append(ktx1_faces(raw))
    write_ktx1(tmp_path / "c.ktx", levels, name, dict(pairs))
    assert (tmp_path / "c.ktx").read_bytes() == ref.ktx1_file(ktx1_words(name, 5, 3), pairs, files)


def test_ktx1_writer_defaults_to_r11f_g11f_b10f(tmp_path):
    """Filament's IBL format (cmgen's default, and pbrtool's)."""
    write_ktx1(tmp_path / "c.ktx", [np.ones((6, 1, 1, 3), np.float32)])
    assert ref.read_ktx1(tmp_path / "c.ktx").header["glInternalFormat"] == GL_R11F_G11F_B10F


@pytest.mark.parametrize("name", list(KTX2))
@pytest.mark.parametrize("pairs", [PAIRS, []], ids=["key-values", "none"])
def test_ktx2_writer_gives_the_specifications_bytes(tmp_path, name, pairs):
    """Header, index (kvdByteOffset 0 where there is no key/value data), level index, the data
    format descriptor, key/values sorted by key (section 3.13), levels from the smallest up at
    the least padding that aligns them to lcm(texel block, 4); alpha 1 whatever the input's."""
    rng = np.random.default_rng(len(pairs) + 1)
    dtype = np.float16 if name.endswith("16f") else np.float32
    levels, data = [], []
    for size in sizes(5):
        values = positive_rgb(rng, size).astype(dtype)
        rgba = np.concatenate([values, np.ones(values.shape[:3] + (1,), dtype)], axis=-1)
        data.append(ktx2_level(rgba.astype("<f2" if dtype == np.float16 else "<f4")))
        levels.append(np.concatenate([values, np.full(values.shape[:3] + (1,), 0.25, dtype)], axis=-1)
                      .astype(np.float32))
    write_ktx2(tmp_path / "c.ktx2", levels, name, dict(pairs))
    bits = 8 * KTX2[name][1]
    expected = ref.ktx2_file(ktx2_words(name, 5, 3), sorted(pairs), data, ref.basic_dfd(bits))
    assert (tmp_path / "c.ktx2").read_bytes() == expected


def test_ktx2_writer_defaults_to_rgba16f(tmp_path):
    write_ktx2(tmp_path / "c.ktx2", [np.ones((6, 1, 1, 3), np.float32)])
    assert ref.read_ktx2(tmp_path / "c.ktx2").header["vkFormat"] == KTX2["rgba16f"][0]


# --- small floats ------------------------------------------------------------------------------

@pytest.mark.parametrize(("channel", "mantissa"), [(0, 6), (1, 6), (2, 5)])
def test_every_finite_small_float_code_decodes_as_the_reference_does(channel, mantissa):
    """All 31 * 2^m finite codes of each channel (denormals, every exponent), the others zero."""
    codes = np.arange(31 << mantissa, dtype=np.uint32) << (0, 11, 22)[channel]
    got = decode_r11g11b10f(codes)
    assert got.dtype == np.float32
    assert np.array_equal(got, ref.decode_r11g11b10(codes).astype(np.float32))


def test_nan_and_negative_values_encode_as_zero_and_infinity_as_the_largest_code():
    """OpenGL 4.6 section 2.3.4.3-2.3.4.4: unsigned formats have no NaN to give (pbrtool writes
    0) and clamp to their largest finite value."""
    for values, codes in (([np.nan, np.inf, -np.inf], (0, (30 << 6) | 63, 0)),
                          ([-np.inf, np.nan, np.inf], (0, 0, (30 << 5) | 31)),
                          ([-0.0, -1e-30, 1e30], (0, 0, (30 << 5) | 31))):
        words = encode_r11g11b10f(np.array(values))
        assert words.dtype == np.uint32
        word = int(words)
        assert (word & 0x7FF, (word >> 11) & 0x7FF, word >> 22) == codes


def test_each_formats_largest_value():
    """What a bake is checked against before writing: R11F and G11F reach (2 - 2^-6) 2^15, B10F
    (2 - 2^-5) 2^15, which binds first; half floats (2 - 2^-10) 2^15; float32 (2 - 2^-23) 2^127."""
    assert format_limit("r11f_g11f_b10f") == (2.0 - 2.0**-5) * 2.0**15 == 64512.0
    for name in ("rgb16f", "rgba16f"):
        assert format_limit(name) == (2.0 - 2.0**-10) * 2.0**15 == 65504.0
    for name in ("rgb32f", "rgba32f"):
        assert format_limit(name) == (2.0 - 2.0**-23) * 2.0**127


def test_text_values_are_utf8_with_a_nul():
    """KTX 1.1 section 2.16 and KTX 2.0 section 3.13: values that are text are NUL-terminated UTF-8."""
    assert text_value("pbrtool 1.0") == b"pbrtool 1.0\0"
    assert text_value("caf\u00e9") == b"caf\xc3\xa9\0"


# --- the readers -----------------------------------------------------------------------------

@pytest.mark.parametrize("name", list(KTX1))
@pytest.mark.parametrize("size", [5, 4])
def test_ktx1_reader_gives_every_field_pair_and_texel(tmp_path, name, size):
    rng = np.random.default_rng(size)
    made = [random_texels(name, s, rng) for s in sizes(size)]
    words = ktx1_words(name, size, len(made))
    (tmp_path / "c.ktx").write_bytes(ref.ktx1_file(words, PAIRS, [ktx1_faces(raw) for raw, _ in made]))
    cube = read_ktx1(tmp_path / "c.ktx")
    assert cube.header == {**words, "bytesOfKeyValueData": len(ref.key_value_data(PAIRS))}
    assert cube.key_values == dict(PAIRS)
    assert len(cube.levels) == len(made)
    for level, (_, values) in zip(cube.levels, made, strict=True):
        assert level.dtype == np.float32 and np.array_equal(level, values.astype(np.float32))


def test_ktx1_reader_takes_the_internal_format_whatever_gltype_says(tmp_path):
    """Files that give the sized format GL_R11F_G11F_B10F as glType too (not the packed type that
    KTX 1.1 section 2.2 asks for) read by their glInternalFormat."""
    raw, values = random_texels("r11f_g11f_b10f", 2, np.random.default_rng(3))
    words = ktx1_words("r11f_g11f_b10f", 2, 1, glType=GL_R11F_G11F_B10F)
    (tmp_path / "c.ktx").write_bytes(ref.ktx1_file(words, [], [ktx1_faces(raw)]))
    assert np.array_equal(read_ktx1(tmp_path / "c.ktx").levels[0], values.astype(np.float32))


def test_ktx_readers_take_a_level_count_of_0_as_one_level(tmp_path):
    """KTX 1.1 section 2.13 and KTX 2.0 section 3.7: 0 levels means one, the rest to be made."""
    raw, values = random_texels("rgb32f", 4, np.random.default_rng(4))
    (tmp_path / "c.ktx").write_bytes(ref.ktx1_file(ktx1_words("rgb32f", 4, 0), [], [ktx1_faces(raw)]))
    cube = read_ktx1(tmp_path / "c.ktx")
    assert len(cube.levels) == 1 and np.array_equal(cube.levels[0], values.astype(np.float32))
    raw, values = random_texels("rgba16f", 4, np.random.default_rng(5))
    (tmp_path / "c.ktx2").write_bytes(ref.ktx2_file(ktx2_words("rgba16f", 4, 0), [], [ktx2_level(raw)],
                                                    ref.basic_dfd(16)))
    cube = read_ktx2(tmp_path / "c.ktx2")
    assert len(cube.levels) == 1 and np.array_equal(cube.levels[0], values.astype(np.float32))


def test_ktx_readers_take_a_cube_of_one_texel_a_face(tmp_path):
    """The last level of every chain, and a whole file where a map is that small."""
    raw, values = random_texels("rgb16f", 1, np.random.default_rng(6))
    (tmp_path / "c.ktx").write_bytes(ref.ktx1_file(ktx1_words("rgb16f", 1, 1), [], [ktx1_faces(raw)]))
    assert np.array_equal(read_ktx1(tmp_path / "c.ktx").levels[0], values.astype(np.float32))
    raw, values = random_texels("rgba32f", 1, np.random.default_rng(7))
    (tmp_path / "c.ktx2").write_bytes(ref.ktx2_file(ktx2_words("rgba32f", 1, 1), [], [ktx2_level(raw)],
                                                    ref.basic_dfd(32)))
    assert np.array_equal(read_ktx2(tmp_path / "c.ktx2").levels[0], values.astype(np.float32))


def test_key_values_that_are_not_utf8_or_overrun_still_read(tmp_path):
    """A key that is not UTF-8 reads with U+FFFD for its bad bytes; a pair whose size runs past the
    data (2^32 - 8: negative if read as signed) takes the rest of it and ends the list, and the
    texels still read."""
    made = [random_texels("rgb32f", s, np.random.default_rng(s)) for s in sizes(2)]
    words = ktx1_words("rgb32f", 2, 2)
    data = bytearray(ref.ktx1_file(words, [("\u00ff", b"v\0"), ("b", b"w\0")], [ktx1_faces(r) for r, _ in made]))
    data[68:70] = b"\xff\xfe"  # the first key: two bytes that no UTF-8 sequence starts with
    (tmp_path / "c.ktx").write_bytes(bytes(data))
    cube = read_ktx1(tmp_path / "c.ktx")
    assert cube.key_values == {"\ufffd\ufffd": b"v\0", "b": b"w\0"}
    struct.pack_into("<I", data, 64, 2**32 - 8)  # the first pair's size
    (tmp_path / "c.ktx").write_bytes(bytes(data))
    cube = read_ktx1(tmp_path / "c.ktx")
    assert len(cube.key_values) == 1 and len(cube.levels) == 2
    assert np.array_equal(cube.levels[1], made[1][1].astype(np.float32))


@pytest.mark.parametrize("name", list(KTX2))
@pytest.mark.parametrize("size", [5, 4])
def test_ktx2_reader_gives_every_field_pair_and_texel(tmp_path, name, size):
    rng = np.random.default_rng(size + 10)
    made = [random_texels(name, s, rng) for s in sizes(size)]
    words, dfd = ktx2_words(name, size, len(made)), ref.basic_dfd(8 * KTX2[name][1])
    (tmp_path / "c.ktx2").write_bytes(ref.ktx2_file(words, PAIRS, [ktx2_level(raw) for raw, _ in made], dfd))
    cube = read_ktx2(tmp_path / "c.ktx2")
    kvd_offset = 80 + 24 * len(made) + len(dfd)
    assert cube.header == {**words, "dfdByteOffset": 80 + 24 * len(made), "dfdByteLength": len(dfd),
                           "kvdByteOffset": kvd_offset, "kvdByteLength": len(ref.key_value_data(PAIRS)),
                           "sgdByteOffset": 0, "sgdByteLength": 0}
    assert cube.key_values == dict(PAIRS)
    assert len(cube.levels) == len(made)
    for level, (_, values) in zip(cube.levels, made, strict=True):
        assert level.dtype == np.float32 and np.array_equal(level, values.astype(np.float32))


# --- damaged files ---------------------------------------------------------------------------

def ktx1_bytes(**changes) -> bytes:
    """A good rgb16f file of faces 4, 2, 1 with key/values, and its header words changed."""
    made = [random_texels("rgb16f", s, np.random.default_rng(s)) for s in sizes(4)]
    return ref.ktx1_file(ktx1_words("rgb16f", 4, 3, **changes), PAIRS, [ktx1_faces(raw) for raw, _ in made])


def ktx2_bytes(levels: list[bytes] | None = None, **changes) -> bytes:
    made = [random_texels("rgba16f", s, np.random.default_rng(s)) for s in sizes(4)]
    levels = levels if levels is not None else [ktx2_level(raw) for raw, _ in made]
    return ref.ktx2_file(ktx2_words("rgba16f", 4, 3, **changes), PAIRS, levels, ref.basic_dfd(16))


@pytest.mark.parametrize(("data", "says"), [
    (b"\xabKTX 12\xbb\r\n\x1a\n" + ktx1_bytes()[12:], "not a KTX 1 file"),
    (ktx1_bytes()[:63], "not a KTX 1 file"),
    (ktx1_bytes(endianness=0x01020304), "big-endian"),
    (ktx1_bytes(numberOfFaces=1), "1 faces"),
    (ktx1_bytes(glInternalFormat=GL_RGBA8), "glInternalFormat 0x8058"),
    (ktx1_bytes(pixelHeight=2), re.escape("not a single cube map of square faces (pixelWidth, pixelHeight, "
                                          "pixelDepth, numberOfArrayElements 4, 2, 0, 0)")),
    (ktx1_bytes(pixelDepth=4), "not a single cube map"),
    (ktx1_bytes(numberOfArrayElements=2), "not a single cube map"),
    (ktx1_bytes(pixelWidth=0, pixelHeight=0), "not a single cube map"),
    (ktx1_bytes(numberOfMipmapLevels=4), "4 mip levels, more than the 3 a 4-texel face has"),
    (ktx1_bytes(numberOfMipmapLevels=2**32 - 1), "4294967295 mip levels"),
    (ktx1_bytes(pixelWidth=2, pixelHeight=2, numberOfMipmapLevels=2),
     "imageSize is 96 bytes, not the 24 of one 2x2 face"),
], ids=["identifier", "short", "big-endian", "one-face", "format", "not-square", "3d", "array", "empty",
        "levels", "levels-2^32-1", "image-size"])
def test_ktx1_reader_refuses_what_it_cannot_read(tmp_path, data, says):
    refused(read_ktx1, tmp_path / "c.ktx", data, says, InputError)


@pytest.mark.parametrize("size", [1 << 12, 2**32 - 16], ids=["past-the-end", "2^32-16"])
def test_ktx1_reader_refuses_key_value_data_past_the_file(tmp_path, size):
    """bytesOfKeyValueData past the file's end, also where it would be negative as a signed word."""
    data = bytearray(ktx1_bytes())
    struct.pack_into("<I", data, 60, size)  # bytesOfKeyValueData
    (tmp_path / "c.ktx").write_bytes(bytes(data))
    with pytest.raises(InputError, match="truncated KTX file"):
        read_ktx1(tmp_path / "c.ktx")


@pytest.mark.parametrize(("data", "says"), [
    (b"\xabKTX 21\xbb\r\n\x1a\n" + ktx2_bytes()[12:], "not a KTX 2 file"),
    (ktx2_bytes()[:79], "not a KTX 2 file"),
    (ktx2_bytes(vkFormat=37), "vkFormat 37"),
    (ktx2_bytes(faceCount=1), "1 faces"),
    (ktx2_bytes(supercompressionScheme=1), "supercompressionScheme 1"),
    (ktx2_bytes(pixelHeight=2), re.escape("not a single cube map of square faces (pixelWidth, pixelHeight, "
                                          "pixelDepth, layerCount 4, 2, 0, 0)")),
    (ktx2_bytes(pixelDepth=4), "not a single cube map"),
    (ktx2_bytes(layerCount=2), "not a single cube map"),
    (ktx2_bytes(levelCount=4), "4 mip levels, more than the 3 a 4-texel face has"),
    (ktx2_bytes(levelCount=2**32 - 1), "4294967295 mip levels"),
    (ktx2_bytes(pixelWidth=2, pixelHeight=2, levelCount=2), "level 0 holds 768 bytes, not the 192 of six 2x2 RGBA"),
], ids=["identifier", "short", "format", "one-face", "supercompressed", "not-square", "3d", "array", "levels",
        "levels-2^32-1", "level-length"])
def test_ktx2_reader_refuses_what_it_cannot_read(tmp_path, data, says):
    refused(read_ktx2, tmp_path / "c.ktx2", data, says, InputError)


def test_ktx2_reader_refuses_a_level_or_key_values_past_the_file(tmp_path):
    """Level 0's byteOffset (uint64) and the kvdByteOffset (uint32) past the file's end, also where
    they would be negative as signed words."""
    for field_offset, value in ((80, 1 << 20), (80, 2**64 - 16), (56, 1 << 20), (56, 2**32 - 16)):
        data = bytearray(ktx2_bytes())
        struct.pack_into("<Q" if field_offset == 80 else "<I", data, field_offset, value)
        (tmp_path / "c.ktx2").write_bytes(bytes(data))
        with pytest.raises(InputError, match="truncated KTX 2 file"):
            read_ktx2(tmp_path / "c.ktx2")


@pytest.mark.parametrize(("reader", "pairs"), [(read_ktx1, PAIRS), (read_ktx1, []), (read_ktx2, PAIRS),
                                              (read_ktx2, [])])
def test_a_file_cut_anywhere_is_an_input_error(tmp_path, reader, pairs):
    """Every prefix of a good file: refused with an InputError (no struct, index or shape error),
    "not a KTX" file before its header is whole (64 bytes in KTX 1; with its index, 80 in KTX 2),
    "truncated" after; where the key/value data is whole, the message names the level cut."""
    if reader is read_ktx1:
        made = [random_texels("rgb16f", s, np.random.default_rng(s)) for s in sizes(4)]
        data = ref.ktx1_file(ktx1_words("rgb16f", 4, 3), pairs, [ktx1_faces(raw) for raw, _ in made])
        header, metadata = 64, 64 + len(ref.key_value_data(pairs))
    else:
        made = [random_texels("rgba16f", s, np.random.default_rng(s)) for s in sizes(4)]
        dfd = ref.basic_dfd(16)
        data = ref.ktx2_file(ktx2_words("rgba16f", 4, 3), pairs, [ktx2_level(raw) for raw, _ in made], dfd)
        header, metadata = 80, 80 + 24 * 3 + (len(dfd) + len(ref.key_value_data(pairs)) if pairs else 0)
    path = tmp_path / "c.ktx"
    assert len(reader(_written(path, data)).levels) == 3
    for cut in range(len(data)):
        with pytest.raises(InputError, match="not a KTX" if cut < header else "truncated"):
            reader(_written(path, data[:cut]))
    with pytest.raises(InputError, match="level 0 of 3 ends past the file"):
        reader(_written(path, data[:metadata]))


def _written(path, data: bytes):
    path.write_bytes(data)
    return path
