"""Fixtures shared by the suite (plain helpers are in tests/common.py)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

# Bytecode caches, in build/pycache (not beside the sources), even where PYTHONDONTWRITEBYTECODE is
# set: without them each run compiles the 150 test modules again (pytest rewrites their asserts: 8 s
# of the fast lane) and every pbrtool subprocess compiles pbrtool again.
_CACHE = Path(__file__).resolve().parents[1] / "build" / "pycache"
sys.dont_write_bytecode = False
sys.pycache_prefix = str(_CACHE)
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
os.environ["PYTHONPYCACHEPREFIX"] = str(_CACHE)


@pytest.fixture
def here(tmp_path: Path, monkeypatch) -> Path:
    """A fresh folder that is also the current directory, as when a user types a command in it."""
    monkeypatch.chdir(tmp_path)
    return tmp_path
