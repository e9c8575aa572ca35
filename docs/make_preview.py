"""Regenerate docs/preview.png: run the README's quick-start commands in a temporary folder
and keep the picture the preview command produces.

Run by hand: python docs/make_preview.py
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def quick_start_commands(readme: Path) -> list[str]:
    """The lines of the first ```sh block after '## Quick start'."""
    text = readme.read_text(encoding="utf-8")
    section = text.split("## Quick start", 1)[1]
    block = section.split("```sh", 1)[1].split("```", 1)[0]
    return [line.strip() for line in block.strip().splitlines() if line.strip() and not line.startswith("#")]


def main() -> None:
    with tempfile.TemporaryDirectory() as folder:
        shutil.copytree(ROOT / "materials", Path(folder) / "materials")
        for command in quick_start_commands(ROOT / "README.md"):
            subprocess.run(command, shell=True, check=True, cwd=folder)
        shutil.copy(Path(folder) / "preview.png", ROOT / "docs" / "preview.png")
    print(f"wrote {ROOT / 'docs' / 'preview.png'}")


if __name__ == "__main__":
    main()
