"""The environment reader's checks at their edges, on files written here by OpenImageIO directly:
grey and two-channel maps, the memory limit to the byte, the textureformat tag against the
shape, the smallest maps, ringing exactly at its bound, the notes a reader prints;
and of the writer, the half-float limit, the mip chain against OpenEXR's rounding, the disk room
asked for against the file layout's worst case, and a refusing OpenImageIO writer."""

from __future__ import annotations

import warnings

import numpy as np
import OpenImageIO as oiio
import pytest

from pbrtool.io.environments import EnvironmentFileError, full_chain, read_environment, read_environment_levels
from pbrtool.io.environments import write_environment_levels as write_levels
from pbrtool.io.images import ImageWriteError
from tests.common import latlong_solid_angles, write_raw_exr
from tests.gltf_files import png_bytes


def image_file(path, pixels: np.ndarray, textureformat: str | None = None):
    """The map as a float32 OpenEXR (tests.common.write_raw_exr), tagged if asked."""
    return write_raw_exr(path, pixels, attributes=None if textureformat is None else {"textureformat": textureformat})


def map_of(width: int, height: int, channels: int = 3, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0.05, 4.0, (height, width, channels)).astype(np.float32)


def test_a_grey_map_reads_as_three_equal_channels(tmp_path):
    grey = map_of(8, 4, channels=1)
    env = read_environment(image_file(tmp_path / "grey.exr", grey))
    assert env.image.shape == (4, 8, 3) and env.image.dtype == np.float32
    assert all(np.array_equal(env.image[..., c], grey[..., 0]) for c in range(3))


def test_a_two_channel_file_is_refused_by_name(tmp_path):
    path = image_file(tmp_path / "two.exr", map_of(8, 4, channels=2))
    with pytest.raises(EnvironmentFileError, match="two.exr: 2 channels; an environment is RGB, RGBA or grey"):
        read_environment(path)


def test_the_memory_limit_holds_to_the_byte(tmp_path):
    """A map needs width x height x 3 float32s: 16 x 8 x 12 = 1536 bytes."""
    path = image_file(tmp_path / "m.exr", map_of(16, 8))
    assert read_environment(path, memory_limit=1536).image.shape == (8, 16, 3)
    with pytest.raises(EnvironmentFileError, match="m.exr: 16x8 needs 0.0 GiB as float RGB, more than the 0.0 GiB"):
        read_environment(path, memory_limit=1535)
    grey = image_file(tmp_path / "g.exr", map_of(16, 8, channels=1))  # grey is read as RGB too
    with pytest.raises(EnvironmentFileError, match="needs"):
        read_environment(grey, memory_limit=1535)


@pytest.mark.parametrize(("width", "height", "tag", "says"), [
    (16, 8, "CubeFace Environment", "c.exr: a cube map is W wide and 6 W high, not 16x8"),
    (4, 24, "LatLong Environment", "c.exr: 4x24 is not a 2:1 lat-long map"),
    (16, 8, "Plain Texture", "c.exr: textureformat 'Plain Texture' is not an environment map"),
    (1, 6, None, "c.exr: 1x6 is too small for an environment map"),
    (1, 6, "CubeFace Environment", "c.exr: 1x6 is too small"),
])
def test_the_tag_and_the_shape_must_agree_and_not_be_too_small(tmp_path, width, height, tag, says):
    path = image_file(tmp_path / "c.exr", map_of(width, height), tag)
    with pytest.raises(EnvironmentFileError, match=says):
        read_environment(path)


@pytest.mark.parametrize(("width", "height", "tag", "layout"), [
    (4, 24, None, "cube"), (4, 24, "CubeFace Environment", "cube"), (16, 8, None, "latlong"),
    (16, 8, "LatLong Environment", "latlong"), (2, 1, None, "latlong"), (2, 12, None, "cube")])
def test_the_layout_comes_from_the_tag_or_the_shape_down_to_the_smallest_maps(tmp_path, width, height, tag, layout):
    pixels = map_of(width, height)
    env = read_environment(image_file(tmp_path / "e.exr", pixels, tag))
    assert env.layout == layout and np.array_equal(env.image, pixels)


def ringing_map(share: float) -> np.ndarray:
    """A 4 x 8 map of ones with one negative red texel (row 1, column 2) whose red energy is
    `share` of the map's positive red energy, by the solid angles written out in tests.common."""
    omega = latlong_solid_angles(8, 4)
    pixels = np.ones((4, 8, 3), np.float32)
    positive = omega.sum() - omega[1, 2]
    pixels[1, 2, 0] = -share * positive / omega[1, 2]
    return pixels


@pytest.mark.parametrize("share", [0.2499, 0.1449])  # (14 %, where 101 x would print 15 %)
def test_negatives_with_at_most_a_quarter_of_the_energy_are_ringing_kept_signed(tmp_path, share):
    pixels = ringing_map(share)
    env = read_environment(image_file(tmp_path / "r.exr", pixels))
    assert np.array_equal(env.image, pixels)  # nothing clamped on reading
    assert env.negative == 1 and env.most_negative == pixels[1, 2, 0] and env.replaced == 0
    assert env.negative_share == pytest.approx(share, rel=1e-5)
    assert env.note("r.exr") == (f"r.exr: 1 negative texels (down to {pixels[1, 2, 0]:.3g}, {100 * share:.2g} % of "
                                 "a channel's energy: ringing of a resize or a lossy codec) used as they are")


def test_negatives_with_more_than_a_quarter_are_not_radiance(tmp_path):
    pixels = ringing_map(0.2501)
    says = (r"r.exr: 1 negative pixels down to -[\d.]+ \(first at x=2, y=1\) that hold 25 % of the positive "
            r"energy of channel R, more than the 25 % ringing can, so the map is not radiance \(a flipped sign, an "
            r"offset or a difference image\?\); pass --sanitize to replace them with 0$")
    with pytest.raises(EnvironmentFileError, match=says):
        read_environment(image_file(tmp_path / "r.exr", pixels))
    env = read_environment(image_file(tmp_path / "r.exr", pixels), sanitize=True)
    assert env.replaced == 1 and env.negative == 0 and env.image.min() == 0.0


def test_the_share_is_per_channel(tmp_path):
    """Green alone over the bound is enough: the shares are not pooled over the channels."""
    pixels = ringing_map(0.1)
    pixels[2, 5, 1] = pixels[1, 2, 0] * 4
    with pytest.raises(EnvironmentFileError, match="channel G"):
        read_environment(image_file(tmp_path / "g.exr", pixels))


def test_a_map_with_its_sign_flipped_holds_all_the_energy_in_negatives(tmp_path):
    flipped = np.full((4, 8, 3), -4.0, np.float32)
    with pytest.raises(EnvironmentFileError, match="32 negative pixels down to -4 .* that hold all the energy of"):
        read_environment(image_file(tmp_path / "f.exr", flipped))


def test_the_cube_strips_share_weighs_by_the_faces_solid_angles(tmp_path):
    """One negative texel at a face's corner (the smallest solid angle) and one at its center
    (the largest): with the same value, the center's share is the larger, as the cube's cells are."""
    size = 5
    corner, center = np.ones((6 * size, size, 3), np.float32), np.ones((6 * size, size, 3), np.float32)
    corner[0, 0, 0] = center[2, 2, 0] = -5.0
    read_corner = read_environment(image_file(tmp_path / "a.exr", corner))
    read_center = read_environment(image_file(tmp_path / "b.exr", center))
    assert read_corner.layout == "cube" and 0 < read_corner.negative_share < read_center.negative_share
    x = np.linspace(-1, 1, size)  # OpenEXR's edge-sampled face; the cells' corners half a texel either way
    lo, hi = np.maximum(x - 0.25, -1), np.minimum(x + 0.25, 1)

    def corner_angle(a, b):
        return np.arctan(a * b / np.sqrt(a * a + b * b + 1))

    a, b = lo[2], hi[2]
    cell = corner_angle(b, b) - corner_angle(a, b) - corner_angle(b, a) + corner_angle(a, a)
    assert read_center.negative_share == pytest.approx(5 * cell / (4 * np.pi - cell), rel=1e-6)


def test_sanitize_replaces_nan_and_keeps_the_ringing(tmp_path):
    pixels = ringing_map(0.1)
    pixels[0, 0] = np.nan
    with pytest.raises(EnvironmentFileError, match="1 NaN or infinite pixels"):
        read_environment(image_file(tmp_path / "s.exr", pixels))
    env = read_environment(image_file(tmp_path / "s.exr", pixels), sanitize=True)
    assert env.replaced == 1 and env.negative == 1 and env.image[1, 2, 0] == pixels[1, 2, 0]
    assert np.all(env.image[0, 0] == 0.0)
    omega = latlong_solid_angles(8, 4)  # the share without the NaN texel's energy: set to 0, not kept
    positive = omega.sum() - omega[1, 2] - omega[0, 0]
    assert env.negative_share == pytest.approx(-pixels[1, 2, 0] * omega[1, 2] / positive, rel=1e-6)


def test_the_share_is_summed_over_every_chunk_of_rows(tmp_path):
    """A 1024 x 512 map is summed in chunks of rows: a negative texel in the last chunk, against
    the positive energy of all of them."""
    pixels = np.ones((512, 1024, 3), np.float32)
    pixels[500, 10, 1] = -100.0
    omega = latlong_solid_angles(1024, 512)
    env = read_environment(image_file(tmp_path / "big.exr", pixels))
    assert env.negative_share == pytest.approx(100 * omega[500, 10] / (omega.sum() - omega[500, 10]), rel=1e-6)


def test_a_black_channel_beside_ringing_is_neither_an_error_nor_a_warning(tmp_path):
    """0 / 0 in the blue channel's share is no share at all, and NumPy says nothing to the user."""
    pixels = ringing_map(0.1)
    pixels[..., 2] = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = read_environment(image_file(tmp_path / "b.exr", pixels))
        assert env.negative_share == pytest.approx(0.1, rel=1e-5)
        flipped = np.zeros((4, 8, 3), np.float32)
        flipped[..., 0] = -1.0
        with pytest.raises(EnvironmentFileError, match="hold all the energy of channel R"):
            read_environment(image_file(tmp_path / "f.exr", flipped))


def test_an_ldr_picture_reads_as_float32_linear_with_both_notes(tmp_path):
    """sRGB 8-bit codes decoded (IEC 61966-2-1: code 128 is 0.2158605), the map's notes joined by
    a line break: the --ldr caveat and the ringing kept."""
    codes = np.full((4, 8, 3), 128, np.uint8)
    png_bytes(codes, tmp_path, "p.png")
    env = read_environment(tmp_path / "p.png", ldr=True)
    assert env.image.dtype == np.float32 and env.ldr
    assert np.allclose(env.image, 0.21586050, atol=1e-6)
    env.negative, env.most_negative, env.negative_share = 2, -0.001, 0.0004
    assert env.note("p.png") == ("p.png: decoded from 8-bit sRGB to linear with --ldr; its dynamic range is clipped "
                                 "to [0, 1], so lights and the sun are far too dim\n"
                                 "p.png: 2 negative texels (down to -0.001, 0.04 % of a channel's energy: ringing of "
                                 "a resize or a lossy codec) used as they are")


def test_a_file_no_reader_knows_says_what_openimageio_said(tmp_path):
    (tmp_path / "x.exr").write_bytes(b"this is no image at all")
    with pytest.raises(EnvironmentFileError) as error:
        read_environment(tmp_path / "x.exr")
    message = str(error.value)
    assert message.startswith(f"{tmp_path / 'x.exr'}: not a readable image (") and "unknown format" not in message
    reason = message.split("(", 1)[1].rsplit(")", 1)[0]
    assert oiio.ImageInput.open(str(tmp_path / "x.exr")) is None
    assert reason == oiio.geterror().strip()  # OpenImageIO's own words for the same file


def test_a_chain_peaking_exactly_at_the_half_maximum_is_written_in_half(tmp_path):
    level = np.ones((8, 16, 3), np.float32)
    level[0, 0] = 65504.0
    chain = write_levels(tmp_path / "h.exr", [level], "latlong", half=True)
    assert max(float(c.max()) for c in chain) == 65504.0
    (first,) = read_environment_levels(tmp_path / "h.exr", {0}, 1)
    assert first.dtype == np.float32 and first[0, 0, 0] == 65504.0


def test_the_half_overflow_counts_texels_not_values(tmp_path):
    """Two texels over 65504 in level 0 (one in all three channels), and the mip levels below
    hold box-filtered copies: level 1 averages them into one texel of 16513.5 (under)."""
    level = np.ones((4, 8, 3), np.float32)
    level[0, 0] = 66000.0
    level[3, 7, 1] = 70000.0
    with pytest.raises(ImageWriteError, match=r"h.exr: 2 texels exceed the half-float maximum 65504 \(peak 7e\+04\)"):
        write_levels(tmp_path / "h.exr", [level], "latlong", half=True)


def test_an_output_level_with_nan_names_the_file(tmp_path):
    level = np.ones((4, 8, 3), np.float32)
    level[1, 1, 1] = np.nan
    with pytest.raises(ImageWriteError, match="bad.exr"):
        write_levels(tmp_path / "bad.exr", [level], "latlong")


def test_a_map_of_nothing_but_nan_sanitizes_to_black(tmp_path):
    env = read_environment(image_file(tmp_path / "z.exr", np.full((4, 8, 3), np.nan, np.float32)), sanitize=True)
    assert env.replaced == 32 and env.negative == 0 and not env.image.any()
    assert env.most_negative == 0.0 and env.negative_share == 0.0


def test_written_chains_are_zip_compressed_rgb_with_no_timestamp(tmp_path):
    """Channel names R, G, B on every level, zip compression, and an empty DateTime (a bake of
    the same map gives the same bytes whenever it runs)."""
    write_levels(tmp_path / "w.exr", [map_of(16, 8)], "latlong")
    source = oiio.ImageInput.open(str(tmp_path / "w.exr"))
    level = 0
    while source.seek_subimage(0, level):
        spec = source.spec()
        assert tuple(spec.channelnames) == ("R", "G", "B")
        assert spec.get_string_attribute("compression") == "zip"
        assert spec.get_string_attribute("DateTime") == ""
        assert spec.get_string_attribute("textureformat") == "LatLong Environment"
        level += 1
    source.close()
    assert level == 5  # 16x8, 8x4, 4x2, 2x1, 1x1


def test_the_half_overflow_leaves_out_texels_exactly_at_the_maximum(tmp_path):
    level = np.ones((4, 8, 3), np.float32)
    level[0, 0] = 66000.0
    level[2, 2, 0] = 65504.0
    with pytest.raises(ImageWriteError, match="h.exr: 1 texels exceed"):
        write_levels(tmp_path / "h.exr", [level], "latlong", half=True)


def incompressible(height: int, width: int, seed: int = 9) -> np.ndarray:
    """Finite float32 texels of random bits (sign and top exponent bit cleared): zip cannot shrink
    them, so OpenEXR stores every tile raw, the largest a file of these levels can be."""
    bits = np.random.default_rng(seed).integers(0, 2**32, (height, width, 3), dtype=np.uint64).astype(np.uint32)
    return (bits & np.uint32(0x3FFFFFFF)).view(np.float32)


def exr_header_length(data: bytes) -> int:
    """Bytes before the offset tables (OpenEXR file layout): magic number and version (8), then
    attributes (name, type, int32 size, value) up to an empty name."""
    position = 8
    while data[position] != 0:
        name_end = data.index(b"\0", position)
        type_end = data.index(b"\0", name_end + 1)
        size = int.from_bytes(data[type_end + 1: type_end + 5], "little")
        position = type_end + 5 + size
    return position + 1


def shapes_down_to_one(height: int, width: int) -> list[tuple[int, int]]:
    """OpenEXR's mip levels, rounding down: level l is max(1, floor(side / 2^l)), until 1 x 1."""
    count = int(np.floor(np.log2(max(height, width)))) + 1
    return [(max(1, height >> level), max(1, width >> level)) for level in range(count)]


@pytest.mark.parametrize("half", [False, True])
@pytest.mark.parametrize("layout, height, width, tile", [("latlong", 96, 192, 32), ("cube", 120, 20, 8)])
def test_the_room_asked_for_is_the_largest_file_the_levels_can_make(tmp_path, monkeypatch, half, layout, height,
                                                                     width, tile):
    """Before writing, the room checked for (pbrtool.io.files.ensure_room) is the OpenEXR layout's
    worst case, every tile stored raw with its 20-byte chunk header and 8-byte offset, plus a fixed
    allowance for the header; a file of incompressible texels is exactly that worst case, header
    aside, and fits."""
    import pbrtool.io.environments as environments
    from pbrtool.io.images import HEADER_ROOM

    asked = []
    monkeypatch.setattr(environments, "ensure_room", lambda path, size: asked.append(size))
    pixels = incompressible(height, width)
    if half:
        pixels = np.minimum(pixels, 60000.0)
    write_levels(tmp_path / "r.exr", [pixels], layout, half=half, tile=tile)
    shapes = shapes_down_to_one(height, width)
    tiles = sum(-(-h // tile) * -(-w // tile) for h, w in shapes)
    raw = sum(h * w * 3 for h, w in shapes) * (2 if half else 4)
    data = (tmp_path / "r.exr").read_bytes()
    header = exr_header_length(data)
    assert len(data) <= header + 28 * tiles + raw
    if not half:  # half floats of random bits keep some redundancy that zip finds
        assert len(data) == header + 28 * tiles + raw
    assert header < HEADER_ROOM
    assert asked == [raw + 28 * tiles + HEADER_ROOM]


@pytest.mark.parametrize("height, width", [(2, 1), (1, 2), (8, 2), (5, 3), (3, 5), (12, 2), (1, 1), (7, 16)])
def test_the_chain_goes_down_to_one_texel_as_openexr_rounds(height, width):
    """Every level OpenEXR's round-down mip-mapping makes, each side halved and floored (1 stays
    1), in float32 whatever the input's type, and the first level the input itself."""
    source = np.random.default_rng(4).random((height, width, 3))
    chain = full_chain([source])
    assert [level.shape[:2] for level in chain] == shapes_down_to_one(height, width)
    assert all(level.dtype == np.float32 for level in chain)
    assert np.array_equal(chain[0], source.astype(np.float32))
    if len(chain) > 1:  # the next level by brute force: each texel the mean of the 2x2 (or 2x1) under it
        h, w = chain[1].shape[:2]
        fy, fx = (2 if height > 1 else 1), (2 if width > 1 else 1)
        first = chain[0].astype(np.float64)
        expected = np.array([[first[y * fy: y * fy + fy, x * fx: x * fx + fx].mean(axis=(0, 1)) for x in range(w)]
                             for y in range(h)])
        assert np.allclose(chain[1], expected, rtol=1e-6)


def test_a_chain_named_without_an_extension_is_written_as_openexr(tmp_path):
    """The writer picks OpenEXR itself, not from the name: `-o sky_ibl` with --format exr (its
    temporary name had no extension, and OpenImageIO found no writer for it)."""
    levels = write_levels(tmp_path / "sky_ibl", [map_of(16, 8)], "latlong")
    source = oiio.ImageInput.open(str(tmp_path / "sky_ibl"))
    assert source is not None and source.format_name() == "openexr"
    assert np.array_equal(np.asarray(source.read_image(0, 0, 0, 3, oiio.FLOAT)), levels[0])
    source.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sky_ibl"]


def test_a_writer_that_fails_says_what_openimageio_said(tmp_path, monkeypatch):
    """Where OpenImageIO's writer refuses a level, the error names the file and gives the writer's
    own message, and nothing is left behind."""

    class Refusing:
        def open(self, *args):
            return False

        def geterror(self):
            return "the disk said no"

        def close(self):
            pass

    monkeypatch.setattr(oiio.ImageOutput, "create", staticmethod(lambda name: Refusing()))
    with pytest.raises(ImageWriteError) as error:
        write_levels(tmp_path / "w.exr", [map_of(8, 4)], "latlong")
    assert str(error.value) == f"{tmp_path / 'w.exr'}: cannot write: the disk said no"
    assert list(tmp_path.iterdir()) == []
