"""Worker processes for the loops that use every core: forked (so they share the parent's
imported modules and read-only arrays without copying them), with the signal handling of
workers, not of the command line: Ctrl-C reaches the parent, which stops them."""

from __future__ import annotations

import signal
import sys
from contextlib import contextmanager

__all__ = ["fork_pool", "sharing_pool", "shared", "keep_freed_memory"]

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


# glibc's mallopt parameters (malloc.h)
_M_TOP_PAD, _M_MMAP_THRESHOLD = -2, -3
MMAP_THRESHOLD = 32 << 20  # glibc's largest: arrays up to this size come from the heap, not from mmap
TOP_PAD = 256 << 20  # free memory the heap keeps when it shrinks


def keep_freed_memory() -> bool:
    """Make glibc keep and reuse freed memory (up to TOP_PAD) rather than unmap it: NumPy's large
    temporaries are otherwise page-faulted in afresh each time, which measured as much system
    time as arithmetic on a virtual machine (bake-dfg: 0.9 s of system time of 2.5 s; 0.1 s with
    this). Forked workers inherit it. Returns whether it applied (not on other C libraries)."""
    if not sys.platform.startswith("linux"):
        return False
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt  # the C library the interpreter runs on
    except (OSError, AttributeError):
        return False
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(mallopt(_M_TOP_PAD, TOP_PAD))
