"""Lint settings: profile, rule selection, severity overrides, from pyproject.toml and the CLI.

Settings come from the `[tool.pbrtool.lint]` table of the nearest `pyproject.toml` found upwards
from each linted file (as ruff does); command-line options override it.

    [tool.pbrtool.lint]
    profile = "tolerant"            # or "strict" (default)
    target = "mobile"               # roughness clamp 0.089 (default "desktop", 0.045)
    select = ["PBR2"]               # rule ids, id prefixes or names; default: all
    ignore = ["metallic-not-binary"]
    fail-on = "warning"             # error (default), warning, info, never
    severity = { PBR205 = "warning" }
    exclude = ["out/", "*_sh.json"]  # gitignore-style, relative to this file's folder
    texel-tolerance = "2%"          # share of texels a texture rule allows (default 1 %)
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from pbrtool.errors import UsageError
from pbrtool.lint import rules as _rules  # noqa: F401  (registers the material rules)
from pbrtool.lint import scene_rules as _scene_rules  # noqa: F401  (and the scene rules)
from pbrtool.lint import texel_rules as _texel_rules  # noqa: F401  (and the asset rules)
from pbrtool.lint.registry import RULES, SEVERITIES, Rule, find_rule

__all__ = ["LintConfig", "ConfigError", "find_project_config", "parse_rule_tokens", "parse_share", "FAIL_ON"]

FAIL_ON = (*SEVERITIES, "never")
PROFILES = ("strict", "tolerant")
TARGETS = ("desktop", "mobile")
_KEYS = {"profile", "target", "select", "ignore", "fail-on", "severity", "exclude", "texel-tolerance"}
DEFAULT_TEXEL_TOLERANCE = 0.01


def parse_share(value, where: str) -> float:
    """A share of texels: "2%", 2 % written as 0.02, in [0, 1]; ConfigError otherwise."""
    text = str(value).strip()
    try:
        share = float(text[:-1]) / 100.0 if text.endswith("%") else float(text)
    except ValueError:
        share = float("nan")
    if isinstance(value, bool) or not 0.0 <= share <= 1.0:
        raise ConfigError(f"{where}: texel tolerance {value!r} is not a share: write e.g. \"1%\" or 0.01")
    return share


class ConfigError(UsageError):
    """A setting that does not make sense (unknown rule, severity, profile)."""


def parse_rule_tokens(tokens, where: str) -> frozenset[str]:
    """Rule ids named by ids, id prefixes or names; unknown ones are a ConfigError."""
    ids = set()
    for token in tokens:
        found = find_rule(str(token))
        if not found:
            known = ", ".join(f"{r.id} ({r.name})" for r in RULES.values() if not r.is_schema)
            raise ConfigError(f"{where}: unknown rule {token!r}; known rules: {known}")
        ids.update(r.id for r in found)
    return frozenset(ids)


def _severity(value, where: str) -> str:
    if value not in SEVERITIES:
        raise ConfigError(f"{where}: severity {value!r} is not one of {', '.join(SEVERITIES)}")
    return value


@dataclass(frozen=True)
class LintConfig:
    profile: str = "strict"
    target: str = "desktop"
    select: frozenset[str] | None = None  # None: every rule
    ignore: frozenset[str] = frozenset()
    fail_on: str = "error"
    severity: dict[str, str] = field(default_factory=dict)
    exclude: tuple[str, ...] = ()  # gitignore-style patterns, relative to the pyproject.toml's folder
    source: Path | None = None  # the pyproject.toml it came from
    texel_tolerance: float = DEFAULT_TEXEL_TOLERANCE  # share of covered texels a texel rule lets pass
    heatmaps: bool = False  # keep the texel rules' overlays in the reports (lint --heatmap)

    def enabled(self, item: Rule) -> bool:
        if item.is_schema:
            return True  # a file that cannot be used is always reported
        if self.select is not None and item.id not in self.select:
            return False
        return item.id not in self.ignore

    def severity_of(self, item: Rule) -> str:
        return self.severity.get(item.id, item.severity)

    def merged(self, **overrides) -> LintConfig:
        """This config with command-line overrides (None means 'not given')."""
        changes = {k: v for k, v in overrides.items() if v is not None}
        if "severity" in changes:
            changes["severity"] = {**self.severity, **changes["severity"]}
        return replace(self, **changes)

    @classmethod
    def from_table(cls, table: dict, where: str) -> LintConfig:
        unknown = set(table) - _KEYS
        if unknown:
            raise ConfigError(f"{where}: unknown setting(s) {sorted(unknown)}; known: {sorted(_KEYS)}")
        profile = table.get("profile", "strict")
        if profile not in PROFILES:
            raise ConfigError(f"{where}: profile {profile!r} is not one of {', '.join(PROFILES)}")
        target = table.get("target", "desktop")
        if target not in TARGETS:
            raise ConfigError(f"{where}: target {target!r} is not one of {', '.join(TARGETS)}")
        fail_on = table.get("fail-on", "error")
        if fail_on not in FAIL_ON:
            raise ConfigError(f"{where}: fail-on {fail_on!r} is not one of {', '.join(FAIL_ON)}")
        select = table.get("select")
        severity = {}
        for token, level in dict(table.get("severity", {})).items():
            for rule_id in parse_rule_tokens([token], where):
                severity[rule_id] = _severity(level, where)
        exclude = table.get("exclude", [])
        if not isinstance(exclude, list) or not all(isinstance(p, str) for p in exclude):
            raise ConfigError(f"{where}: exclude must be a list of patterns, e.g. exclude = [\"out/\"]")
        return cls(
            texel_tolerance=parse_share(table.get("texel-tolerance", DEFAULT_TEXEL_TOLERANCE), where),
            exclude=tuple(exclude),
            profile=profile,
            target=target,
            select=None if select is None else parse_rule_tokens(select, where),
            ignore=parse_rule_tokens(table.get("ignore", []), where),
            fail_on=fail_on,
            severity=severity,
        )


def _read_table(candidate: Path) -> LintConfig | None:
    try:
        with candidate.open("rb") as stream:
            data = tomllib.load(stream)
    except (OSError, tomllib.TOMLDecodeError) as error:
        raise ConfigError(f"{candidate}: cannot read it as TOML: {error}") from None
    table = data.get("tool", {}).get("pbrtool", {}).get("lint")
    if table is None:
        return None
    return replace(LintConfig.from_table(table, f"{candidate} [tool.pbrtool.lint]"), source=candidate)


def find_project_config(path: Path, cache: dict | None = None) -> LintConfig:
    """The settings for a file: the nearest pyproject.toml with [tool.pbrtool.lint], or defaults.

    `cache` (directory -> config) saves re-reading when many files share folders.
    """
    cache = {} if cache is None else cache
    start = path.resolve()
    directory = start if start.is_dir() else start.parent
    visited = []
    found = None
    while True:
        if directory in cache:
            found = cache[directory]
            break
        visited.append(directory)
        candidate = directory / "pyproject.toml"
        if candidate.is_file():
            found = _read_table(candidate)
            if found is not None:
                break
        if directory.parent == directory:
            break
        directory = directory.parent
    for seen in visited:
        cache[seen] = found
    return found or LintConfig()
