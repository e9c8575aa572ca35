"""KTX 1.1 and KTX 2.0 output, read back by the independent reader of tests/io/ktx_reference.py:
every header field against the specifications, every texel against what was written, the KTX2
data format descriptor field by field, and the texel-center convention on an analytic map."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from pbrtool.io.ktx import decode_r11g11b10f, encode_r11g11b10f, read_ktx1, read_ktx2, write_ktx1, write_ktx2
from tests.common import PBRTOOL
from tests.io import ktx_reference as ref

CELL_AVERAGE = 5e-3  # a 16-texel face's mean over a cell vs the value at its center, for `analytic`
PREFILTER_GOAL = 1e-2  # the prefilter's accuracy goal at default quality (README)
R11_STEP = 2.0**-7  # half of R11F's mantissa step (6 bits): the largest relative rounding error
B10_STEP = 2.0**-6  # the same for B10F (5 bits)


def cube_levels(size: int, count: int, seed: int = 0, high: float = 100.0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rng.uniform(0.0, high, (6, max(size >> k, 1), max(size >> k, 1), 3)).astype(np.float32)
            for k in range(count)]


@pytest.mark.parametrize(("value", "bits"), [
    (1.0, 15 << 6), (0.5, 14 << 6), (2.0, 16 << 6), (1.5, (15 << 6) | 32), (65024.0, (30 << 6) | 63),
    (2.0**-14, 1 << 6), (2.0**-20, 1), (0.0, 0), (-3.0, 0),
    (1.0 + 2.0**-7, 15 << 6),  # halfway between 1 and 1 + 2^-6: to the even mantissa, 0
    (1.0 + 3 * 2.0**-7, (15 << 6) | 2),  # halfway between m = 1 and m = 2: to 2
])
def test_r11f_bits_of_known_values(value, bits):
    """OpenGL 4.6 section 2.3.4.3: unsigned 11-bit floats, 5-bit exponent (bias 15), 6-bit mantissa."""
    word = int(encode_r11g11b10f(np.array([value, value, 0.0]))) & 0x3FFFFF
    assert word & 0x7FF == bits and word >> 11 == bits


def test_b10f_bits_and_round_trip():
    word = int(encode_r11g11b10f(np.array([0.0, 0.0, 1.0])))
    assert word >> 22 == 15 << 5
    values = np.random.default_rng(1).uniform(1e-4, 6e4, (1000, 3))
    decoded = ref.decode_r11g11b10(encode_r11g11b10f(values))
    relative = np.abs(decoded - values) / values
    assert relative[:, :2].max() <= R11_STEP * (1 + 1e-9) and relative[:, 2].max() <= B10_STEP * (1 + 1e-9)
    assert np.array_equal(decode_r11g11b10f(encode_r11g11b10f(values)), decoded.astype(np.float32))


@pytest.mark.parametrize(("channel", "bits"), [(0, 6), (1, 6), (2, 5)])
def test_small_floats_are_the_nearest_code_ties_to_even(channel, bits):
    """Against every finite code of the format, decoded by the reference reader: each value gets
    the code nearest to it, the even one at a tie, and values past the largest code that code
    (denormals, every binade, ties, the largest code and beyond; OpenGL 4.6 section 2.3.4)."""
    codes = np.arange(31 << bits)  # exponent fields 0-30: 31 is infinity and NaN
    shift = (0, 11, 22)[channel]
    table = ref.decode_r11g11b10(codes << shift)[:, channel]
    rng = np.random.default_rng(channel)
    middles = 0.5 * (table[1:] + table[:-1])  # the ties
    values = np.concatenate([rng.uniform(0.0, 1.0, 4000) * 2.0 ** rng.integers(-25, 17, 4000), middles,
                             np.nextafter(middles, 0.0), np.nextafter(middles, np.inf), table,
                             [table[-1] * 1.01, 1e30, 0.0]])
    rgb = np.zeros((len(values), 3))
    rgb[:, channel] = values
    got = (encode_r11g11b10f(rgb).astype(np.int64) >> shift) & ((1 << (bits + 5)) - 1)
    distance = np.abs(table[None, :] - np.minimum(values, table[-1])[:, None])
    nearest = distance.min(axis=1, keepdims=True)
    candidates = distance == nearest
    assert candidates[np.arange(len(values)), got].all()  # got is one of the nearest codes
    tie = candidates.sum(axis=1) > 1
    assert tie.sum() >= len(middles) and (got[tie] % 2 == 0).all()


def test_ktx1_r11f_header_and_every_texel(tmp_path):
    levels = cube_levels(16, 5)
    write_ktx1(tmp_path / "c.ktx", levels, "r11f_g11f_b10f", {"sh": b"1 2 3\n\0", "other": b"x\0"})
    ktx = ref.read_ktx1(tmp_path / "c.ktx")
    h = ktx.header
    # glFormat and glBaseInternalFormat RGB (KTX 1.1 section 2); glType the sized 0x8C3A with glTypeSize 1,
    # as cmgen writes it and Filament's reader needs it, where KTX 1.1 asks 0x8C3B (the packed type) and 4
    assert (h["endianness"], h["glType"], h["glTypeSize"], h["glFormat"], h["glInternalFormat"],
            h["glBaseInternalFormat"]) == (0x04030201, 0x8C3A, 1, 0x1907, 0x8C3A, 0x1907)
    assert (h["pixelWidth"], h["pixelHeight"], h["pixelDepth"], h["numberOfArrayElements"], h["numberOfFaces"],
            h["numberOfMipmapLevels"]) == (16, 16, 0, 0, 6, 5)
    assert ktx.key_values == {"sh": b"1 2 3\n\0", "other": b"x\0"}
    assert ktx.image_sizes == [(16 >> k) ** 2 * 4 for k in range(5)]  # one face's bytes
    for written, read in zip(levels, ktx.levels):
        relative = np.abs(read - written) / np.maximum(written, 1e-3)
        assert relative[..., :2].max() <= R11_STEP * 1.001 and relative[..., 2].max() <= B10_STEP * 1.001


@pytest.mark.parametrize(("pixel_format", "internal", "gl_type", "gl_format", "type_size"), [
    ("rgb16f", 0x881B, 0x140B, 0x1907, 2), ("rgba16f", 0x881A, 0x140B, 0x1908, 2),
    ("rgb32f", 0x8815, 0x1406, 0x1907, 4)])
def test_ktx1_float_formats_pad_rows_to_four_bytes(tmp_path, pixel_format, internal, gl_type, gl_format, type_size):
    levels = cube_levels(4, 3, high=2.0)  # faces 4, 2, 1: a 1-texel RGB16F row is 6 bytes, padded to 8
    write_ktx1(tmp_path / "c.ktx", levels, pixel_format)
    ktx = ref.read_ktx1(tmp_path / "c.ktx")
    h = ktx.header
    assert (h["glInternalFormat"], h["glType"], h["glFormat"], h["glBaseInternalFormat"], h["glTypeSize"]) == \
        (internal, gl_type, gl_format, gl_format, type_size)
    texel = {"rgb16f": 6, "rgba16f": 8, "rgb32f": 12}[pixel_format]
    assert ktx.image_sizes == [s * ((s * texel + 3) // 4 * 4) for s in (4, 2, 1)]
    tolerance = 2.0**-11 if type_size == 2 else 1e-7
    for written, read in zip(levels, ktx.levels):
        assert np.allclose(read[..., :3], written, rtol=tolerance, atol=0)
        if read.shape[-1] == 4:
            assert np.all(read[..., 3] == 1.0)
    assert np.allclose(read_ktx1(tmp_path / "c.ktx").levels[2][..., :3], levels[2], rtol=tolerance)


@pytest.mark.parametrize(("pixel_format", "vk_format", "bits"), [("rgba16f", 97, 16), ("rgba32f", 109, 32)])
def test_ktx2_header_index_and_data_format_descriptor(tmp_path, pixel_format, vk_format, bits):
    levels = cube_levels(8, 4, high=3.0)
    write_ktx2(tmp_path / "c.ktx2", levels, pixel_format, {"pbrtool:x": b"1\0", "KTXwriter": b"pbrtool\0"})
    ktx = ref.read_ktx2(tmp_path / "c.ktx2")
    assert ktx.header == {"vkFormat": vk_format, "typeSize": bits // 8, "pixelWidth": 8, "pixelHeight": 8,
                          "pixelDepth": 0, "layerCount": 0, "faceCount": 6, "levelCount": 4,
                          "supercompressionScheme": 0}
    assert ktx.index["dfdByteOffset"] == 80 + 24 * 4 and ktx.index["sgdByteLength"] == 0
    assert list(ktx.key_values) == ["KTXwriter", "pbrtool:x"]  # sorted by key (KTX 2.0 section 3.13)
    # Data Format Descriptor (KTX 2.0 section 3.12; Khronos Data Format 1.3 section 5)
    dfd = ktx.dfd
    assert dfd[0] == 4 + 24 + 4 * 16 == ktx.index["dfdByteLength"]  # dfdTotalSize
    assert dfd[1] == 0  # vendorId KHRONOS, descriptorType BASICFORMAT
    assert dfd[2] & 0xFFFF == 2 and dfd[2] >> 16 == 24 + 4 * 16  # versionNumber 1.3, descriptorBlockSize
    assert (dfd[3] & 0xFF, (dfd[3] >> 8) & 0xFF, (dfd[3] >> 16) & 0xFF, dfd[3] >> 24) == (1, 1, 1, 0)
    # colorModel RGBSDA, primaries BT709, transfer LINEAR, flags ALPHA_STRAIGHT
    assert dfd[4] == 0  # texelBlockDimension 0..3 = 0 (a 1x1x1x1 block)
    assert dfd[5] == 4 * bits // 8 and dfd[6] == 0  # bytesPlane0, bytesPlane1..7
    for k, channel in enumerate((0, 1, 2, 15)):  # R, G, B, A
        word0, position, lower, upper = dfd[7 + 4 * k : 11 + 4 * k]
        assert word0 & 0xFFFF == k * bits  # bitOffset
        assert (word0 >> 16) & 0xFF == bits - 1  # bitLength - 1
        assert word0 >> 24 == channel | 0x80 | 0x40  # channelType with FLOAT and SIGNED qualifiers
        assert position == 0 and lower == 0xBF800000 and upper == 0x3F800000  # -1.0f, 1.0f
    # levels from the smallest to the largest, aligned to lcm(texel size, 4)
    offsets = [offset for offset, _, _ in ktx.level_index]
    assert offsets == sorted(offsets, reverse=True)
    assert all(offset % np.lcm(4 * bits // 8, 4) == 0 for offset in offsets)
    for (_, length, uncompressed), level in zip(ktx.level_index, levels):
        assert length == uncompressed == level.size // 3 * 4 * bits // 8
    tolerance = 2.0**-11 if bits == 16 else 1e-7
    for written, read in zip(levels, ktx.levels):
        assert np.allclose(read[..., :3], written, rtol=tolerance) and np.all(read[..., 3] == 1.0)
    assert np.allclose(read_ktx2(tmp_path / "c.ktx2").levels[3][..., :3], levels[3], rtol=tolerance)


def analytic(d: np.ndarray) -> np.ndarray:
    """A smooth radiance with a different gradient in every channel."""
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    return np.stack([1.5 + x + 0.3 * y * z, 1.5 + y - 0.2 * x * z, 1.5 + z + 0.25 * (x * x - y * y)], -1)


@pytest.fixture(scope="module")
def analytic_map(tmp_path_factory) -> Path:
    """A 2048 x 1024 lat-long map of `analytic`, texel directions as DESIGN.md gives them."""
    folder = tmp_path_factory.mktemp("analytic")
    width, height = 2048, 1024
    lat = np.pi / 2 - np.pi * np.arange(height) / (height - 1)
    lon = np.pi - 2 * np.pi * np.arange(width) / (width - 1)
    lon, lat = np.meshgrid(lon, lat)
    d = np.stack([np.sin(lon) * np.cos(lat), np.sin(lat), np.cos(lon) * np.cos(lat)], -1)
    import OpenImageIO as oiio  # noqa: PLC0415 - the test writes its own input

    spec = oiio.ImageSpec(width, height, 3, oiio.FLOAT)
    spec.attribute("textureformat", "LatLong Environment")
    out = oiio.ImageOutput.create(str(folder / "analytic.exr"))
    assert out.open(str(folder / "analytic.exr"), spec) and out.write_image(analytic(d).astype(np.float32))
    out.close()
    return folder / "analytic.exr"


@pytest.mark.slow
@pytest.mark.parametrize("output_format", ["ktx", "ktx2"])
def test_each_texel_holds_the_radiance_through_its_center(tmp_path, analytic_map, output_format):
    """Level 0 at 16 x 16: every texel is the map at its center direction (texel-center
    convention), to within the cell average's curvature (0.3 %); OpenEXR's edge convention puts
    samples up to half a texel away (more than 2 % here) and fails."""
    out = tmp_path / ("o" if output_format == "ktx" else "o.ktx2")
    args = [PBRTOOL, "prefilter", str(analytic_map), "--format", output_format, "--size", "16", "--levels", "1",
            "-o", str(out), "-q", "--pixel-format", "rgb32f" if output_format == "ktx" else "rgba32f"]
    assert subprocess.run(args, capture_output=True).returncode == 0
    level = (ref.read_ktx1(out / "o_ibl.ktx") if output_format == "ktx" else ref.read_ktx2(out)).levels[0][..., :3]
    expected = analytic(ref.texel_center_directions(16))
    relative = np.abs(level - expected) / expected
    assert relative.max() < CELL_AVERAGE
    c = np.arange(16) / 15 * 2 - 1  # where OpenEXR's convention puts the samples
    s, t = np.meshgrid(c, c)
    edge = analytic(np.stack([ref.gl_direction(f, s, t) for f in range(6)]))
    assert (np.abs(level - edge) / edge).max() > 4 * CELL_AVERAGE


def ggx_prefiltered(directions: np.ndarray, alpha: float, size: int = 96) -> np.ndarray:
    """P(d) = int L(l) D(h) <d.l> dl / int D(h) <d.l> dl with n = v = d (DESIGN.md), by brute
    force over a cube of texel-center directions, D written from Walter et al. 2007."""
    dirs = ref.texel_center_directions(size).reshape(-1, 3)
    c = 2.0 * (np.arange(size) + 0.5) / size - 1.0
    u, v = np.meshgrid(c, c)
    omega = np.tile(((2.0 / size) ** 2 / (1 + u * u + v * v) ** 1.5).ravel(), 6)
    radiance = analytic(dirs)
    out = []
    for d in directions:
        h = d + dirs
        h /= np.linalg.norm(h, axis=1, keepdims=True)
        noh = h @ d
        ggx = alpha**2 / (np.pi * (noh**2 * (alpha**2 - 1) + 1) ** 2)
        w = ggx * np.maximum(dirs @ d, 0) * omega
        out.append(w @ radiance / w.sum())
    return np.array(out)


@pytest.mark.slow
def test_prefiltered_levels_at_texel_centers_match_brute_force(tmp_path, analytic_map):
    out = tmp_path / "o.ktx2"
    args = [PBRTOOL, "prefilter", str(analytic_map), "--format", "ktx2", "--pixel-format", "rgba32f", "--size", "16",
            "--levels", "3", "-o", str(out), "-q"]
    assert subprocess.run(args, capture_output=True).returncode == 0
    ktx = ref.read_ktx2(out)
    for k, roughness in ((1, 1 - np.sqrt(0.5)), (2, 1.0)):  # r_k = 1 - sqrt(1 - k/(L-1))
        size = 16 >> k
        d = ref.texel_center_directions(size).reshape(-1, 3)[:: max(1, size)]
        expected = ggx_prefiltered(d, roughness**2)
        got = ktx.levels[k][..., :3].reshape(-1, 3)[:: max(1, size)]
        assert np.abs(got - expected).max() / expected.max() < PREFILTER_GOAL, k
        c = np.arange(size) / (size - 1) * 2 - 1  # OpenEXR's edge-sampled directions are elsewhere
        s, t = np.meshgrid(c, c)
        edge = ggx_prefiltered(np.stack([ref.gl_direction(f, s, t) for f in range(6)]).reshape(-1, 3)[:: size],
                               roughness**2)
        assert np.abs(got - edge).max() / expected.max() > 2 * PREFILTER_GOAL, k


@pytest.mark.slow
def test_preview_reads_a_ktx2_cube_and_a_ktx_folder(tmp_path, analytic_map):
    """`preview --ibl` takes pbrtool's KTX outputs: the sphere matches the one lit by the OpenEXR file."""
    def run(*args):
        result = subprocess.run([PBRTOOL, *map(str, args)], cwd=tmp_path, capture_output=True, text=True)
        assert result.returncode == 0, result.stderr
    run("prefilter", analytic_map, "--size", "32", "-o", "a.exr", "-q")
    run("prefilter", analytic_map, "--size", "32", "--format", "ktx2", "-o", "a.ktx2", "-q")
    run("prefilter", analytic_map, "--size", "32", "--format", "ktx", "-o", "folder", "-q")
    material = Path(__file__).resolve().parents[2] / "materials" / "plastic.json"
    import OpenImageIO as oiio  # noqa: PLC0415 - reading the renders back

    pictures = []
    for ibl in ("a.exr", "a.ktx2", "folder"):
        run("preview", material, "--ibl", ibl, "--size", "32", "-o", f"{ibl}.exr", "--no-png", "-q")
        pictures.append(oiio.ImageBuf(str(tmp_path / f"{ibl}.exr")).get_pixels(oiio.FLOAT))
    for picture in pictures[1:]:
        assert np.abs(picture - pictures[0]).max() / pictures[0].max() < 0.03
