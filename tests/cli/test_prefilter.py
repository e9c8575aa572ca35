import json
import shutil
import subprocess

import numpy as np
import OpenImageIO as oiio
import pytest
from click.testing import CliRunner

from pbrtool.cli.main import main
from pbrtool.ibl import envmap, procedural
from pbrtool.io.images import read_attributes, read_image, write_exr
from tests.common import DATA, run_pbrtool, write_raw_exr


def run(*args):
    return CliRunner().invoke(main, ["prefilter", *args])


@pytest.fixture
def sky(tmp_path):
    path = tmp_path / "sky.exr"
    write_exr(path, procedural.sky_with_sun(128), channels=["R", "G", "B"],
              attributes={"textureformat": "LatLong Environment"})
    return path


def smooth_map(tmp_path):
    f = lambda d: np.concatenate([1.5 + d[..., :1], 1.5 + d[..., 1:2], 1.5 + d[..., 2:3]], axis=-1)
    path = tmp_path / "smooth.exr"
    write_exr(path, f(envmap.latlong_directions(256, 128)).astype(np.float32), channels=["R", "G", "B"])
    return path, f


def test_writes_a_mip_mapped_cube_with_roughness(sky, tmp_path):
    out = tmp_path / "ibl.exr"
    result = run(str(sky), "-o", str(out), "--size", "32", "--sh", str(tmp_path / "sh.json"),
                 "--irradiance", str(tmp_path / "irr.exr"))
    assert result.exit_code == 0, result.output
    image_input = oiio.ImageInput.open(str(out))
    spec = image_input.spec()
    assert (spec.width, spec.height) == (32, 192)
    assert spec.get_string_attribute("textureformat") == "CubeFace Environment"
    levels = spec.get_int_attribute("oiio:miplevels")
    image_input.close()
    attributes = read_attributes(out)
    roughness = attributes["pbrtool:roughness"]
    assert len(roughness) == levels == 8  # 32x192 ... 1x1
    assert np.allclose(roughness[:5], 1 - np.sqrt(1 - np.arange(5) / 4), atol=1e-6)
    assert attributes["pbrtool:levels"] == 5 and attributes["pbrtool:version"]
    document = json.loads((tmp_path / "sh.json").read_text())
    assert len(document["coefficients"]) == 9 and len(document["basis"]) == 9
    irradiance, _ = read_image(tmp_path / "irr.exr")
    assert irradiance.shape == (192, 32, 3) and np.all(irradiance > 0)
    # the file carries the SH that goes with its levels: --sh's coefficients (float32)
    embedded = np.asarray(attributes["pbrtool:sh"]).reshape(9, 3)
    assert np.allclose(embedded, document["coefficients"], rtol=1e-6, atol=1e-7)


def test_embedded_sh_of_a_smooth_map_is_the_closed_form(tmp_path):
    # L(d) = 1.5 + d_c per channel c: E(n)/pi = 1.5 + (2/3) n_c (Ramamoorthi and Hanrahan's A_1 = 2pi/3)
    path, _ = smooth_map(tmp_path)
    assert run(str(path), "-o", str(tmp_path / "ibl.exr"), "--size", "32", "-q").exit_code == 0
    c = np.asarray(read_attributes(tmp_path / "ibl.exr")["pbrtool:sh"]).reshape(9, 3)
    y00, y1 = 0.5 * np.sqrt(1 / np.pi), np.sqrt(3 / (4 * np.pi))
    assert np.allclose(c[0] * y00, 1.5, atol=2e-3)
    # basis order (Y00, Y1-1 ~ y, Y10 ~ z, Y11 ~ x): channel R follows x, G y, B z
    assert np.allclose([c[3, 0] * y1, c[1, 1] * y1, c[2, 2] * y1], 2 / 3, atol=2e-3)
    assert np.abs(c[4:]).max() < 2e-3


@pytest.mark.skipif(shutil.which("exrheader") is None, reason="needs exrheader (Debian package openexr)")
def test_openexr_sees_a_complete_cube_environment(sky, tmp_path):
    out = tmp_path / "ibl.exr"
    assert run(str(sky), "-o", str(out), "--size", "16", "-q").exit_code == 0
    header = subprocess.run(["exrheader", str(out)], capture_output=True, text=True, check=True).stdout
    assert "cube-face map" in header and "mip-map" in header and "incomplete" not in header


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("exrenvmap") is None, reason="needs exrenvmap (Debian package openexr)")
def test_exrenvmap_turns_our_cube_into_our_latlong(tmp_path):
    path, _ = smooth_map(tmp_path)
    assert run(str(path), "-o", str(tmp_path / "c.exr"), "--size", "32", "-q").exit_code == 0
    assert run(str(path), "-o", str(tmp_path / "l.exr"), "--size", "32", "--layout", "latlong", "-q").exit_code == 0
    subprocess.run(["exrenvmap", "-l", "-w", "128", str(tmp_path / "c.exr"), str(tmp_path / "c_ll.exr")],
                   check=True, capture_output=True)
    converted, _ = read_image(tmp_path / "c_ll.exr")
    ours, _ = read_image(tmp_path / "l.exr")
    assert ours.shape == converted.shape == (64, 128, 3)
    assert np.max(np.abs(converted - ours)) < 0.01


def test_latlong_layout_sizes_and_rotation(tmp_path):
    path, f = smooth_map(tmp_path)
    out = tmp_path / "l.exr"
    assert run(str(path), "-o", str(out), "--size", "16", "--layout", "latlong", "--rotate", "90", "-q").exit_code == 0
    image_input = oiio.ImageInput.open(str(out))
    sizes = []
    for level in range(image_input.spec().get_int_attribute("oiio:miplevels")):
        image_input.seek_subimage(0, level)
        sizes.append((image_input.spec().width, image_input.spec().height))
    image_input.close()
    assert sizes[:5] == [(64, 32), (32, 16), (16, 8), (8, 4), (4, 2)] and sizes[-1] == (1, 1)
    level0, _ = read_image(out)
    turned = f(envmap.rotate_y(envmap.latlong_directions(64, 32), -90))
    assert np.max(np.abs(level0 - turned)) < 0.05


def test_half_output_with_a_sun_needs_clamp(tmp_path):
    image = np.ones((64, 128, 3), np.float32)
    image[10:20, 30:40] = 1e5  # a large, very bright source: level 0 keeps 1e5
    sky = tmp_path / "bright.exr"
    write_exr(sky, image)
    result = run(str(sky), "-o", str(tmp_path / "h.exr"), "--size", "16", "--half")
    assert result.exit_code == 1 and "65504" in result.output and "--clamp" in result.output
    assert not (tmp_path / "h.exr").exists()
    assert run(str(sky), "-o", str(tmp_path / "h.exr"), "--size", "16", "--half", "--clamp", "-q").exit_code == 0


def test_bad_inputs_exit_one_with_a_message(tmp_path):
    image = np.ones((8, 16, 3), np.float32)
    image[1, 2] = np.nan
    write_raw_exr(tmp_path / "nan.exr", image)
    result = run(str(tmp_path / "nan.exr"), "-o", str(tmp_path / "o.exr"))
    assert result.exit_code == 1 and "first at x=2, y=1" in result.output and "Traceback" not in result.output
    sanitized = run(str(tmp_path / "nan.exr"), "-o", str(tmp_path / "o.exr"), "--size", "8", "--sanitize", "-q")
    assert sanitized.exit_code == 0
    (tmp_path / "junk.exr").write_bytes(b"\x00" * 100)
    assert run(str(tmp_path / "junk.exr")).exit_code == 1


@pytest.mark.parametrize(
    "args",
    [
        ["--size", "100"],
        ["--size", "2"],
        ["--levels", "9", "--size", "16"],
        ["--quality", "ultra"],
        ["--samples", "0"],
        ["--clamp"],
    ],
)
def test_usage_errors(sky, tmp_path, args):
    result = run(str(sky), "-o", str(tmp_path / "o.exr"), *args)
    assert result.exit_code == 2
    assert not (tmp_path / "o.exr").exists()


def test_never_overwrites_the_input(sky):
    result = run(str(sky), "-o", str(sky))
    assert result.exit_code == 2 and "is the input" in result.output


def test_missing_input_is_a_usage_error(tmp_path):
    assert run(str(tmp_path / "none.exr")).exit_code == 2


@pytest.mark.slow  # real processes, twice
def test_sh_only_writes_the_full_paths_coefficients_and_nothing_else(tmp_path):
    """On a captured map (OpenEXR's KernerEnvLatLong, a copy in tests/data): --sh-only projects the
    same SH as a prefilter run, and writes no level."""
    source = DATA / "KernerEnvLatLong.exr"
    full = run_pbrtool("prefilter", source, "--size", "16", "--levels", "1", "--sh", "full.json", "-o", "x.exr",
                       cwd=tmp_path)
    only = run_pbrtool("prefilter", source, "--sh-only", "--sh", "only.json", cwd=tmp_path)
    assert full.returncode == 0 and only.returncode == 0, only.stderr
    assert "9 RGB SH irradiance coefficients" in only.stdout
    coefficients = [json.loads((tmp_path / f).read_text())["coefficients"] for f in ("full.json", "only.json")]
    assert coefficients[0] == coefficients[1]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["full.json", "only.json", "x.exr"]
    for args in (["--sh-only"], ["--sh-only", "--sh", "a.json", "--irradiance", "i.exr"]):
        refused = run_pbrtool("prefilter", source, *args, cwd=tmp_path)
        assert refused.returncode == 2 and "--sh-only writes only the SH" in refused.stderr
