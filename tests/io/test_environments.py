import numpy as np
import OpenImageIO as oiio
import pytest

from pbrtool.io.environments import (
    EnvironmentFileError,
    full_chain,
    read_environment,
    read_environment_levels,
    write_environment_levels,
)
from pbrtool.io.images import ImageWriteError, read_image, write_exr
from tests.common import write_raw_exr


def latlong(tmp_path, image, name="env.exr", **attributes):
    path = tmp_path / name
    if np.all(np.isfinite(image)):
        write_exr(path, image, channels=["R", "G", "B", "A"][: image.shape[-1]], attributes=attributes)
    else:  # pbrtool's writer refuses NaN and infinity
        write_raw_exr(path, image, channels=["R", "G", "B", "A"][: image.shape[-1]])
    return path


def test_reads_latlong_and_ignores_alpha(tmp_path):
    image = np.random.default_rng(0).random((8, 16, 4)).astype(np.float32)
    loaded = read_environment(latlong(tmp_path, image))
    assert loaded.layout == "latlong" and np.array_equal(loaded.image, image[..., :3])


def test_reads_cube_by_attribute_or_shape(tmp_path):
    image = np.ones((24, 4, 3), np.float32)
    assert read_environment(latlong(tmp_path, image, textureformat="CubeFace Environment")).layout == "cube"
    assert read_environment(latlong(tmp_path, image, "plain.exr")).layout == "cube"


def test_reads_radiance_hdr(tmp_path):
    path = tmp_path / "sky.hdr"
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(16, 8, 3, oiio.FLOAT))
    out.write_image(np.full((8, 16, 3), 2.0, np.float32))
    out.close()
    del out
    assert np.allclose(read_environment(path).image, 2.0)


def test_nan_and_negative_pixels_are_reported_with_place(tmp_path):
    image = np.ones((8, 16, 3), np.float32)
    image[2, 5, 1] = np.nan
    image[3, 1, 0] = np.inf
    image[6, 7, 2] = -500.0  # far more than ringing holds: not radiance
    path = latlong(tmp_path, image)
    with pytest.raises(EnvironmentFileError) as caught:
        read_environment(path)
    message = str(caught.value)
    assert len(message.splitlines()) == 1 and "2 NaN or infinite pixels (first at x=5, y=2) and " in message
    assert "1 negative pixels down to -500 (first at x=7, y=6) that hold" in message and "--sanitize" in message
    cleaned = read_environment(path, sanitize=True)
    assert cleaned.replaced == 3 and np.all(np.isfinite(cleaned.image)) and cleaned.image.min() == 0


@pytest.mark.parametrize("shape", [(10, 16, 3), (16, 16, 3)])
def test_wrong_aspect_ratio(tmp_path, shape):
    with pytest.raises(EnvironmentFileError, match="not a 2:1 lat-long"):
        read_environment(latlong(tmp_path, np.ones(shape, np.float32)))


def test_not_an_image_and_truncated_files(tmp_path):
    text = tmp_path / "notes.exr"
    text.write_text("hello")
    with pytest.raises(EnvironmentFileError, match="not a readable image"):
        read_environment(text)
    good = latlong(tmp_path, np.random.default_rng(1).random((64, 128, 3)).astype(np.float32))
    truncated = tmp_path / "cut.exr"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(EnvironmentFileError):
        read_environment(truncated)


def test_too_large_is_refused_before_reading(tmp_path):
    path = latlong(tmp_path, np.ones((64, 128, 3), np.float32))
    with pytest.raises(EnvironmentFileError, match="GiB limit"):
        read_environment(path, memory_limit=1000)


def test_mip_chain_is_complete_and_tagged(tmp_path):
    levels = [np.full((6 * w, w, 3), float(w), np.float32) for w in (16, 8, 4)]
    path = tmp_path / "ibl.exr"
    chain = write_environment_levels(path, levels, "cube", attributes={"pbrtool:roughness": [0.0, 0.5, 1.0]})
    assert [c.shape[:2] for c in chain] == [(96, 16), (48, 8), (24, 4), (12, 2), (6, 1), (3, 1), (1, 1)]
    image_input = oiio.ImageInput.open(str(path))
    spec = image_input.spec()
    assert spec.tile_width == 64 and spec.get_int_attribute("oiio:miplevels") == 7
    assert spec.get_string_attribute("textureformat") == "CubeFace Environment"
    for level, expected in enumerate(chain):
        assert image_input.seek_subimage(0, level)
        pixels = image_input.read_image(oiio.FLOAT)
        assert np.allclose(pixels, expected)
    image_input.close()


def test_box_filtered_chain_keeps_the_mean():
    chain = full_chain([np.random.default_rng(2).random((12, 2, 3)).astype(np.float32)])
    assert chain[-1].shape[:2] == (1, 1)
    assert np.allclose(chain[1].mean(axis=(0, 1)), chain[0].mean(axis=(0, 1)), rtol=1e-6)


def test_half_overflow_is_an_error_unless_clamped(tmp_path):
    levels = [np.full((12, 2, 3), 5e4, np.float32)]
    levels[0][0, 0] = 1e5
    path = tmp_path / "h.exr"
    with pytest.raises(ImageWriteError, match="exceed the half-float maximum 65504"):
        write_environment_levels(path, levels, "cube", half=True)
    assert not path.exists() and list(tmp_path.iterdir()) == []
    write_environment_levels(path, levels, "cube", half=True, clamp=True)
    image, spec = read_image(path)
    assert spec.format == "half" and image.max() == 65504
    write_environment_levels(tmp_path / "f.exr", levels, "cube")  # float32 holds a sun
    assert read_image(tmp_path / "f.exr")[0].max() == 1e5


def write_deep(path, width=32, height=16):
    """A deep OpenEXR (two samples per pixel), as renderers write for compositing."""
    spec = oiio.ImageSpec(width, height, 4, oiio.FLOAT)
    spec.channelnames = ("R", "G", "B", "Z")
    spec.deep = True
    buf = oiio.ImageBuf(spec)
    for y in range(height):
        for x in range(width):
            buf.set_deep_samples(x, y, 0, 2)
            for sample in range(2):
                for channel in range(4):
                    buf.set_deep_value(x, y, 0, channel, sample, 1.0 + sample)
    assert buf.write(str(path)), buf.geterror()
    return path


def test_a_deep_image_is_refused_not_read_as_garbage(tmp_path):
    """Deep pixels have no flat buffer to read: once three runs gave three different maps."""
    path = write_deep(tmp_path / "deep.exr")
    for sanitize in (False, True):
        with pytest.raises(EnvironmentFileError, match="deep image.*flatten"):
            read_environment(path, sanitize=sanitize)
    with pytest.raises(EnvironmentFileError, match="deep image"):
        read_environment_levels(path, {0}, 1)


GOOD_HEADER = {"pbrtool:levels": 3, "pbrtool:roughness": [0.0, 0.5, 1.0], "pbrtool:layout": "cube",
               "pbrtool:sh": [0.5] * 27}


@pytest.mark.parametrize("change, words", [
    ({"pbrtool:levels": 0}, "pbrtool:levels is 0"), ({"pbrtool:levels": -3}, "pbrtool:levels is -3"),
    ({"pbrtool:levels": "abc"}, "pbrtool:levels is 'abc'"), ({"pbrtool:levels": ""}, "pbrtool:levels is ''"),
    ({"pbrtool:levels": 2.5}, "not a level count"), ({"pbrtool:levels": True}, "not a level count"),
    ({"pbrtool:levels": 999999}, "from 1 to 32"), ({"pbrtool:roughness": "abc"}, "3 roughness values"),
    ({"pbrtool:roughness": [0.0, 0.5]}, "3 roughness values"), ({"pbrtool:roughness": [0, float("nan"), 1]}, "[0, 1]"),
    ({"pbrtool:roughness": [0, 0.5, 7]}, "[0, 1]"), ({"pbrtool:sh": "x"}, "27 finite numbers"),
    ({"pbrtool:sh": [1.0]}, "27 finite numbers"), ({"pbrtool:sh": [float("inf")] * 27}, "27 finite numbers"),
    ({"pbrtool:layout": "weird"}, "not 'cube' or 'latlong'"),
])
def test_a_damaged_prefiltered_header_is_named_not_a_traceback(monkeypatch, change, words):
    import pbrtool.io.prefiltered as prefiltered
    from pbrtool.errors import InputError

    monkeypatch.setattr(prefiltered, "read_attributes", lambda path: {**GOOD_HEADER, **change})
    with pytest.raises(InputError, match="damaged") as raised:
        prefiltered.read_prefiltered_header("x_ibl.exr")
    assert words in str(raised.value) and str(raised.value).startswith("x_ibl.exr: ")


def test_a_sound_prefiltered_header_reads(monkeypatch):
    import pbrtool.io.prefiltered as prefiltered

    longer = {**GOOD_HEADER, "pbrtool:roughness": [0, 0.5, 1, 1]}  # files list the tail's levels too
    monkeypatch.setattr(prefiltered, "read_attributes", lambda path: longer)
    header = prefiltered.read_prefiltered_header("x_ibl.exr")
    assert (header.levels, header.roughness, header.layout) == (3, [0.0, 0.5, 1.0], "cube")
    assert header.sh.shape == (9, 3) and np.all(header.sh == 0.5)
    monkeypatch.setattr(prefiltered, "read_attributes", lambda path: {k: v for k, v in GOOD_HEADER.items()
                                                                      if k != "pbrtool:sh"})
    assert prefiltered.read_prefiltered_header("x_ibl.exr").sh is None  # from before pbrtool:sh: projected


def test_an_output_with_nan_or_infinity_is_never_written(tmp_path):
    bad = np.ones((4, 8, 3), np.float32)
    bad[1, 2, 0], bad[3, 3, 1] = np.nan, np.inf
    with pytest.raises(ImageWriteError, match="2 values are NaN or infinite"):
        write_exr(tmp_path / "x.exr", bad)
    small = np.ones((6, 1, 3), np.float32)
    small[2, 0, 0] = np.nan
    with pytest.raises(ImageWriteError, match="1 values are NaN or infinite"):
        write_environment_levels(tmp_path / "e.exr", [np.ones((12, 2, 3), np.float32), small], "cube")
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_is_refused_before_writing(tmp_path, monkeypatch):
    import shutil
    from collections import namedtuple

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda path: usage(10**9, 10**9 - 1000, 1000))
    from pbrtool.errors import OutputError

    with pytest.raises(OutputError, match="needed, 1000 bytes free"):
        write_exr(tmp_path / "x.exr", np.ones((64, 64, 3), np.float32))
    assert list(tmp_path.iterdir()) == []
