"""One output rule for the commands that write files: the format follows the name's extension
unless --format says otherwise; a contradiction, an extension no format writes, or an output
folder that does not exist is a usage error (exit 2, one line, naming the option) before any work,
and nothing is written."""

import subprocess

import pytest

from tests.common import DATA, MATERIALS, PBRTOOL

MAP = DATA / "KernerEnvLatLong.exr"


def run(*arguments, cwd):
    return subprocess.run([PBRTOOL, *map(str, arguments)], capture_output=True, text=True, cwd=cwd)


def refused(process, option: str, *says: str) -> None:
    assert process.returncode == 2, process.stderr
    lines = process.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"Error: Invalid value for {option}: "), lines
    assert all(text in lines[0] for text in says), lines[0]


@pytest.mark.parametrize(("name", "holds"), [("dfg.h", "#pragma once"), ("dfg.hpp", "#pragma once"),
                                             ("dfg.glsl", "const float PBRTOOL_DFG_LUT["),
                                             ("dfg.inc", "stored as an RG16F texture")])
def test_bake_dfg_writes_the_format_its_name_says(tmp_path, name, holds):
    process = run("bake-dfg", "--size", "8", "-o", name, cwd=tmp_path)
    assert process.returncode == 0, process.stderr
    assert holds in (tmp_path / name).read_text()


@pytest.mark.slow
def test_bake_dfg_refuses_what_no_format_writes_and_a_contradiction(tmp_path):
    refused(run("bake-dfg", "-o", "dfg.png", cwd=tmp_path), "-o", "no DFG format is written as .png", "--png FILE")
    refused(run("bake-dfg", "-o", "dfg.txt", cwd=tmp_path), "-o", ".txt")
    refused(run("bake-dfg", "-o", "dfg.exr", "--format", "glsl", cwd=tmp_path), "--format",
            "dfg.exr names an OpenEXR file, but --format glsl was given", "name the output .glsl")
    refused(run("bake-dfg", "-o", "nodir/dfg.exr", cwd=tmp_path), "-o", "the folder nodir does not exist")
    refused(run("bake-dfg", "--png", "nodir/dfg.png", cwd=tmp_path), "--png", "the folder nodir does not exist")
    assert list(tmp_path.iterdir()) == []
    assert run("bake-dfg", "--size", "8", "--format", "header", "-o", "table.hh", cwd=tmp_path).returncode == 0


@pytest.mark.slow
def test_prefilter_writes_the_format_its_name_says(tmp_path):
    assert run("prefilter", MAP, "--size", "8", "-o", "sky.ktx2", cwd=tmp_path).returncode == 0
    assert (tmp_path / "sky.ktx2").read_bytes()[:12] == b"\xabKTX 20\xbb\r\n\x1a\n"
    (tmp_path / "court").mkdir()
    assert run("prefilter", MAP, "--size", "8", "-o", "court", cwd=tmp_path).returncode == 0  # a folder: Filament's
    assert sorted(p.name for p in (tmp_path / "court").iterdir()) == ["court_ibl.ktx", "court_skybox.ktx", "sh.txt"]
    assert run("prefilter", MAP, "--size", "8", "-o", "plain", cwd=tmp_path).returncode == 0
    assert (tmp_path / "plain").read_bytes()[:4] == b"\x76\x2f\x31\x01"  # no extension: OpenEXR, as documented


@pytest.mark.slow
def test_prefilter_refuses_a_ktx_file_name_a_contradiction_and_a_missing_folder(tmp_path):
    refused(run("prefilter", MAP, "-o", "sky_ibl.ktx", cwd=tmp_path), "-o", "writes a Filament folder",
            "--format ktx2 -o NAME.ktx2")
    refused(run("prefilter", MAP, "-o", "sky.exr", "--format", "ktx2", cwd=tmp_path), "--format",
            "sky.exr names an OpenEXR file, but --format ktx2 was given")
    refused(run("prefilter", MAP, "-o", "sky.ktx2", "--format", "exr", cwd=tmp_path), "--format", "names a KTX2 file")
    refused(run("prefilter", MAP, "-o", "sky.hdr", cwd=tmp_path), "-o", "no prefilter format is written as .hdr")
    refused(run("prefilter", MAP, "-o", "nodir/sky.exr", cwd=tmp_path), "-o", "the folder nodir does not exist")
    refused(run("prefilter", MAP, "--sh", "nodir/sh.json", cwd=tmp_path), "--sh", "nodir does not exist")
    refused(run("prefilter", MAP, "--irradiance", "nodir/i.exr", cwd=tmp_path), "--irradiance", "nodir")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_preview_says_what_o_names_and_refuses_a_missing_folder(tmp_path):
    gold = MATERIALS / "gold.json"
    refused(run("preview", gold, "-o", "gold.png", cwd=tmp_path), "-o", "-o names the linear OpenEXR image",
            "give -o gold.exr")
    refused(run("preview", gold, "-o", "nodir/gold.exr", cwd=tmp_path), "-o", "the folder nodir does not exist")
    refused(run("preview", gold, "--png", "nodir/gold.png", cwd=tmp_path), "--png", "the folder nodir")
    assert list(tmp_path.iterdir()) == []
