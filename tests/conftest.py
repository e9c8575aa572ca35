"""Fixtures shared by the suite (plain helpers are in tests/common.py)."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture
def here(tmp_path: Path, monkeypatch) -> Path:
    """A fresh folder that is also the current directory, as when a user types a command in it."""
    monkeypatch.chdir(tmp_path)
    return tmp_path
