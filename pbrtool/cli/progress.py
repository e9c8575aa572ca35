"""Progress bars on stderr (tqdm), for the commands that show them: in a module of their own, and
tqdm imported only when a bar may show (a terminal, no --quiet), so that `pbrtool lint`, `--help`
and scripted runs do not import it."""

from __future__ import annotations

import shutil
import sys
from contextlib import contextmanager

import click

__all__ = ["progress_factory", "say"]


@contextmanager
def _bar(label: str, total: int):
    from tqdm import tqdm

    size = shutil.get_terminal_size((80, 24))  # a terminal that reports no size (0 x 0): 80 x 24
    with tqdm(total=total, desc=label, file=sys.stderr, leave=False, ncols=size.columns or 80, nrows=size.lines or 24,
              bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}") as bar:
        yield bar.update


@contextmanager
def _silent(label: str, total: int):
    yield lambda n: None


def progress_factory(quiet: bool):
    """A job's progress reporter: a tqdm bar on stderr when it is a terminal and not --quiet."""
    return _silent if quiet or not sys.stderr.isatty() else _bar


def say(message: str, quiet: bool = False, err: bool = False) -> None:
    """A line of output that does not run into a progress bar (tqdm.write while bars may show)."""
    if quiet:
        return
    if sys.stderr.isatty():
        from tqdm import tqdm

        tqdm.write(message, file=sys.stderr if err else sys.stdout)
    else:
        click.echo(message, err=err)
