"""pbrtool.workers: forked pools that share read-only data, and the allocator setting of computing commands."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from pbrtool import workers


def _read_shared(index: int) -> int:
    return workers.shared()[index] * 10


def _worker_handlers(_: int = 0) -> tuple[bool, bool]:
    """(SIGINT ignored, SIGTERM at its default) in the process that runs this."""
    return signal.getsignal(signal.SIGINT) == signal.SIG_IGN, signal.getsignal(signal.SIGTERM) == signal.SIG_DFL


def test_workers_leave_ctrl_c_to_the_parent_and_end_at_sigterm():
    """A pool's workers and share_work's ignore SIGINT (Ctrl-C reaches the whole process group:
    the parent alone handles it and stops them) and end at SIGTERM with no clean-up; this
    process's own handlers are left as they were. (This process takes Ctrl-C and ignores SIGTERM
    meanwhile, so that workers that inherited its handlers would show: a shell's background job
    starts with SIGINT ignored.)"""
    before = signal.signal(signal.SIGINT, signal.default_int_handler), signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        with workers.fork_pool(1) as pool:
            assert pool.apply(_worker_handlers) == (True, True)
        parent = os.getpid()
        seen = workers.shared_zeros((16, 2), np.int64)

        def note(index: int) -> None:
            if os.getpid() != parent:
                seen[index] = [1 + int(flag) for flag in _worker_handlers()]
            else:
                time.sleep(0.05)  # leave tasks to the worker

        workers.share_work(16, note, 2)
        by_worker = seen[seen[:, 0] > 0]
        assert len(by_worker) > 0 and (by_worker == 2).all()
        assert _worker_handlers() == (False, False)
    finally:
        signal.signal(signal.SIGINT, before[0])
        signal.signal(signal.SIGTERM, before[1])


def test_a_sharing_pools_workers_read_its_data_and_the_parent_forgets_it():
    data = [3, 1, 4, 1, 5]
    with workers.sharing_pool(2, data) as pool:
        assert workers.shared() is data
        assert pool.map(_read_shared, range(5)) == [30, 10, 40, 10, 50]
    assert workers.shared() is None


def test_shared_zeros_are_zeros_that_a_forked_process_writes_for_this_one():
    values = workers.shared_zeros((3, 4), np.float32)
    assert values.shape == (3, 4) and values.dtype == np.float32 and not values.any()
    pid = os.fork()
    if pid == 0:  # the child writes and leaves at once
        values[1, 2] = 7.5
        os._exit(0)
    os.waitpid(pid, 0)
    assert values[1, 2] == 7.5 and values.sum() == 7.5
    assert workers.shared_zeros((0, 3)).shape == (0, 3)  # an empty one too


def _gone(pid: int) -> bool:
    """Whether a process no longer exists (ended and waited for)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def _share(count: int, jobs: int, work=None, pause: float = 0.0):
    """share_work over `count` tasks that each write index + 1 and their process's pid into shared
    arrays; (values, pids, the indices finished() was given, in order)."""
    values = workers.shared_zeros((count,))
    pids = workers.shared_zeros((count,), np.int64)
    finished = []

    def task(index: int) -> None:
        if work is not None:
            work(index)
        time.sleep(pause)
        values[index] = index + 1
        pids[index] = os.getpid()

    workers.share_work(count, task, jobs, finished.append)
    return values, pids, finished


@pytest.mark.parametrize("jobs", [1, 2, 3])
def test_share_work_does_every_task_once_and_says_so_here(jobs):
    """Every task's result reaches this process (through the shared arrays), and finished() is
    called here once a task, for all of them, whatever the number of processes."""
    values, pids, finished = _share(40, jobs, pause=0.005)
    assert values.tolist() == list(range(1, 41))
    assert sorted(finished) == list(range(40))
    assert os.getpid() in set(pids.tolist())  # this process works too
    assert len(set(pids.tolist())) <= jobs
    if jobs == 1:
        assert finished == list(range(40))  # in order, here


def test_share_work_uses_the_other_processes_and_leaves_none_behind():
    """With 3 jobs and tasks that take a while, 3 processes take tasks; all of them end with the call."""
    values, pids, _ = _share(30, 3, pause=0.02)
    assert len(set(pids.tolist())) == 3 and values.all()
    assert all(_gone(pid) for pid in set(pids.tolist()) - {os.getpid()})


def test_a_workers_exception_is_raised_here():
    parent = os.getpid()

    def fail_in_a_worker(index: int) -> None:
        if os.getpid() != parent:
            raise ValueError(f"task {index} failed")

    with pytest.raises(ValueError, match=r"task \d+ failed"):
        _share(20, 2, fail_in_a_worker, pause=0.02)


def test_the_tasks_of_a_worker_that_died_are_done_here():
    """A worker killed outright (out of memory, kill -9) takes its task with it: this process
    does it, and every result is in."""
    parent = os.getpid()

    def die_in_a_worker(index: int) -> None:
        if os.getpid() != parent:
            os.kill(os.getpid(), signal.SIGKILL)

    values, pids, finished = _share(20, 2, die_in_a_worker, pause=0.01)
    assert values.tolist() == list(range(1, 21)) and sorted(finished) == list(range(20))
    assert set(pids.tolist()) == {parent}


def test_an_interrupt_here_ends_the_workers():
    """Ctrl-C in this process (a KeyboardInterrupt in its own task) stops the call and its workers."""
    parent = os.getpid()
    pids = workers.shared_zeros((50,), np.int64)

    def task(index: int) -> None:
        pids[index] = os.getpid()
        time.sleep(0.02)
        if os.getpid() == parent and index > 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        workers.share_work(50, task, 3)
    others = set(pids.tolist()) - {0, parent}
    assert others and all(_gone(pid) for pid in others)
    assert not pids.all()  # stopped before the end


def test_without_fork_or_with_a_fork_refused_every_task_is_done_here(monkeypatch):
    """No fork (another system) or no process to spare (fork fails: EAGAIN): this process does
    every task, and the pipe of the refused fork is closed (no descriptor left open)."""
    def refused():
        raise BlockingIOError(11, "Resource temporarily unavailable")

    before = len(os.listdir("/proc/self/fd")) if os.path.isdir("/proc/self/fd") else None
    monkeypatch.setattr(os, "fork", refused)
    values, pids, finished = _share(12, 3)
    assert values.tolist() == list(range(1, 13)) and set(pids.tolist()) == {os.getpid()}
    if before is not None:
        assert len(os.listdir("/proc/self/fd")) == before
    monkeypatch.delattr(os, "fork")
    values, pids, finished = _share(12, 3)
    assert values.tolist() == list(range(1, 13)) and finished == list(range(12))


def test_only_the_calling_process_returns_from_share_work(tmp_path):
    """In a fresh interpreter: after share_work, one process goes on (the caller), and the
    workers have ended without running the caller's code (which prints a line here)."""
    code = ("import os\nfrom pbrtool import workers\nparent = os.getpid()\n"
            "import time\nworkers.share_work(8, lambda i: time.sleep(0.01), 2)\n"
            "print('returned', os.getpid() == parent, flush=True)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == ["returned True"]


def test_replies_are_read_record_by_record_from_each_pipe_and_a_failure_raised_at_its_end():
    """The workers' pipes as the parent reads them: a lone 4-byte record is a finished task; a
    failure record's pickled exception may come in pieces, with another pipe's records between,
    and is raised as itself once its pipe ends."""
    import pickle

    replies = workers._Replies()
    (a_read, a_write), (b_read, b_write) = os.pipe(), os.pipe()
    replies.pipes += [a_read, b_read]
    try:
        os.write(a_write, (7).to_bytes(4, "little"))
        assert replies.read(5.0) == [7]
        failure = workers._FAILED.to_bytes(4, "little") + pickle.dumps(ValueError("task 9 failed"))
        os.write(a_write, failure[:10])
        os.write(b_write, (3).to_bytes(4, "little") + (4).to_bytes(4, "little"))
        got = []
        while len(got) < 2:
            got += replies.read(5.0)
        assert got == [3, 4]
        os.write(a_write, failure[10:])
        os.close(a_write)
        with pytest.raises(ValueError, match="task 9 failed"):
            while True:
                replies.read(5.0)
        os.close(b_write)
        assert replies.read(5.0) == [] and replies.pipes == []  # b's end: no more pipes
    finally:
        replies.close()


def test_usable_cores_is_the_affinity_mask_or_the_cpu_count(monkeypatch):
    """taskset or a container's cpuset narrows it (one CPU: 1); without an affinity call (macOS)
    it is the CPU count, or 1 where even that is unknown."""
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {3}, raising=False)
    assert workers.usable_cores() == 1
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 2, 5}, raising=False)
    assert workers.usable_cores() == 3
    monkeypatch.delattr(os, "sched_getaffinity", raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 6)
    assert workers.usable_cores() == 6
    monkeypatch.setattr(os, "cpu_count", lambda: None)
    assert workers.usable_cores() == 1


def test_claims_give_each_task_once_in_order_then_none():
    import multiprocessing

    counter = multiprocessing.get_context("fork").Value("q", 0)
    assert [workers._claim(counter, 4) for _ in range(6)] == [0, 1, 2, 3, None, None]


def test_a_fork_pool_has_the_processes_asked_for_forked():
    """Forked (the workers see what this process set after its imports), as many as asked."""
    with workers.sharing_pool(3, "set after import") as pool:
        assert pool._processes == 3
        assert pool.apply(workers.shared) == "set after import"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_computing_commands_keep_freed_memory_on_linux():
    """mallopt accepts both settings (it returns 0 for a value out of its range)."""
    from pbrtool.jobs.process import prepare_computing_process

    assert prepare_computing_process() is True


@pytest.mark.parametrize("jobs", [1, 3])
def test_openimageio_reads_and_writes_on_as_many_threads_as_jobs(tmp_path, jobs):
    """OpenImageIO and OpenEXR's decompression use every core unless told: `--jobs 1` would read
    on two. The prefilter and preview jobs set both to their job count."""
    import OpenImageIO as oiio  # noqa: PLC0415 - only this test needs it

    from pbrtool.jobs.prefilter import PrefilterSettings, prefilter  # noqa: PLC0415
    from pbrtool.jobs.preview import PreviewOptions, preview  # noqa: PLC0415
    from tests.common import DATA  # noqa: PLC0415

    before = oiio.get_int_attribute("threads"), oiio.get_int_attribute("exr_threads")
    try:
        oiio.attribute("threads", 7)
        oiio.attribute("exr_threads", 7)
        prefilter(DATA / "OrientationLatLong.exr",
                  PrefilterSettings(size=8, levels=2, jobs=jobs, output=tmp_path / "p.exr"))
        assert (oiio.get_int_attribute("threads"), oiio.get_int_attribute("exr_threads")) == (jobs, jobs)
        oiio.attribute("threads", 7)
        oiio.attribute("exr_threads", 7)
        preview(PreviewOptions(size=16, jobs=jobs, output=tmp_path / "s.exr"))
        assert (oiio.get_int_attribute("threads"), oiio.get_int_attribute("exr_threads")) == (jobs, jobs)
    finally:
        oiio.attribute("threads", before[0])
        oiio.attribute("exr_threads", before[1])
