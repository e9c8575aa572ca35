"""Job: lint material and scene files (and folders of them) into reports."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from pbrtool.errors import InputError, OutputError, UsageError
from pbrtool.io.files import check_output_folder, collect_json_files, gitignore_spec, read_input, write_text_atomic
from pbrtool.jobs.distributed import DEFAULT_TIMEOUT, map_on_cluster
from pbrtool.lint.config import ConfigError, LintConfig, find_project_config, parse_rule_tokens, parse_share
from pbrtool.lint.engine import FileReport, lint_asset, lint_bytes, preload_assets, severity_at_least
from pbrtool.lint.registry import SEVERITIES
from pbrtool.lint.report import FORMATS, format_json, format_sarif, format_text
from pbrtool.workers import fork_pool

__all__ = [
    "check_report_path",
    "LintSettings",
    "LintResult",
    "lint",
    "parse_rules",
    "parse_severities",
    "parse_share",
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
    exclude: tuple[str, ...] = ()  # gitignore-style patterns for files found in folders
    respect_gitignore: bool = True  # folders: leave out what their repository's .gitignore files do
    texel_tolerance: float | None = None  # share of texels a texture rule lets pass
    heatmap: Path | None = None  # folder for the texture rules' overlays (PNG)
    jobs: int = 1  # processes (used from PARALLEL_MIN_FILES files, or any glTF asset)
    scheduler: str | None = None  # an existing Dask cluster's address: lint the files there
    timeout: float = DEFAULT_TIMEOUT  # how long to wait for the scheduler


@dataclass
class LintResult:
    reports: list[FileReport]
    failed: bool  # some finding at or above its file's fail-on level
    skipped: list[tuple[str, str]] = field(default_factory=list)  # (path, why) of files left out
    heatmaps: list[Path] = field(default_factory=list)  # overlays written (lint --heatmap)


def is_pbrtool_output(data: bytes) -> bool:
    """Whether a JSON file is one pbrtool wrote (a manifest, SH coefficients, a lint report): such
    files say so with a top-level "pbrtool" key (no material has one) or, for SARIF, their tool."""
    try:
        document = json.loads(data)
    except (ValueError, UnicodeDecodeError, RecursionError):
        return False
    if not isinstance(document, dict):
        return False
    if "pbrtool" in document:
        return True
    try:
        return document["runs"][0]["tool"]["driver"]["name"] == "pbrtool"
    except (KeyError, IndexError, TypeError):
        return False


def _excluded_by_config(path: str, config: LintConfig) -> bool:
    if not config.exclude or config.source is None:
        return False
    try:
        relative = Path(path).resolve().relative_to(config.source.parent.resolve()).as_posix()
    except ValueError:
        return False
    return gitignore_spec(config.exclude).match_file(relative)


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
        texel_tolerance=settings.texel_tolerance,
        heatmaps=True if settings.heatmap is not None else None,
    )


def _lint_one(path: str, from_folder: bool, settings: LintSettings, cache: dict):
    """(report, None), (None, why it was skipped), or raises InputError: one file's lint."""
    config = _config_for(path, settings, cache)
    if from_folder and _excluded_by_config(path, config):
        return None, f"excluded by {config.source}"
    if path != "-" and Path(path).suffix.lower() in (".gltf", ".glb"):
        return lint_asset(path, config), config.fail_on
    try:
        data = read_input(path)
    except OSError as error:
        raise InputError(f"{path}: cannot read it: {error.strerror}") from None
    if from_folder and is_pbrtool_output(data):
        return None, "written by pbrtool"
    return lint_bytes(path, data, config), config.fail_on


_WORKER_SETTINGS: LintSettings | None = None
PARALLEL_MIN_FILES = 16  # below this many files (and no glTF asset), workers cost more than they save


def _worker_lint(item: tuple[str, bool]):
    """One file in a forked worker: its outcome, or the InputError to raise in order."""
    try:
        return _lint_one(item[0], item[1], _WORKER_SETTINGS, {})
    except InputError as error:
        return error, None


def lint_on_worker(item: tuple[str, str, bool, LintSettings]):
    """One file on a Dask worker (module level: workers import it by name). The file is read at its
    absolute path (a worker's folder is its own) and reported under the path as given."""
    given, absolute, from_folder, settings = item
    try:
        report, detail = _lint_one(absolute, from_folder, settings, {})
    except InputError as error:
        return InputError(str(error).replace(absolute, given)), None
    if report is not None:
        report.path = given
    return report, detail


def _outcomes(found: list, settings: LintSettings):
    """Each file's (report or None or an InputError, fail-on or why skipped), in the files' order:
    in settings.jobs forked workers where there are enough files to pay for them."""
    global _WORKER_SETTINGS
    items = [(f.path, f.from_folder) for f in found]
    if settings.scheduler is not None:
        remote = [(path, path if path == "-" else str(Path(path).resolve()), from_folder, settings)
                  for path, from_folder in items]
        if any(path == "-" for path, _ in items):
            raise UsageError("--scheduler lints files: standard input is read here, not on the cluster",
                             option="--scheduler")
        yield from map_on_cluster(lint_on_worker, remote, settings.scheduler, settings.timeout)
        return
    heavy = any(Path(path).suffix.lower() in (".gltf", ".glb") for path, _ in items)
    if settings.jobs <= 1 or len(items) < 2 or (len(items) < PARALLEL_MIN_FILES and not heavy):
        cache = {}
        for path, from_folder in items:
            yield _lint_one(path, from_folder, settings, cache)
        return
    _WORKER_SETTINGS = settings
    if heavy:
        preload_assets()  # NumPy, OpenImageIO, pygltflib and colour-science once, shared by the workers
    try:
        with fork_pool(min(settings.jobs, len(items))) as pool:
            yield from pool.imap(_worker_lint, items)
    finally:
        _WORKER_SETTINGS = None


def lint(paths: Sequence[str | Path], settings: LintSettings = LintSettings()) -> LintResult:
    """Lint files (folders: their *.json, *.gltf and *.glb files, recursively; '-': standard input).
    With settings.jobs > 1, files are linted in that many processes; the report is the same."""
    result = LintResult([], False)
    found = collect_json_files([str(p) for p in paths], settings.exclude, settings.respect_gitignore)
    for item, (report, detail) in zip(found, _outcomes(found, settings), strict=True):
        if isinstance(report, InputError):
            raise report
        if report is None:
            result.skipped.append((item.path, detail))
            continue
        result.failed |= any(severity_at_least(f.severity, detail) for f in report.findings)
        if settings.heatmap is not None:
            result.heatmaps.extend(_write_heatmaps(report, Path(settings.heatmap), result.heatmaps))
        result.reports.append(report)
    return result


def _write_heatmaps(report: FileReport, folder: Path, written: list[Path]) -> list[Path]:
    """The report's overlays as FOLDER/NAME.png (NAME-2.png, ... where two files share a name)."""
    from pbrtool.io.images import write_png  # lazy: OpenImageIO, only with --heatmap

    out = []
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(f"{folder}: cannot make the heatmap folder: {error.strerror or error}") from None
    for name, image in report.heatmaps:
        target, number = folder / f"{name}.png", 1
        while target in written or target in out:
            number += 1
            target = folder / f"{name}-{number}.png"
        write_png(target, image)
        out.append(target)
    report.heatmaps.clear()  # written: do not keep 4K images for the whole run
    return out


def format_report(result: LintResult, output_format: str = "text",
                  style: Callable[..., str] | None = None, summary: bool = True) -> str:
    """The report as text (coloured by `style`, e.g. click.style; `summary`: the counts line),
    JSON or SARIF 2.1.0."""
    if output_format == "json":
        return format_json(result.reports, result.skipped)
    if output_format == "sarif":
        return format_sarif(result.reports)
    return format_text(result.reports, style=style or (lambda text, **_: text), with_summary=summary)


def check_report_path(path: Path, paths: Sequence[str | Path]) -> None:
    """UsageError if the report would replace a file being linted (named, or inside a folder named),
    or its folder does not exist."""
    check_output_folder(path, "-o")
    target = Path(path).resolve()
    for given in paths:
        if str(given) == "-":
            continue
        resolved = Path(given).resolve()
        if target == resolved or (resolved.is_dir() and target.exists() and resolved in target.parents
                                  and target.suffix == ".json" and not is_pbrtool_output(target.read_bytes())):
            raise UsageError(f"{path} is one of the files being linted; write the report elsewhere", option="-o")


def save_report(text: str, path: Path) -> None:
    """Write a formatted report to a file, atomically; OutputError if it cannot be written."""
    try:
        write_text_atomic(Path(path), text + "\n")
    except OutputError:
        raise
    except OSError as error:
        raise OutputError(f"{path}: cannot write the report: {error.strerror or error}") from None
