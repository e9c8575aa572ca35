"""Job: set up the process of a command that computes large arrays, before its work starts."""

from __future__ import annotations

from pbrtool.workers import keep_freed_memory

__all__ = ["prepare_computing_process"]


def prepare_computing_process() -> bool:
    """glibc keeps and reuses freed memory (pbrtool.workers.keep_freed_memory); whether it applied."""
    return keep_freed_memory()
