"""How jobs report progress: a factory `progress(label, total)` returning a context manager
that yields `advance(n)`. The command line passes a progress bar; Python callers may pass
nothing."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager as ContextManager
from contextlib import contextmanager

__all__ = ["Progress", "no_progress", "stage"]

Progress = Callable[[str, int], ContextManager[Callable[[int], None]]]


@contextmanager
def no_progress(label: str, total: int) -> Iterator[Callable[[int], None]]:
    yield lambda n: None


def stage(progress: Progress | None, label: str, total: int) -> ContextManager[Callable[[int], None]]:
    """`progress(label, total)`, or a silent one."""
    return (progress or no_progress)(label, total)
