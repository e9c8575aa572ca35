"""Job: set up the process of a command that computes large arrays, before its work starts."""

from __future__ import annotations

from pbrtool.colour_science import import_conversions_only, start_helper
from pbrtool.workers import keep_freed_memory, usable_cores

__all__ = ["prepare_computing_process", "prepare_color_conversions", "import_conversions_only", "usable_cores"]


def prepare_computing_process() -> bool:
    """glibc keeps and reuses freed memory (pbrtool.workers.keep_freed_memory); whether it applied."""
    return keep_freed_memory()


def prepare_color_conversions() -> bool:
    """Fork the process that imports colour-science meanwhile and makes this one's color
    conversions (pbrtool.colour_science.start_helper); whether it runs."""
    return start_helper()
