"""Filament's IBL folder (`cmgen -x DIR -f ktx`'s layout) in-process: what pbrtool writes, read by
the independent reader of tests/io/ktx_reference.py, and what pbrtool reads from folders put
together by that module (tests/cli/test_cmgen.py compares whole folders with cmgen's own)."""

from __future__ import annotations

import numpy as np
import pytest

from pbrtool import __version__
from pbrtool.errors import InputError, OutputError
from pbrtool.io.filament_ibl import folder_files, read_filament_ibl, sh_key, sh_text, write_filament_ibl
from tests.io import ktx_reference as ref

# an SH whose 27 numbers all differ, with signs, and print exactly in 6 significant digits
SH = np.array([[0.5, 0.25, -0.125], [1.5, -2.0, 3.0], [0.0625, 7.0, -8.5], [9.0, 10.0, -11.25],
               [12.0, 13.5, -14.0], [0.75, -0.375, 16.0], [17.0, 18.0, -19.0], [20.5, 21.0, 22.0],
               [-23.0, 24.0, 25.0]])
# cmgen's order of the coefficients in sh.txt: band, then index -l..l
NAMES = ["L00", "L1-1", "L10", "L11", "L2-2", "L2-1", "L20", "L21", "L22"]


def levels(size: int = 4) -> list[np.ndarray]:
    rng = np.random.default_rng(size)
    # values R11F and B10F hold exactly: small integers over 8
    return [(rng.integers(0, 64, (6, max(size >> k, 1), max(size >> k, 1), 3)) / 8.0).astype(np.float32)
            for k in range(size.bit_length())]


def test_the_sh_key_is_nine_lines_of_three_numbers_and_a_nul():
    assert sh_key(SH) == (b"0.5 0.25 -0.125\n1.5 -2 3\n0.0625 7 -8.5\n9 10 -11.25\n12 13.5 -14\n0.75 -0.375 16\n"
                          b"17 18 -19\n20.5 21 22\n-23 24 25\n\0")


def test_sh_txt_has_cmgens_lines():
    lines = sh_text(SH).splitlines()
    assert lines[0] == ("( 0.500000000000000,  0.250000000000000, -0.125000000000000); "
                        "// L00, irradiance, pre-scaled base")
    assert lines[8] == ("(-23.000000000000000,  24.000000000000000,  25.000000000000000); "
                        "// L22, irradiance, pre-scaled base")
    assert [line.split("// ")[1].split(",")[0] for line in lines] == NAMES


def test_folder_files_are_named_after_the_folder(tmp_path):
    assert folder_files(tmp_path / "studio") == (tmp_path / "studio" / "studio_ibl.ktx",
                                                 tmp_path / "studio" / "studio_skybox.ktx",
                                                 tmp_path / "studio" / "sh.txt")


@pytest.mark.parametrize("mirror", [True, False])
def test_the_folder_holds_the_chain_the_skybox_and_the_sh(tmp_path, mirror):
    """The IBL file: every level, the "sh" key, pbrtool's version, the caller's keys and the mirror
    flag; the skybox: level 0 and the same keys but "sh"; sh.txt: cmgen's lines."""
    chain = levels(8)
    folder = tmp_path / "out" / "sky"
    written = write_filament_ibl(folder, chain, SH, mirror=mirror, keys={"pbrtool:source": b"sky.exr\0"})
    assert written == list(folder_files(folder))
    ibl, skybox = ref.read_ktx1(written[0]), ref.read_ktx1(written[1])
    common = {"pbrtool:version": __version__.encode() + b"\0", "pbrtool:source": b"sky.exr\0",
              "pbrtool:mirror": b"1\0" if mirror else b"0\0"}
    assert ibl.key_values == {"sh": sh_key(SH), **common}
    assert skybox.key_values == common
    assert ibl.header["glInternalFormat"] == skybox.header["glInternalFormat"] == 0x8C3A  # R11F_G11F_B10F
    assert len(ibl.levels) == 4 and len(skybox.levels) == 1
    for got, want in zip(ibl.levels, chain, strict=True):
        assert np.array_equal(got, want)
    assert np.array_equal(skybox.levels[0], chain[0])
    assert written[2].read_text() == sh_text(SH)


def test_a_pixel_format_applies_to_both_files(tmp_path):
    written = write_filament_ibl(tmp_path / "sky", levels(2), SH, mirror=True, pixel_format="rgb16f")
    assert {ref.read_ktx1(path).header["glInternalFormat"] for path in written[:2]} == {0x881B}  # RGB16F


def test_a_folder_that_cannot_be_made_is_an_output_error(tmp_path):
    (tmp_path / "taken").write_text("a file")
    with pytest.raises(OutputError, match="taken/sky: cannot create the folder"):
        write_filament_ibl(tmp_path / "taken" / "sky", levels(2), SH, mirror=True)


def folder(tmp_path, pairs, name="sky") -> tuple:
    """A folder with an IBL file built by the reference module (RGB32F levels 4, 2, 1)."""
    chain = levels(4)
    words = {"endianness": 0x04030201, "glType": 0x1406, "glTypeSize": 4, "glFormat": 0x1907,
             "glInternalFormat": 0x8815, "glBaseInternalFormat": 0x1907, "pixelWidth": 4, "pixelHeight": 4,
             "pixelDepth": 0, "numberOfArrayElements": 0, "numberOfFaces": 6, "numberOfMipmapLevels": 3}
    faces = [[ref.padded_rows(level[f].astype("<f4").view(np.uint8).reshape(level.shape[1], level.shape[2], 12))
              for f in range(6)] for level in chain]
    (tmp_path / name).mkdir()
    (tmp_path / name / f"{name}_ibl.ktx").write_bytes(ref.ktx1_file(words, pairs, faces))
    return tmp_path / name, chain


@pytest.mark.parametrize("mirror", [b"1\0", b"0\0", None])
def test_reading_a_folder_or_its_ibl_file(tmp_path, mirror):
    """The levels, the SH of the "sh" key (pre-scaled, as written) and the mirror flag (no key:
    mirrored, cmgen's default)."""
    pairs = [("sh", sh_key(SH))] + ([("pbrtool:mirror", mirror)] if mirror is not None else [])
    path, chain = folder(tmp_path, pairs)
    for given in (path, path / "sky_ibl.ktx"):
        read = read_filament_ibl(given)
        assert read.mirror is (mirror != b"0\0")
        assert np.array_equal(read.sh, SH) and read.sh.dtype == np.float64
        assert len(read.levels) == 3 and all(np.array_equal(a, b) for a, b in zip(read.levels, chain, strict=True))


def test_a_folder_without_sh_reads_with_none(tmp_path):
    path, _ = folder(tmp_path, [])
    assert read_filament_ibl(path).sh is None


def test_a_folder_without_its_ibl_file_says_how_to_make_one(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match=r"empty: no empty_ibl.ktx in it; make one with pbrtool prefilter ENV "
                                         r"--format ktx -o .*empty"):
        read_filament_ibl(tmp_path / "empty")


@pytest.mark.parametrize(("value", "says"), [
    (b"1 2 3\n\0", "holds 3 numbers, not 27"),
    (b" ".join([b"1"] * 28) + b"\0", "holds 28 numbers, not 27"),
    (b" ".join([b"x"] * 27) + b"\0", "is not 27 numbers"),
    (b"\xff" * 27 + b"\0", "is not 27 numbers"),
    (b" ".join([b"1"] * 26 + [b"nan"]) + b"\0", "is not 27 finite numbers"),
    (b" ".join([b"inf"] + [b"1"] * 26) + b"\0", "is not 27 finite numbers"),
])
def test_an_sh_key_that_is_not_27_finite_numbers_is_an_input_error(tmp_path, value, says):
    path, _ = folder(tmp_path, [("sh", value)])
    with pytest.raises(InputError, match=f"sky_ibl.ktx: its \"sh\" key {says}"):
        read_filament_ibl(path)


def test_writing_again_into_the_same_folder_replaces_its_files(tmp_path):
    """A second bake into an existing folder (as cmgen -x does): the new chain, the new SH."""
    write_filament_ibl(tmp_path / "sky", levels(4), SH, mirror=True)
    written = write_filament_ibl(tmp_path / "sky", levels(2), -SH, mirror=False)
    ibl = ref.read_ktx1(written[0])
    assert len(ibl.levels) == 2 and ibl.key_values["sh"] == sh_key(-SH) and ibl.key_values["pbrtool:mirror"] == b"0\0"
