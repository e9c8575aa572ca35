"""pbrtool's exceptions: one small hierarchy that library code raises and the command line maps
to exit codes (DESIGN.md, "Command-line contract").

- `InputError`: an input (material, scene, environment, prefiltered file) that cannot be used;
  the command line exits 1 with the message.
- `UsageError`: settings that do not make sense together, or a bad project setting; exit 2.
- `OutputError`: an output that could not be written; exit 1.

Messages say which file, what is wrong and what to do, so they can be shown as they are.
"""

from __future__ import annotations

__all__ = ["PbrtoolError", "InputError", "UsageError", "OutputError"]


class PbrtoolError(Exception):
    """Base of pbrtool's own errors; `exit_code` is what the command line returns for it."""

    exit_code = 1

    @property
    def message(self) -> str:
        return str(self)


class InputError(PbrtoolError, ValueError):
    """An input that cannot be used (exit 1)."""


class UsageError(PbrtoolError, ValueError):
    """Settings that do not make sense, or a bad project setting (exit 2).

    `option` names the command-line option or setting at fault, where there is one."""

    exit_code = 2

    def __init__(self, message: str, option: str | None = None):
        super().__init__(message)
        self.option = option


class OutputError(PbrtoolError, OSError):
    """An output that could not be written (exit 1)."""
