import json

from pbrtool.lint.config import LintConfig
from pbrtool.lint.engine import lint_bytes
from pbrtool.lint.report import format_json, format_sarif, format_text


def reports():
    return [
        lint_bytes("a.json", b'{"metallic": 0.5, "baseColor": [0.8, 0.8, 0.8]}', LintConfig()),
        lint_bytes("dir/b.json", b'{"roughness": 2}', LintConfig()),
        lint_bytes("c.json", b'{"baseColor": [0.5, 0.5, 0.5]}', LintConfig()),
    ]


def test_text_lines_have_the_documented_shape():
    lines = format_text(reports()).splitlines()
    assert lines[0].startswith("a.json:1:14: warning PBR203 metallic is 0.5")
    assert "(fix: " in lines[0]
    assert lines[1].startswith("dir/b.json:1:15: error PBR103 ")
    assert lines[-1] == "3 files linted: 1 error, 1 warning, 0 infos"


def test_json_report_structure():
    document = json.loads(format_json(reports()))
    assert [f["path"] for f in document["files"]] == ["a.json", "dir/b.json", "c.json"]
    finding = document["files"][0]["findings"][0]
    assert set(finding) >= {"rule", "severity", "pointer", "line", "column", "message", "fix"}
    assert document["summary"] == {"files": 3, "files_with_findings": 2, "info": 0, "warning": 1, "error": 1}


def test_sarif_has_what_code_scanning_needs():
    document = json.loads(format_sarif(reports()))
    assert document["version"] == "2.1.0" and "sarif-2.1.0" in document["$schema"]
    run = document["runs"][0]
    rules = run["tool"]["driver"]["rules"]
    results = run["results"]
    assert len(results) == 2
    for result in results:
        assert rules[result["ruleIndex"]]["id"] == result["ruleId"]
        assert result["level"] in ("error", "warning", "note")
        region = result["locations"][0]["physicalLocation"]["region"]
        assert region["startLine"] >= 1 and region["startColumn"] >= 1
    assert results[1]["locations"][0]["physicalLocation"]["artifactLocation"]["uri"] == "dir/b.json"
