"""What the command line does as a command starts: the garbage collector paused for the imports
only, and the color-conversion helper that leaves no process behind."""

from __future__ import annotations

import gc
import json
import os
import shutil
from pathlib import Path

import pytest

from pbrtool.cli import main as cli_main
from tests.common import ROOT
from tests.common import run_pbrtool as pbrtool


def test_the_collector_paused_for_the_imports_runs_again_for_the_command(monkeypatch):
    monkeypatch.setattr(cli_main, "_PAUSED_COLLECTION", True)
    frozen = gc.get_freeze_count()
    gc.disable()
    try:
        command = cli_main.main.get_command(None, "lint")
        assert command.name == "lint"
        assert gc.isenabled() and gc.get_freeze_count() >= frozen
    finally:
        gc.enable()
        gc.unfreeze()


def test_a_collector_the_user_disabled_stays_disabled(monkeypatch):
    monkeypatch.setattr(cli_main, "_PAUSED_COLLECTION", False)
    gc.disable()
    try:
        cli_main.main.get_command(None, "lint")
        assert not gc.isenabled()
    finally:
        gc.enable()


def _processes_reading(path: Path) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if str(path).encode() in (entry / "cmdline").read_bytes():
                    found.append(int(entry.name))
            except OSError:  # gone meanwhile
                pass
    return found


@pytest.mark.slow  # a real process
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc to list processes")
def test_show_converts_colors_by_its_helper_and_leaves_no_process(tmp_path):
    """`pbrtool show` of an sRGB material starts the helper (colour-science in another process)
    and prints what colour-science computes; once it has exited, no process of it is left."""
    material = tmp_path / "helped.json"
    shutil.copy(ROOT / "materials" / "gold.json", material)
    done = pbrtool("show", material, "--format", "json", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    shown = json.loads(done.stdout)
    # IEC 61966-2-1: ((c + 0.055) / 1.055)^2.4 above 0.04045
    expected = [((c + 0.055) / 1.055) ** 2.4 for c in (1.0, 0.85, 0.57)]
    assert shown["base_color"] == pytest.approx(expected, rel=1e-12)
    assert _processes_reading(material) == [], "a process of the command outlived it"
    assert os.getpid() not in _processes_reading(material)


@pytest.mark.parametrize(("arguments", "forked"), [
    (["preview", "--jobs", "1", "--help"], False),
    (["preview", "--jobs=1", "--help"], False),
    (["preview", "--jobs", "2", "--help"], True),
    (["preview", "--help"], True),  # every core (two or more here, or the test is skipped)
    (["preview", "--help", "--", "--jobs", "1"], True),  # after --, not an option
    (["lint", "--jobs", "2", "--help"], False),  # lint converts nothing before its work
])
def test_the_helper_is_a_second_process_only_where_a_command_may_use_two(monkeypatch, arguments, forked):
    """The conversion helper is not forked for --jobs 1: the command then uses one core, as asked."""
    from pbrtool.workers import usable_cores

    if usable_cores() < 2:
        pytest.skip("one usable CPU: no helper in any case")
    calls = []
    monkeypatch.setattr(cli_main, "prepare_color_conversions", lambda: calls.append(True))
    monkeypatch.setattr(cli_main, "prepare_computing_process", lambda: True)
    monkeypatch.setattr(cli_main, "_PAUSED_COLLECTION", False)
    cli_main.main.main(args=arguments, prog_name="pbrtool", standalone_mode=False)
    assert calls == ([True] if forked else [])


def test_no_helper_where_one_cpu_is_usable(monkeypatch):
    monkeypatch.setattr(cli_main, "usable_cores", lambda: 1)
    assert cli_main._one_core(["--size", "64"]) and cli_main._one_core([])
    monkeypatch.setattr(cli_main, "usable_cores", lambda: 4)
    assert not cli_main._one_core(["--size", "64"]) and cli_main._one_core(["x.json", "--jobs", "1"])
    assert not cli_main._one_core(["--jobs", "12"]) and not cli_main._one_core(["--jobs"])
