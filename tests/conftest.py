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

# One BLAS thread a process, as the command line sets it (pbrtool.cli.main) before NumPy loads:
# in-process tests then compute as `pbrtool` and its Dask workers do. OpenBLAS's sums for some
# matrix shapes depend on its thread count (a [1000, 524] x [524, 4] float32 product differs in
# the last bits between 1 and 2 threads), so a bake in this process with two BLAS threads and one
# on a Dask worker with one would differ by rounding (test_parallel_bake_through_dask_matches_serial).
if "numpy" in sys.modules:
    raise RuntimeError("tests/conftest.py must run before NumPy is imported, to pin its BLAS threads")
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_variable] = "1"


@pytest.fixture
def here(tmp_path: Path, monkeypatch) -> Path:
    """A fresh folder that is also the current directory, as when a user types a command in it."""
    monkeypatch.chdir(tmp_path)
    return tmp_path
