"""Running the rules over one material file's bytes."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field

from pbrtool.lint import rules as _rules  # noqa: F401  (registers the rules)
from pbrtool.lint.config import LintConfig
from pbrtool.lint.registry import RULES, SEVERITIES, Context
from pbrtool.lint.rules import SCHEMA_RULES
from pbrtool.lint.scene_rules import SCENE_RULES, is_scene, scene_hits
from pbrtool.material.jsonpos import JsonSyntaxError, parse_json
from pbrtool.material.loading import MaterialError, load_material

__all__ = ["Finding", "FileReport", "lint_bytes", "severity_at_least"]


def severity_at_least(severity: str, threshold: str) -> bool:
    """Whether `severity` reaches `threshold` ('never' is reached by nothing)."""
    return threshold != "never" and SEVERITIES.index(severity) >= SEVERITIES.index(threshold)


@dataclass(frozen=True)
class Finding:
    rule: str
    name: str
    severity: str
    pointer: str
    line: int
    column: int
    message: str
    fix: str

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class FileReport:
    path: str
    findings: list[Finding] = field(default_factory=list)

    def count(self, severity: str) -> int:
        return sum(1 for f in self.findings if f.severity == severity)


def _lint_scene(path: str, document, config: LintConfig, report: FileReport) -> FileReport:
    """A scene file: its own rules, and each inline material through the material rules."""
    hits = scene_hits(path, document, lambda data: lint_bytes("material", data, config).findings)
    for key, hit, _ in hits:
        item = SCENE_RULES[key]
        if not config.enabled(item):
            continue
        line, column = document.position(hit.pointer)
        report.findings.append(Finding(item.id, item.name, config.severity_of(item), hit.pointer, line, column,
                                       hit.message, hit.fix))
    schema_failed = any(key == "scene-schema" for key, _, _ in hits)
    for index, entry in enumerate(document.value.get("materials", []) if not schema_failed else []):
        if isinstance(entry, dict):
            inline = lint_bytes("material", json.dumps(entry).encode(), config)
            for f in inline.findings:
                pointer = f"/materials/{index}{f.pointer}"
                line, column = document.position(pointer)
                report.findings.append(Finding(f.rule, f.name, f.severity, pointer, line, column, f.message, f.fix))
    report.findings.sort(key=lambda f: (f.line, f.column, f.rule))
    return report


def lint_bytes(path: str, data: bytes, config: LintConfig) -> FileReport:
    """Lint one file's contents: schema errors if it cannot be loaded, else every enabled rule."""
    report = FileReport(path)
    try:
        document = parse_json(data)
    except JsonSyntaxError:
        document = None
    if document is not None and is_scene(document.value):
        return _lint_scene(path, document, config, report)
    try:
        loaded = load_material(data)
    except MaterialError as error:
        for issue in error.issues:
            item = SCHEMA_RULES[issue.kind]
            report.findings.append(
                Finding(item.id, item.name, "error", issue.pointer, issue.line, issue.column, issue.message, issue.fix)
            )
        return report
    context = Context(profile=config.profile, target=config.target)
    for item in RULES.values():
        if item.is_schema or not config.enabled(item):
            continue
        for hit in item.check(loaded.material, context):
            line, column = loaded.document.position(hit.pointer)
            report.findings.append(
                Finding(item.id, item.name, config.severity_of(item), hit.pointer, line, column, hit.message, hit.fix)
            )
    report.findings.sort(key=lambda f: (f.line, f.column, f.rule))
    return report
