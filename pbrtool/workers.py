"""Worker processes for the loops that use every core: forked (so they share the parent's
imported modules and read-only arrays without copying them), with the signal handling of
workers, not of the command line: Ctrl-C reaches the parent, which stops them."""

from __future__ import annotations

import signal
from contextlib import contextmanager

__all__ = ["fork_pool", "sharing_pool", "shared"]

_SHARED: object = None  # what the workers of sharing_pool read: inherited by fork, never pickled


def _worker_signals() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent gets Ctrl-C and ends the pool
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # the pool ends its workers with SIGTERM: no clean-up to do


def fork_pool(processes: int):
    """A pool of `processes` forked workers (Linux and macOS fork; the parent's state is shared)."""
    import multiprocessing  # lazy: commands that never fork (pbrtool lint of a file) do not load it

    return multiprocessing.get_context("fork").Pool(processes, initializer=_worker_signals)


@contextmanager
def sharing_pool(processes: int, data: object):
    """fork_pool whose workers see `data` as shared(): large read-only inputs (an environment, a
    band's clusters) reach them through the fork, so that tasks carry only indices."""
    global _SHARED
    _SHARED = data
    try:
        with fork_pool(processes) as pool:
            yield pool
    finally:
        _SHARED = None


def shared() -> object:
    """The `data` of the sharing_pool this worker was forked by (in the parent: while it is open)."""
    return _SHARED
