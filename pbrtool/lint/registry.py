"""The rule registry: every rule's stable id, name, default severity and check."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

__all__ = ["SEVERITIES", "Rule", "Hit", "Context", "RULES", "rule", "schema_rule", "find_rule"]

SEVERITIES = ("info", "warning", "error")  # in increasing order


@dataclass(frozen=True)
class Hit:
    """What a check reports: where (JSON pointer), what, and how to fix it."""

    pointer: str
    message: str
    fix: str


@dataclass(frozen=True)
class Context:
    """Settings a check may depend on."""

    profile: str = "strict"  # or "tolerant"
    target: str = "desktop"  # or "mobile": the renderer's roughness clamp


@dataclass(frozen=True)
class Rule:
    id: str
    name: str
    severity: str
    summary: str
    check: Callable[..., Iterable[Hit]] | None = None  # None for schema rules
    kind: str = "material"  # "schema" (a file that cannot be used), "material", "texel" (texture statistics)

    @property
    def is_schema(self) -> bool:
        return self.kind == "schema"


RULES: dict[str, Rule] = {}


def _register(item: Rule) -> Rule:
    if item.id in RULES or any(r.name == item.name for r in RULES.values()):
        raise ValueError(f"rule {item.id} {item.name} registered twice")
    RULES[item.id] = item
    return item


def schema_rule(rule_id: str, name: str, summary: str) -> Rule:
    """Register a schema rule: an impossible value, always an error, never ignored."""
    return _register(Rule(rule_id, name, "error", summary, kind="schema"))


def rule(rule_id: str, name: str, severity: str, summary: str, kind: str = "material"):
    """Decorator registering a lint check `check(material, context) -> Iterable[Hit]` (kind
    "material"), or `check(statistics, context)` over a material's texels (kind "texel")."""

    def wrap(check):
        _register(Rule(rule_id, name, severity, summary, check, kind))
        return check

    return wrap


def find_rule(token: str) -> list[Rule]:
    """Rules named by an id ('PBR203'), an id prefix ('PBR2') or a name ('metallic-not-binary')."""
    token = token.strip()
    by_name = [r for r in RULES.values() if r.name == token.lower()]
    if by_name:
        return by_name
    return [r for r in RULES.values() if r.id.startswith(token.upper())] if token else []
