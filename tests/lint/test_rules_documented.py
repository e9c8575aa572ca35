"""Every rule is documented in docs/rules.md with its id, name and default severity."""

from pbrtool.lint import engine  # noqa: F401 - registers every rule
from pbrtool.lint.registry import RULES
from tests.common import ROOT


def test_every_rule_has_its_row():
    rows = {line.split("|")[1].strip(): line for line in (ROOT / "docs" / "rules.md").read_text().splitlines()
            if line.startswith("| PBR")}
    assert set(rows) == set(RULES)
    for rule_id, rule in RULES.items():
        cells = [cell.strip() for cell in rows[rule_id].split("|")[1:-1]]
        assert cells[1] == rule.name, rule_id
        if rule.kind != "schema":
            assert cells[2] == rule.severity, rule_id
