import json

import numpy as np
import pytest
from click.testing import CliRunner

from pbrtool.cli.main import main
from pbrtool.ibl import dfg
from pbrtool.io.images import read_attributes, read_image
from tests.common import run_pbrtool


def run(*args):
    return CliRunner().invoke(main, ["bake-dfg", *args])


@pytest.mark.slow
def test_default_writes_dfg_exr_here_and_reports_accuracy(here):
    tmp_path = here
    result = run()
    assert result.exit_code == 0, result.output
    assert "wrote dfg.exr" in result.output and "estimated max abs error" in result.output
    image, spec = read_image(tmp_path / "dfg.exr")
    assert image.shape == (128, 128, 2) and spec.format == "float"
    attributes = read_attributes(tmp_path / "dfg.exr")
    assert attributes["pbrtool:method"] == "quadrature" and attributes["pbrtool:size"] == 128
    assert attributes["pbrtool:version"] and attributes["pbrtool:command"].startswith("pbrtool bake-dfg")
    assert max(attributes["pbrtool:estimatedMaxError"]) < 1e-4
    # row 0 is the smoothest roughness, column 0 the most grazing view
    assert image[0, 0, 1] == pytest.approx(1.0, abs=1e-4)
    assert image[0, 0, 0] == pytest.approx((1 - 0.5 / 128) ** 5, abs=1e-4)
    assert list(tmp_path.iterdir()) == [tmp_path / "dfg.exr"]  # no temporary files left


def test_output_is_deterministic(tmp_path):
    for name in ("a.exr", "b.exr"):
        assert run("-o", str(tmp_path / name), "--size", "16", "--cloth", "-q").exit_code == 0
    assert (tmp_path / "a.exr").read_bytes() == (tmp_path / "b.exr").read_bytes()


def test_half_layout_cloth_and_png(tmp_path):
    out = tmp_path / "t.exr"
    result = run(
        "-o", str(out), "--size", "8", "--cloth", "--layout", "split-sum", "--half", "--png", str(tmp_path / "t.png")
    )
    assert result.exit_code == 0, result.output
    image, spec = read_image(out)
    assert spec.format == "half" and image.shape == (8, 8, 3)
    table = dfg.bake(8, cloth=True)
    assert np.allclose(image[..., 0], table[..., 1] - table[..., 0], atol=1e-3)
    assert np.allclose(image[..., 1], table[..., 0], atol=1e-3)
    picture, spec = read_image(tmp_path / "t.png")
    assert spec.format == "uint8" and picture.shape == (8, 8, 3)


def test_mc_method(tmp_path):
    result = run("-o", str(tmp_path / "m.exr"), "--size", "8", "--method", "mc", "--samples", "64")
    assert result.exit_code == 0 and "mc, 64 samples" in result.output


def test_header_format(tmp_path):
    out = tmp_path / "dfg.h"
    assert run("--format", "header", "-o", str(out), "--size", "4").exit_code == 0
    text = out.read_text()
    assert "#define PBRTOOL_DFG_SIZE 4" in text and "const float PBRTOOL_DFG_LUT[32]" in text
    values = np.array(
        [
            float(v.strip().rstrip("f"))
            for line in text.splitlines()
            if line.startswith("    ")
            for v in line.strip().rstrip(",").split(",")
        ]
    )
    assert np.allclose(values, dfg.bake(4).astype(np.float32).ravel(), atol=1e-7)


@pytest.mark.parametrize(
    "args",
    [
        ["--size", "0"],
        ["--size", "-3"],
        ["--size", "100000"],
        ["--samples", "0"],
        ["--method", "magic"],
        ["--layout", "karis"],
    ],
)
def test_bad_options_are_usage_errors_before_any_work(tmp_path, args):
    result = run("-o", str(tmp_path / "x.exr"), *args)
    assert result.exit_code == 2
    assert not (tmp_path / "x.exr").exists()


def test_an_output_in_a_missing_folder_is_a_usage_error_before_the_bake(tmp_path):
    result = run("-o", str(tmp_path / "missing" / "dfg.exr"), "--size", "4")
    assert result.exit_code == 2
    assert "missing does not exist" in result.output and "Traceback" not in result.output


def test_glsl_format(tmp_path):
    out = tmp_path / "dfg.glsl"
    assert run("--format", "glsl", "-o", str(out), "--size", "4").exit_code == 0
    text = out.read_text()
    assert "const float PBRTOOL_DFG_LUT[32] = float[32](" in text and text.rstrip().endswith(");")
    body = text.split("float[32](", 1)[1].rsplit(");", 1)[0]
    values = np.array([float(v) for v in body.replace("\n", " ").split(",")])
    assert np.allclose(values, dfg.bake(4).astype(np.float32).ravel(), atol=1e-7)


@pytest.mark.slow  # real processes, twice
def test_one_or_two_workers_bake_the_same_table_and_estimate(tmp_path):
    """--jobs 2 computes the error estimate's reference in workers beside the bake: the same bytes."""
    outputs = []
    for jobs in (1, 2):
        result = run_pbrtool("bake-dfg", "--size", "32", "--jobs", jobs, "--json", "-o", f"d{jobs}.exr", cwd=tmp_path)
        assert result.returncode == 0, result.stderr
        outputs.append((read_image(tmp_path / f"d{jobs}.exr")[0].tobytes(),
                        json.loads(result.stdout)["estimated_max_error"]))
    assert outputs[0] == outputs[1]
