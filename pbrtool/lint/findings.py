"""What lint reports: findings, per file."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

__all__ = ["Finding", "FileReport"]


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
    counts: dict | None = None  # texel rules: texels, covered, share, region [x0, y0, x1, y1]

    def to_dict(self) -> dict:
        return {k: v for k, v in asdict(self).items() if v is not None or k != "counts"}


@dataclass
class FileReport:
    path: str
    findings: list[Finding] = field(default_factory=list)
    heatmaps: list = field(default_factory=list)  # (name, uint8 [H, W, 3]) when asked for

    def count(self, severity: str) -> int:
        return sum(1 for f in self.findings if f.severity == severity)
