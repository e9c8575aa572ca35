"""Worker processes for the loops that use every core: forked (so they share the parent's
imported modules and read-only arrays without copying them), with the signal handling of
workers, not of the command line: Ctrl-C reaches the parent, which stops them.

share_work is for loops whose results are arrays: this process works beside the others, every
process takes the next task as it is free, and results are written into shared memory, so
nothing is pickled and no core waits (the prefilter's tiles, reference blocks). The pools
(fork_pool, sharing_pool) are for tasks whose results are objects (lint reports, DFG rows)."""

from __future__ import annotations

import math
import os
import signal
import sys
from collections.abc import Callable
from contextlib import contextmanager

__all__ = ["usable_cores", "fork_pool", "sharing_pool", "shared", "shared_zeros", "share_work",
           "end_with_the_parent", "write_all", "keep_freed_memory"]


def usable_cores() -> int:
    """The CPUs this process may run on (its affinity: taskset, a container's cpuset), which is
    what --jobs defaults to; os.cpu_count() where the affinity is unknown."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # macOS has no sched_getaffinity
        return os.cpu_count() or 1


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


def shared_zeros(shape: tuple[int, ...], dtype="float64"):
    """A NumPy array of zeros in memory shared with the processes forked after it is made (an
    anonymous shared mapping): what share_work's workers write into it, this process reads."""
    import mmap

    import numpy as np

    dtype = np.dtype(dtype)
    count = math.prod(int(size) for size in shape)
    memory = mmap.mmap(-1, max(count * dtype.itemsize, 1))  # MAP_SHARED | MAP_ANONYMOUS, zeroed
    return np.frombuffer(memory, dtype, count).reshape(shape)


_FAILED = 0xFFFFFFFF  # a worker's record: an exception follows (pickled, to the pipe's end)


def _claim(counter, count: int) -> int | None:
    """The next task no process has taken (None when none is left)."""
    with counter.get_lock():
        index = counter.value
        counter.value = index + 1
    return index if index < count else None


def _work_loop(counter, count: int, work: Callable[[int], None], reply: int, parent: int) -> None:
    """A forked worker of share_work: claim, work, report each index on `reply`; never returns."""
    code = 0
    try:
        _worker_signals()
        end_with_the_parent(parent)
        while (index := _claim(counter, count)) is not None:
            work(index)
            os.write(reply, index.to_bytes(4, "little"))  # 4 bytes: one atomic write
    except BaseException as error:  # noqa: BLE001 - the parent raises it
        code = 1
        try:
            import pickle

            try:
                message = pickle.dumps(error)
            except Exception:  # noqa: BLE001 - an exception that does not pickle: its text
                message = pickle.dumps(RuntimeError(repr(error)))
            write_all(reply, _FAILED.to_bytes(4, "little") + message)
        except BaseException:  # noqa: BLE001 - the parent then does this worker's tasks itself
            pass
    finally:
        os._exit(code)


_PR_SET_PDEATHSIG = 1  # Linux prctl(2)


def end_with_the_parent(parent: int) -> None:
    """Linux: this forked process (a worker, the colour helper) is killed when `parent`, the
    process that forked it, dies, even by SIGKILL; it ends at once if that happened before prctl
    took effect. Elsewhere nothing (the parent's exit handlers stop it)."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes  # lazy: in forked processes only

    try:
        ctypes.CDLL(None).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:
        os._exit(0)


def write_all(fd: int, data: bytes) -> None:
    """All of `data` to a pipe (a write may take only part of it)."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


class _Replies:
    """The workers' pipes, read as their records come: task indices (4 bytes each), or a failure
    record and the pickled exception to the pipe's end."""

    def __init__(self):
        self.pipes: list[int] = []  # read ends not at their end yet
        self.pending: dict[int, bytearray] = {}

    def read(self, timeout: float | None) -> list[int]:
        """Indices the workers finished (waiting up to `timeout` s for one; None: until one comes
        or a pipe ends); raises a worker's exception."""
        import select

        ready, _, _ = select.select(self.pipes, [], [], timeout)
        done = []
        for fd in ready:
            data = os.read(fd, 1 << 16)
            buffer = self.pending.setdefault(fd, bytearray())
            buffer += data
            while len(buffer) >= 4 and int.from_bytes(buffer[:4], "little") != _FAILED:
                done.append(int.from_bytes(buffer[:4], "little"))
                del buffer[:4]
            if not data:  # the worker ended
                self.pipes.remove(fd)
                os.close(fd)
                if buffer[:4] == _FAILED.to_bytes(4, "little"):
                    import pickle

                    raise pickle.loads(bytes(buffer[4:]))
        return done

    def close(self) -> None:
        for fd in self.pipes:
            os.close(fd)
        self.pipes = []


def share_work(count: int, work: Callable[[int], None], jobs: int,
               finished: Callable[[int], None] | None = None) -> None:
    """work(i) for every i in range(count), by this process and jobs - 1 processes forked now,
    each taking the next task no one has taken as it is free, so that no process waits while
    tasks are left and this one works too (a pool's parent only waits). `finished(i)` is called
    here once task i is done, in whatever order tasks end. work() writes its results where this
    process reads them: into shared_zeros() arrays made before the call (a worker's other writes
    stay in the worker). A worker's exception is raised here; the tasks of a worker that died
    are done here. With jobs 1 (or one task, or no fork) every task is done here in order."""
    finished = finished or (lambda index: None)
    jobs = min(jobs, count)
    if jobs <= 1 or not hasattr(os, "fork"):
        for index in range(count):
            work(index)
            finished(index)
        return
    import multiprocessing  # lazy: for its shared counter and lock

    counter = multiprocessing.get_context("fork").Value("q", 0)
    parent = os.getpid()
    replies = _Replies()
    workers: list[int] = []
    done = [False] * count

    def record(indices: list[int]) -> None:
        for index in indices:
            done[index] = True
            finished(index)

    try:
        for _ in range(jobs - 1):
            read, write = os.pipe()
            try:
                pid = os.fork()
            except OSError:  # no process to spare: the ones there are (this one at least) do the work
                os.close(read)
                os.close(write)
                break
            if pid == 0:  # the worker: whatever happens, it never returns into the caller's code
                try:
                    os.close(read)
                    _work_loop(counter, count, work, write, parent)
                finally:
                    os._exit(1)
            os.close(write)
            workers.append(pid)
            replies.pipes.append(read)
        while (index := _claim(counter, count)) is not None:
            work(index)
            record([index])
            record(replies.read(0))
        while replies.pipes:
            record(replies.read(None))
        crashed = False
        while workers:  # every pipe has ended: so has every worker
            _, status = os.waitpid(workers.pop(), 0)
            crashed = crashed or status != 0
        lost = [index for index in range(count) if not done[index]]
        if lost and not crashed:
            raise RuntimeError(f"share_work: {len(lost)} tasks were neither done nor lost with a worker")
        for index in lost:  # the task a worker was killed at (out of memory, kill -9)
            work(index)
            record([index])
    finally:
        replies.close()
        for pid in workers:  # (those not waited for above: stopped, then waited for)
            try:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
            except (ProcessLookupError, ChildProcessError):
                pass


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
