"""A progress bar on stderr, shown only when stderr is a terminal and --quiet is not given."""

from __future__ import annotations

import sys
from contextlib import contextmanager

import click


@contextmanager
def progress_bar(total: int, label: str, quiet: bool):
    """Yield an `advance(n)` callable."""
    if quiet or not sys.stderr.isatty():
        yield lambda n: None
        return
    with click.progressbar(length=total, label=label, file=sys.stderr) as bar:
        yield bar.update
