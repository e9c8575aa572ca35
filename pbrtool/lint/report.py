"""Lint report formats: human text, JSON, and SARIF 2.1.0 (for GitHub code scanning)."""

from __future__ import annotations

import json
from pathlib import Path
from urllib.parse import quote

from pbrtool import __version__
from pbrtool.lint.engine import FileReport
from pbrtool.lint.registry import RULES, SEVERITIES

__all__ = ["summary", "format_text", "format_json", "format_sarif", "FORMATS"]

FORMATS = ("text", "json", "sarif")
_COLORS = {"error": "red", "warning": "yellow", "info": "cyan"}
_SARIF_LEVELS = {"error": "error", "warning": "warning", "info": "note"}
SARIF_SCHEMA = "https://json.schemastore.org/sarif-2.1.0.json"


def summary(reports: list[FileReport]) -> dict:
    counts = {s: sum(r.count(s) for r in reports) for s in SEVERITIES}
    return {"files": len(reports), "files_with_findings": sum(1 for r in reports if r.findings), **counts}


def format_text(reports: list[FileReport], style=lambda text, **_: text, with_summary: bool = True) -> str:
    """`file:line:col: severity RULE message (fix: ...)`, one line a finding, then a summary.

    `style` is click.style on a terminal (colours), identity otherwise.
    """
    lines = []
    for report in reports:
        for f in report.findings:
            where = style(f"{report.path}:{f.line}:{f.column}:", bold=True)
            severity = style(f.severity, fg=_COLORS[f.severity], bold=True)
            lines.append(f"{where} {severity} {f.rule} {f.message} (fix: {f.fix})")
    if not with_summary:
        return "\n".join(lines)
    counts = summary(reports)
    tally = ", ".join(f"{counts[s]} {s}{'s' if counts[s] != 1 else ''}" for s in reversed(SEVERITIES))
    noun = "file" if counts["files"] == 1 else "files"
    lines.append(f"{counts['files']} {noun} linted: {tally}")
    return "\n".join(lines)


def format_json(reports: list[FileReport], skipped: list[tuple[str, str]] = ()) -> str:
    """The report as one JSON object; its "pbrtool" key marks it as pbrtool's (lint skips it)."""
    document = {
        "pbrtool": {"version": __version__, "report": "lint"},
        "files": [
            {"path": r.path, "findings": [
                {k: v for k, v in f.to_dict().items()} for f in r.findings
            ]}
            for r in reports
        ],
        "summary": summary(reports),
        "skipped": [{"path": path, "why": why} for path, why in skipped],
    }
    return json.dumps(document, indent=2)


def _artifact_location(path: str) -> dict:
    """A file's SARIF location: a URI relative to %SRCROOT% (the folder lint ran in), so that
    code scanning places findings whatever the working directory; an absolute file URI outside it."""
    if path == "-":
        return {"uri": "stdin"}
    resolved = Path(path).resolve()
    try:
        return {"uri": quote(resolved.relative_to(Path.cwd().resolve()).as_posix()), "uriBaseId": "%SRCROOT%"}
    except ValueError:
        return {"uri": resolved.as_uri()}


def format_sarif(reports: list[FileReport]) -> str:
    rules = list(RULES.values())
    index = {r.id: i for i, r in enumerate(rules)}
    results = []
    for report in reports:
        location = _artifact_location(report.path)
        for f in report.findings:
            results.append({
                "ruleId": f.rule,
                "ruleIndex": index[f.rule],
                "level": _SARIF_LEVELS[f.severity],
                "message": {"text": f"{f.message} (fix: {f.fix})"},
                "locations": [{
                    "physicalLocation": {
                        "artifactLocation": location,
                        "region": {"startLine": f.line, "startColumn": f.column},
                    },
                    "logicalLocations": [{"fullyQualifiedName": f.pointer or "/", "kind": "member"}],
                }],
                **({"properties": {"texels": f.counts}} if f.counts else {}),
            })
    document = {
        "$schema": SARIF_SCHEMA,
        "version": "2.1.0",
        "runs": [{
            "originalUriBaseIds": {"%SRCROOT%": {"uri": Path.cwd().resolve().as_uri() + "/"}},
            "tool": {"driver": {
                "name": "pbrtool",
                "version": __version__,
                "rules": [{
                    "id": r.id,
                    "name": r.name,
                    "shortDescription": {"text": r.summary},
                    "defaultConfiguration": {"level": _SARIF_LEVELS[r.severity]},
                } for r in rules],
            }},
            "results": results,
        }],
    }
    return json.dumps(document, indent=2)
