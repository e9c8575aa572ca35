import json

import pytest
from click.testing import CliRunner

from pbrtool.cli.main import main

GOOD = '{"baseColor": [0.5, 0.5, 0.5], "roughness": 0.5}'
WARNS = '{"baseColor": [0.5, 0.5, 0.5], "metallic": 0.5}'
BAD = '{"roughness": 2}'


def run(*args, input=None):
    return CliRunner().invoke(main, list(args), input=input)


@pytest.fixture
def files(tmp_path):
    for name, text in {"good.json": GOOD, "warns.json": WARNS, "sub/bad.json": BAD}.items():
        (tmp_path / name).parent.mkdir(exist_ok=True)
        (tmp_path / name).write_text(text)
    return tmp_path


def test_clean_file_exits_zero(files):
    result = run("lint", str(files / "good.json"))
    assert result.exit_code == 0 and "1 file linted: 0 errors" in result.output


def test_warnings_pass_unless_fail_on_warning(files):
    assert run("lint", str(files / "warns.json")).exit_code == 0
    assert run("lint", "--fail-on", "warning", str(files / "warns.json")).exit_code == 1
    assert run("lint", "--fail-on", "never", str(files / "sub" / "bad.json")).exit_code == 0


def test_errors_exit_one(files):
    result = run("lint", str(files / "sub" / "bad.json"))
    assert result.exit_code == 1 and "PBR103" in result.output


def test_directories_recurse_into_json_files(files):
    result = run("lint", "--format", "json", str(files))
    assert result.exit_code == 1
    paths = [f["path"] for f in json.loads(result.output)["files"]]
    assert [p.rsplit("/", 1)[-1] for p in paths] == ["good.json", "bad.json", "warns.json"]


def test_stdin():
    result = run("lint", "-", input=WARNS)
    assert result.exit_code == 0 and result.output.startswith("-:1:")


def test_missing_path_and_unknown_option_are_usage_errors():
    assert run("lint", "nothere.json").exit_code == 2
    assert run("lint", "--frobnicate", "x.json").exit_code == 2
    assert run("lint").exit_code == 2
    result = run("lint", "--ignore", "PBR999", "-", input=GOOD)
    assert result.exit_code == 2 and "unknown rule 'PBR999'" in result.output
    assert run("lint", "--severity", "PBR203", "-", input=GOOD).exit_code == 2


def test_select_ignore_and_severity(files):
    path = str(files / "warns.json")
    assert "PBR203" not in run("lint", "--ignore", "metallic-not-binary", path).output
    assert "PBR203" not in run("lint", "--select", "PBR201,PBR205", path).output
    result = run("lint", "--severity", "PBR203=error", path)
    assert result.exit_code == 1 and "error PBR203" in result.output


def test_pyproject_settings_apply_and_cli_overrides_them(files):
    (files / "pyproject.toml").write_text('[tool.pbrtool.lint]\nseverity = { PBR203 = "error" }\n')
    path = str(files / "warns.json")
    assert run("lint", path).exit_code == 1
    assert run("lint", "--severity", "PBR203=info", path).exit_code == 0
    assert run("lint", "--no-config", path).exit_code == 0
    (files / "pyproject.toml").write_text('[tool.pbrtool.lint]\nfail-on = "loud"\n')
    result = run("lint", path)
    assert result.exit_code == 2 and "fail-on 'loud'" in result.output


BAD_FILES = {
    "empty": b"",
    "not json": b"roughness = 0.5\n",
    "truncated": b'{"baseColor": [0.5, 0.5',
    "trailing comma": b'{"roughness": 0.5,}',
    "not utf-8": b'{"name": "caf\xe9"}',
    "array": b"[1, 2, 3]",
    "deep nesting": b"[" * 10_000 + b"]" * 10_000,
    "huge number": b'{"roughness": 1e400}',
    "binary": bytes(range(256)),
}


@pytest.mark.parametrize("name", BAD_FILES)
def test_bad_files_are_findings_never_tracebacks(tmp_path, name):
    path = tmp_path / "m.json"
    path.write_bytes(BAD_FILES[name])
    result = run("lint", "--format", "json", str(path))
    assert result.exception is None or isinstance(result.exception, SystemExit)
    assert result.exit_code == 1
    (finding,) = json.loads(result.output)["files"][0]["findings"]
    assert finding["severity"] == "error" and finding["rule"] in ("PBR100", "PBR104")
    assert finding["line"] >= 1 and finding["column"] >= 1


def test_sarif_output_to_a_file(files, tmp_path):
    out = tmp_path / "lint.sarif"
    result = run("lint", "--format", "sarif", "-o", str(out), str(files / "warns.json"))
    assert result.exit_code == 0 and result.output == ""
    assert json.loads(out.read_text())["runs"][0]["results"][0]["ruleId"] == "PBR203"


def test_show_prints_derived_inputs(files):
    result = run("show", "--format", "json", str(files / "good.json"))
    assert result.exit_code == 0
    assert json.loads(result.output)["alpha"] == pytest.approx(0.25)
    result = run("show", str(files / "sub" / "bad.json"))
    assert result.exit_code == 1 and "roughness is 2" in result.output


def test_version_and_help():
    from pbrtool import __version__

    assert __version__ in run("--version").output
    assert "lint" in run("--help").output
