import pytest

from pbrtool.lint.config import ConfigError, LintConfig, find_project_config, parse_rule_tokens
from pbrtool.lint.registry import RULES


def write(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_rules_by_id_prefix_and_name():
    assert parse_rule_tokens(["PBR203"], "x") == {"PBR203"}
    assert parse_rule_tokens(["metallic-not-binary"], "x") == {"PBR203"}
    assert parse_rule_tokens(["pbr20"], "x") == {r for r in RULES if r.startswith("PBR20")}
    with pytest.raises(ConfigError, match="unknown rule 'PBR999'"):
        parse_rule_tokens(["PBR999"], "x")


def test_nearest_pyproject_upwards_wins(tmp_path):
    write(tmp_path / "pyproject.toml", '[tool.pbrtool.lint]\nprofile = "tolerant"\n')
    write(tmp_path / "a" / "pyproject.toml", '[tool.other]\nx = 1\n')  # no table: keep looking
    write(tmp_path / "a" / "b" / "pyproject.toml", '[tool.pbrtool.lint]\nignore = ["PBR203"]\nfail-on = "warning"\n')
    deep = write(tmp_path / "a" / "b" / "c" / "m.json", "{}")
    middle = write(tmp_path / "a" / "m.json", "{}")
    config = find_project_config(deep)
    assert config.ignore == {"PBR203"} and config.fail_on == "warning" and config.profile == "strict"
    assert config.source == tmp_path / "a" / "b" / "pyproject.toml"
    assert find_project_config(middle).profile == "tolerant"


def test_settings_are_validated(tmp_path):
    bad = write(tmp_path / "pyproject.toml", '[tool.pbrtool.lint]\nprofile = "lenient"\n')
    with pytest.raises(ConfigError, match="profile 'lenient'"):
        LintConfig.from_table({"profile": "lenient"}, str(bad))
    with pytest.raises(ConfigError, match="unknown setting"):
        LintConfig.from_table({"selct": ["PBR2"]}, "x")
    with pytest.raises(ConfigError, match="severity 'fatal'"):
        LintConfig.from_table({"severity": {"PBR203": "fatal"}}, "x")


def test_command_line_overrides_merge_over_the_file():
    base = LintConfig.from_table({"severity": {"PBR203": "error"}, "profile": "tolerant"}, "x")
    merged = base.merged(profile=None, severity={"PBR205": "warning"}, fail_on="info")
    assert merged.profile == "tolerant" and merged.fail_on == "info"
    assert merged.severity == {"PBR203": "error", "PBR205": "warning"}


def test_schema_rules_cannot_be_switched_off():
    config = LintConfig(select=frozenset({"PBR203"}), ignore=frozenset({"PBR100"}))
    assert config.enabled(RULES["PBR100"]) and config.enabled(RULES["PBR203"])
    assert not config.enabled(RULES["PBR201"])


def test_a_folder_that_cannot_be_listed_is_collected_to_be_reported(tmp_path, monkeypatch):
    """lint DIR once skipped an unreadable subfolder in silence: it is handed on as an input, and
    reading it says it cannot be listed."""
    import errno
    import os
    from pathlib import Path

    from pbrtool.io.files import collect_json_files, read_input

    (tmp_path / "ok.json").write_text("{}")
    (tmp_path / "locked").mkdir()
    (tmp_path / "locked" / "hidden.json").write_text("{}")
    real = Path.iterdir

    def iterdir(self):
        if self.name == "locked":
            raise PermissionError(errno.EACCES, "Permission denied", str(self))
        return real(self)

    monkeypatch.setattr(Path, "iterdir", iterdir)
    found = [c.path for c in collect_json_files([str(tmp_path)], respect_gitignore=False)]
    assert found == [str(tmp_path / "locked"), str(tmp_path / "ok.json")]
    monkeypatch.setattr(os, "access", lambda path, mode: False)
    with pytest.raises(OSError, match="cannot be listed"):
        read_input(str(tmp_path / "locked"))
