"""pbrtool's Filament outputs against Filament's own tool: `cmgen -x DIR -f ktx` (Debian's
libfilament-tools, cmgen 1.9.25) and `cmgen --ibl-dfg=*.inc`, on the same maps. Skipped where
cmgen is not installed. Files are read with the independent reader of tests/io/ktx_reference.py."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tests.common import PBRTOOL, latlong_directions
from tests.io import ktx_reference as ref

CMGEN = shutil.which("cmgen")
pytestmark = [pytest.mark.skipif(CMGEN is None, reason="cmgen not installed (apt-get install libfilament-tools)"),
              pytest.mark.slow]

# cmgen's own error on maps like these (1024 GGX samples, prefiltered importance sampling):
# a few percent median on the prefiltered levels (docs/accuracy.md)
CMGEN_LEVEL_BUDGET = 0.10  # median relative difference of a prefiltered level between the tools
MIRROR_BUDGET = 0.01  # median for the mirror level: both are the map itself, resampled
SH_BUDGET = 0.02  # relative to the largest coefficient: cmgen's resampling of the map
DFG_BUDGET = 0.03  # cmgen's DFG table (Hammersley, 1024 samples) is good to ~1e-2 (DESIGN.md)

# six spots, one per axis, each its own colour (pbrtool's frame: OpenEXR envmap), each off its
# face's center towards the next two axes by different amounts, so that a face turned or flipped
# moves it to another texel
SPOTS = {(1, 0, 0): (50, 0, 0), (-1, 0, 0): (0, 50, 0), (0, 1, 0): (0, 0, 50), (0, -1, 0): (50, 50, 0),
         (0, 0, 1): (0, 50, 50), (0, 0, -1): (50, 0, 50)}


def spot_direction(axis) -> np.ndarray:
    a = np.array(axis, float)
    k = int(np.flatnonzero(a)[0])
    d = a.copy()
    d[(k + 1) % 3] += 0.5
    d[(k + 2) % 3] -= 0.25
    return d / np.linalg.norm(d)


def write_latlong(path: Path, image: np.ndarray) -> Path:
    import OpenImageIO as oiio  # noqa: PLC0415 - the test writes its own inputs

    spec = oiio.ImageSpec(image.shape[1], image.shape[0], 3, oiio.FLOAT)
    spec.attribute("textureformat", "LatLong Environment")
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec) and out.write_image(np.ascontiguousarray(image, np.float32))
    out.close()
    return path


def run(*args, cwd):
    result = subprocess.run([str(a) for a in args], cwd=cwd, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    return result


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("cmgen")
    d = latlong_directions(512, 256)
    spots = np.full(d.shape, 0.05)
    for axis, colour in SPOTS.items():
        spots += np.exp(-(1 - d @ spot_direction(axis)) / 2e-3)[..., None] * np.array(colour, float)
    write_latlong(folder / "spots.exr", spots)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    smooth = np.stack([1 + 0.3 * x + 0.2 * x * y + 0.1 * z, 1 + 0.2 * y * z + 0.1 * (3 * z * z - 1) - 0.2 * y,
                       1 + 0.2 * x * z + 0.3 * (x * x - y * y) + 0.1 * y], -1)
    write_latlong(folder / "smooth.exr", smooth)
    run(PBRTOOL, "env", "sky", "--width", "2048", "-o", "sky.exr", cwd=folder)
    return folder


def both(work: Path, source: str, name: str, *extra: str, size: int = 64) -> tuple[Path, Path]:
    """cmgen -x and pbrtool prefilter --format ktx of the same map: the two folders."""
    ours, theirs = work / f"{name}_pbrtool", work / f"{name}_cmgen"
    if not theirs.exists():
        run(CMGEN, "-q", "-s", size, *extra, "-x", theirs.name, "-f", "ktx", source, cwd=work)
        mirror = ["--no-mirror"] if "--no-mirror" in extra else []
        run(PBRTOOL, "prefilter", source, "--format", "ktx", "--size", size, *mirror, "-o", ours.name, "-q", cwd=work)
    return ours, theirs


def files(folder: Path) -> tuple[Path, Path, Path]:
    return folder / f"{folder.name}_ibl.ktx", folder / f"{folder.name}_skybox.ktx", folder / "sh.txt"


def test_the_same_files_with_the_same_header_fields(work):
    ours, theirs = both(work, "sky.exr", "sky", size=256)
    for mine, cmgen in zip(files(ours), files(theirs)):
        assert mine.is_file() and cmgen.is_file(), (mine, cmgen)
    for kind in (0, 1):  # ibl, skybox
        a, b = (ref.read_ktx1(files(folder)[kind]) for folder in (ours, theirs))
        for key in ("glInternalFormat", "pixelWidth", "pixelHeight", "pixelDepth", "numberOfArrayElements",
                    "numberOfFaces", "numberOfMipmapLevels"):
            assert a.header[key] == b.header[key], key
        assert a.header["glInternalFormat"] == 0x8C3A  # R11F_G11F_B10F, as cmgen writes
        # glType and glTypeSize as cmgen writes them, the values Filament's reader takes (tests/engine);
        # glBaseInternalFormat the unsized RGB of KTX 1.1, where cmgen 1.9.25 writes the sized format
        ours_type, theirs_type = ((h["glType"], h["glTypeSize"]) for h in (a.header, b.header))
        assert ours_type == theirs_type == (0x8C3A, 1)
        assert (a.header["glFormat"], a.header["glBaseInternalFormat"]) == (0x1907, 0x1907)
        assert (b.header["glFormat"], b.header["glBaseInternalFormat"]) == (0x1907, 0x8C3A)
    assert ref.read_ktx1(files(ours)[0]).header["numberOfMipmapLevels"] == 5  # 256 down to 16


def test_the_sh_key_and_sh_txt_say_the_same_in_cmgens_format(work):
    ours, theirs = both(work, "sky.exr", "sky", size=256)
    for folder in (ours, theirs):
        key = ref.read_ktx1(files(folder)[0]).key_values["sh"].rstrip(b"\0").decode().splitlines()
        assert len(key) == 9 and all(len(line.split()) == 3 for line in key)
        text = files(folder)[2].read_text().splitlines()
        assert len(text) == 9 and all(re.fullmatch(r"\(( |-)\d+\.\d{15}, ( |-)\d+\.\d{15}, ( |-)\d+\.\d{15}\); "
                                                   r"// L\d-?\d, irradiance, pre-scaled base", t) for t in text)
        from_text = np.array([[float(v) for v in re.findall(r"-?\d+\.\d+", t)] for t in text])
        assert np.allclose(np.array([[float(v) for v in line.split()] for line in key]), from_text, rtol=1e-5)


def sh_of(folder: Path) -> np.ndarray:
    lines = files(folder)[2].read_text().splitlines()
    return np.array([[float(v) for v in re.findall(r"-?\d+\.\d+", t)] for t in lines])


@pytest.mark.parametrize("mirror", [[], ["--no-mirror"]])
def test_sh_convention_is_filaments_pre_scaled_irradiance(work, mirror):
    """cmgen without its SH windowing (-w no) and pbrtool agree coefficient by coefficient: the
    same basis order, constants folded in, cosine convolution, 1/pi, frame and mirroring."""
    ours, theirs = both(work, "smooth.exr", "smooth" + "".join(mirror), "-w", "no", *mirror, size=64)
    a, b = sh_of(ours), sh_of(theirs)
    assert np.abs(a - b).max() < SH_BUDGET * np.abs(b).max()
    # and the convention, independently: E/pi of 1 + 0.3 x has 0.3 (2/3) sqrt(3/(4pi)) Y_11 ->
    # 0.2 n.x in the shader's (pre-scaled) x term, with x flipped by --no-mirror
    assert a[3, 0] == pytest.approx(0.2 * (-1 if mirror else 1), abs=5e-3)
    assert a[0] == pytest.approx([1.0, 1.0, 1.0], abs=5e-3)


def brightest_texels(folder: Path, level: int = 0) -> dict:
    """For each spot colour, the (face, row, column) of the texel most like it: in the skybox
    (level 0), or in a prefiltered level of the IBL file."""
    sky = ref.read_ktx1(files(folder)[1]).levels[0] if level == 0 else ref.read_ktx1(files(folder)[0]).levels[level]
    found = {}
    for axis, colour in SPOTS.items():
        c = np.array(colour, float) / np.linalg.norm(colour)
        score = (sky @ c) - 0.9 * np.linalg.norm(sky - (sky @ c)[..., None] * c, axis=-1)
        found[axis] = np.unravel_index(int(np.argmax(score)), score.shape)
    return found


@pytest.mark.parametrize("mirror", [[], ["--no-mirror"]])
def test_face_order_and_orientation_match_cmgen(work, mirror):
    """A map with one coloured spot per axis: each spot lands on the same face and texel in both
    tools' files (with cmgen's default mirroring and with --no-mirror)."""
    ours, theirs = both(work, "spots.exr", "spots" + "".join(mirror), *mirror, size=16)
    for level in (0, 1):  # the skybox, and the first prefiltered level (8 x 8)
        a, b = brightest_texels(ours, level), brightest_texels(theirs, level)
        for axis in SPOTS:
            assert a[axis][0] == b[axis][0], (level, axis)  # the face
            assert abs(int(a[axis][1]) - int(b[axis][1])) <= 1 and abs(int(a[axis][2]) - int(b[axis][2])) <= 1, \
                (level, axis)
    a = brightest_texels(ours)
    # and where the GL cube map convention (written out in tests/io/ktx_reference.py) says
    centers = ref.texel_center_directions(16)
    for axis in SPOTS:
        d = spot_direction(axis) * (np.array([-1, 1, 1]) if mirror else 1)
        expected = np.unravel_index(int(np.argmax(centers @ d)), centers.shape[:3])
        assert tuple(int(v) for v in a[axis]) == tuple(int(v) for v in expected), axis


def test_levels_agree_within_the_tools_error_budgets(work):
    ours, theirs = both(work, "sky.exr", "sky", size=256)
    a, b = (ref.read_ktx1(files(folder)[0]).levels for folder in (ours, theirs))
    for k, (mine, cmgen) in enumerate(zip(a, b)):
        relative = np.abs(mine - cmgen).max(-1) / np.maximum(cmgen.max(-1), 1e-3)
        assert np.median(relative) < (MIRROR_BUDGET if k == 0 else CMGEN_LEVEL_BUDGET), k


def test_preview_reads_both_folders_like_the_exr(work):
    """`pbrtool preview --ibl DIR` closes the loop: a sphere lit by pbrtool's KTX folder looks like
    one lit by its OpenEXR file, and one lit by cmgen's folder close to both."""
    ours, theirs = both(work, "sky.exr", "sky", size=256)
    run(PBRTOOL, "prefilter", "sky.exr", "-o", "sky_ibl.exr", "-q", cwd=work)
    gold = Path(__file__).resolve().parents[2] / "materials" / "plastic.json"
    images = {}
    for name, ibl in (("exr", "sky_ibl.exr"), ("ours", ours.name), ("cmgen", theirs.name)):
        run(PBRTOOL, "preview", gold, "--ibl", ibl, "--size", "48", "-o", f"p_{name}.exr", "--no-png", "-q", cwd=work)
        import OpenImageIO as oiio  # noqa: PLC0415

        images[name] = oiio.ImageBuf(str(work / f"p_{name}.exr")).get_pixels(oiio.FLOAT)
    c = (np.arange(48) + 0.5) / 48 * 2.1 - 1.05
    x, y = np.meshgrid(c, -c)
    sphere = x * x + y * y < 0.95
    def rel(a, b):
        return np.sqrt(np.mean((a[sphere] - b[sphere]) ** 2)) / np.sqrt(np.mean(b[sphere] ** 2))
    assert rel(images["ours"], images["exr"]) < 0.03
    assert rel(images["cmgen"], images["exr"]) < 0.15


def test_dfg_inc_is_cmgens_layout_at_texel_centers(work):
    """cmgen's table sits one row off the texel centers (its row j holds roughness (j + 1.5)/N,
    DESIGN.md); shifted by that row the two tables agree within cmgen's own error."""
    run(CMGEN, "-q", "--ibl-dfg=cmgen.inc", "--ibl-dfg-multiscatter", "--size", "32", cwd=work)
    run(PBRTOOL, "bake-dfg", "--format", "cmgen", "--size", "32", "-o", "ours.inc", "-q", cwd=work)
    def table(name):
        text = (work / name).read_text()
        values = [int(v, 16) for v in re.findall(r"0x([0-9a-f]{4})", text)]
        return ref.decode_half(np.array(values)).reshape(32, 32, 2), text.splitlines()
    a, lines_a = table("ours.inc")
    b, lines_b = table("cmgen.inc")
    assert lines_a[1].startswith("// DFG LUT stored as an RG16F texture, in GL order") and lines_a[2] == ""
    assert [len(line.split(",")) for line in lines_a[3:]] == [len(line.split(",")) for line in lines_b[3:]]
    assert np.abs(a[1:] - b[:-1]).max() < DFG_BUDGET
    assert np.abs(a[:-1] - b[1:]).max() > DFG_BUDGET  # the other way round they do not agree
    # row 0 is the smallest roughness: x -> (1 - NoV)^5 and y -> 1 (DESIGN.md)
    nov = (np.arange(32) + 0.5) / 32
    assert np.abs(a[0, :, 1] - 1).max() < 0.01 and np.abs(a[0, :, 0] - (1 - nov) ** 5).max() < 0.03
