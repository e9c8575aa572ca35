"""Plain file access: reading inputs, collecting material files, atomic writes."""

from __future__ import annotations

import os
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path

from pbrtool.errors import OutputError

__all__ = ["read_input", "collect_json_files", "atomic_path", "write_text_atomic", "output_errors"]


def read_input(path: str) -> bytes:
    """The bytes of a file, or of standard input for '-'."""
    if path == "-":
        return sys.stdin.buffer.read()
    return Path(path).read_bytes()


def collect_json_files(paths: list[str]) -> list[str]:
    """Files as given, directories expanded to their `*.json` files (recursively, sorted)."""
    found: list[str] = []
    for path in paths:
        if path != "-" and Path(path).is_dir():
            found.extend(str(p) for p in sorted(Path(path).rglob("*.json")) if p.is_file())
        else:
            found.append(path)
    return found


@contextmanager
def atomic_path(target: Path):
    """Yield a temporary path beside `target`; on success rename it over `target`, else delete it.

    The temporary name keeps the target's extension, so writers that pick a format by extension
    (OpenImageIO) still work.
    """
    target = Path(target)
    directory = target.parent if str(target.parent) else Path(".")
    handle, temporary = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=target.suffix, dir=directory)
    os.close(handle)
    try:
        yield Path(temporary)
        os.chmod(temporary, 0o666 & ~_umask())  # mkstemp makes 0600; outputs get the usual mode
        os.replace(temporary, target)
    except BaseException:
        try:
            os.unlink(temporary)
        except FileNotFoundError:
            pass
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text_atomic(target: Path, text: str) -> None:
    with atomic_path(target) as temporary:
        temporary.write_text(text, encoding="utf-8")


@contextmanager
def output_errors():
    """Turn an OSError while writing outputs into an OutputError that names the file."""
    try:
        yield
    except OutputError:
        raise
    except OSError as error:
        where = f"{error.filename}: " if error.filename else ""
        raise OutputError(f"{where}cannot write: {error.strerror or error}") from None
