"""Fixtures shared by the suite (plain helpers are in tests/common.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.common import MATERIALS, run_pbrtool


@pytest.fixture
def here(tmp_path: Path, monkeypatch) -> Path:
    """A fresh folder that is also the current directory, as when a user types a command in it."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture
def shell(tmp_path: Path):
    """Run `pbrtool ARGS` as a subprocess in the test's folder: `shell("lint", "f.json")`."""
    return lambda *args, **kw: run_pbrtool(*args, cwd=kw.pop("cwd", tmp_path), **kw)


@pytest.fixture(scope="session")
def materials() -> Path:
    """The repository's materials/ library."""
    return MATERIALS
