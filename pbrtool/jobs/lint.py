"""Job: lint material and scene files (and folders of them) into reports."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from pbrtool.errors import InputError, OutputError, UsageError
from pbrtool.io.files import collect_json_files, read_input, write_text_atomic
from pbrtool.lint.config import ConfigError, LintConfig, find_project_config, parse_rule_tokens
from pbrtool.lint.engine import FileReport, lint_bytes, severity_at_least
from pbrtool.lint.registry import SEVERITIES
from pbrtool.lint.report import FORMATS, format_json, format_sarif, format_text

__all__ = [
    "LintSettings",
    "LintResult",
    "lint",
    "parse_rules",
    "parse_severities",
    "format_report",
    "save_report",
    "FORMATS",
    "SEVERITIES",
]


@dataclass(frozen=True)
class LintSettings:
    """Command-line settings; None means 'as the project's pyproject.toml says, else the default'."""

    profile: str | None = None  # strict | tolerant
    target: str | None = None  # desktop | mobile
    select: frozenset[str] | None = None  # rule ids (see parse_rules)
    ignore: frozenset[str] | None = None
    severity: dict[str, str] | None = None  # rule id -> level
    fail_on: str | None = None  # error | warning | info | never
    use_config: bool = True  # read [tool.pbrtool.lint]


@dataclass
class LintResult:
    reports: list[FileReport]
    failed: bool  # some finding at or above its file's fail-on level


def parse_rules(tokens: Sequence[str], option: str) -> frozenset[str]:
    """Rule ids named by ids, id prefixes or names (comma-separated allowed); UsageError if unknown."""
    try:
        return parse_rule_tokens([t for v in tokens for t in v.split(",") if t], option)
    except ConfigError as error:
        raise UsageError(str(error).split(": ", 1)[1], option=option) from None


def parse_severities(values: Sequence[str]) -> dict[str, str]:
    """RULE=LEVEL overrides by rule id; UsageError for a bad one."""
    overrides = {}
    for value in values:
        token, sep, level = value.partition("=")
        if not sep or level not in SEVERITIES:
            raise UsageError(
                f"{value!r}: write RULE=LEVEL with LEVEL one of {', '.join(SEVERITIES)}", option="--severity"
            )
        for rule_id in parse_rules([token], "--severity"):
            overrides[rule_id] = level
    return overrides


def _config_for(path: str, settings: LintSettings, cache: dict) -> LintConfig:
    try:
        base = (
            find_project_config(Path.cwd() if path == "-" else Path(path), cache)
            if settings.use_config
            else LintConfig()
        )
    except ConfigError as error:
        raise UsageError(str(error)) from None
    return base.merged(
        profile=settings.profile,
        target=settings.target,
        select=settings.select,
        ignore=settings.ignore,
        severity=settings.severity,
        fail_on=settings.fail_on,
    )


def lint(paths: Sequence[str | Path], settings: LintSettings = LintSettings()) -> LintResult:
    """Lint files (folders: their *.json files, recursively; '-': standard input)."""
    reports, failed, cache = [], False, {}
    for path in collect_json_files([str(p) for p in paths]):
        config = _config_for(path, settings, cache)
        try:
            data = read_input(path)
        except OSError as error:
            raise InputError(f"{path}: cannot read it: {error.strerror}") from None
        report = lint_bytes(path, data, config)
        failed |= any(severity_at_least(f.severity, config.fail_on) for f in report.findings)
        reports.append(report)
    return LintResult(reports, failed)


def format_report(result: LintResult, output_format: str = "text", style: Callable[..., str] | None = None) -> str:
    """The report as text (coloured by `style`, e.g. click.style), JSON or SARIF 2.1.0."""
    if output_format == "json":
        return format_json(result.reports)
    if output_format == "sarif":
        return format_sarif(result.reports)
    return format_text(result.reports, style=style or (lambda text, **_: text))


def save_report(text: str, path: Path) -> None:
    """Write a formatted report to a file, atomically; OutputError if it cannot be written."""
    try:
        write_text_atomic(Path(path), text + "\n")
    except OSError as error:
        raise OutputError(f"{path}: cannot write the report: {error.strerror or error}") from None
