"""Environment maps as users bring them: lossy-compressed captures, display images."""

import subprocess

import numpy as np
import OpenImageIO as oiio
import pytest

from pbrtool.io.environments import EnvironmentFileError, read_environment
from tests.common import DATA, PBRTOOL

DWAB = DATA / "StageEnvDwabWindow.exr"  # StageEnv through OpenEXR's DWAB codec (see downsample.py)


def raw_pixels(path):
    image = oiio.ImageInput.open(str(path))
    pixels = image.read_image(0, 0, 0, 3, oiio.FLOAT)
    image.close()
    return pixels


def write(path, pixels, kind=oiio.FLOAT):
    output = oiio.ImageOutput.create(str(path))
    output.open(str(path), oiio.ImageSpec(pixels.shape[1], pixels.shape[0], 3, kind))
    output.write_image(pixels)
    output.close()
    return path


def test_dwab_noise_is_kept_signed_and_counted():
    raw = raw_pixels(DWAB)
    negative = (raw < 0).any(axis=-1)
    assert 50 <= negative.sum()  # the file is as described
    read = read_environment(DWAB)
    assert read.negative == negative.sum() and read.most_negative == pytest.approx(raw.min())
    assert np.array_equal(read.image, raw) and read.negative_share < 1e-4
    assert f"{negative.sum()} negative texels" in read.note(DWAB) and "used as they are" in read.note(DWAB)


def test_an_offset_black_level_is_not_radiance_unless_sanitize(tmp_path):
    """The window with its mean subtracted (a black level set too high): half its texels negative,
    holding far more than ringing can."""
    raw = raw_pixels(DWAB)
    path = write(tmp_path / "offset.exr", raw - raw.mean(axis=(0, 1)))
    with pytest.raises(EnvironmentFileError) as caught:
        read_environment(path)
    assert "not radiance" in str(caught.value) and "--sanitize" in str(caught.value)
    assert read_environment(path, sanitize=True).image.min() == 0


def test_nan_beside_ringing_still_needs_sanitize(tmp_path):
    raw = raw_pixels(DWAB)
    raw[0, 0] = np.nan
    with pytest.raises(EnvironmentFileError, match="NaN"):
        read_environment(write(tmp_path / "nan.exr", raw))


def test_eight_bit_images_are_refused_unless_ldr(tmp_path):
    radiance = raw_pixels(DATA / "KernerEnvLatLong.exr")
    encoded = np.clip(radiance, 0, 1) ** (1 / 2.2)
    png = write(tmp_path / "kerner.png", (encoded * 255 + 0.5).astype(np.uint8), oiio.UINT8)
    with pytest.raises(EnvironmentFileError) as caught:
        read_environment(png)
    assert "8-bit" in str(caught.value) and "not radiance" in str(caught.value) and "--ldr" in str(caught.value)
    decoded = read_environment(png, ldr=True)
    code = np.round(encoded * 255) / 255
    srgb = np.where(code <= 0.04045, code / 12.92, ((code + 0.055) / 1.055) ** 2.4)  # IEC 61966-2-1, written here
    assert np.allclose(decoded.image, srgb, atol=1e-6) and decoded.image.max() <= 1
    assert "clipped" in decoded.note(png)


@pytest.mark.slow  # real processes
def test_the_command_line_says_what_it_kept_and_clamped_in_one_line(tmp_path):
    process = subprocess.run([PBRTOOL, "prefilter", str(DWAB), "--size", "16", "-o", str(tmp_path / "w.exr")],
                             capture_output=True, text=True, cwd=tmp_path)
    assert process.returncode == 0, process.stderr
    assert len(process.stderr.splitlines()) == 1
    assert "negative texels (down to -2.1" in process.stderr and "used as they are; " in process.stderr
    assert "came out negative" in process.stderr


@pytest.mark.slow
def test_the_command_line_refuses_png_and_takes_it_with_ldr(tmp_path):
    png = write(tmp_path / "sky.png", np.full((16, 32, 3), 128, np.uint8), oiio.UINT8)
    refused = subprocess.run([PBRTOOL, "prefilter", str(png), "--size", "8"], capture_output=True, text=True,
                             cwd=tmp_path)
    assert refused.returncode == 1 and "--ldr" in refused.stderr and "Traceback" not in refused.stderr
    taken = subprocess.run([PBRTOOL, "prefilter", str(png), "--size", "8", "--ldr"], capture_output=True, text=True,
                           cwd=tmp_path)
    assert taken.returncode == 0 and "clipped" in taken.stderr
