"""A scene bake's manifest (manifest.json in the output folder): every output with its
parameters, reason, content key, sha256, time and measured error. Written by scene bakes, read
by the next bake (what is up to date) and by `pbrtool lint` on scenes (what was computed).
"""

from __future__ import annotations

import json
from pathlib import Path

from pbrtool.io.files import read_input, write_text_atomic

__all__ = ["MANIFEST", "read_manifest", "write_manifest"]

MANIFEST = "manifest.json"


def read_manifest(folder: Path) -> dict | None:
    """The manifest of an output folder, or None where there is none or it cannot be used."""
    try:
        manifest = json.loads(read_input(str(Path(folder) / MANIFEST)).decode("utf-8"))
    except (OSError, ValueError, RecursionError):  # missing, a folder, not JSON, nested past Python's limit
        return None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("outputs"), list):
        return None
    return manifest


def write_manifest(folder: Path, manifest: dict) -> Path:
    """Write the manifest atomically; return its path."""
    path = Path(folder) / MANIFEST
    write_text_atomic(path, json.dumps(manifest, indent=2) + "\n")
    return path
