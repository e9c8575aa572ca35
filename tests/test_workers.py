"""pbrtool.workers: forked pools that share read-only data, and the allocator setting of computing commands."""

import sys

import pytest

from pbrtool import workers


def _read_shared(index: int) -> int:
    return workers.shared()[index] * 10


def test_a_sharing_pools_workers_read_its_data_and_the_parent_forgets_it():
    data = [3, 1, 4, 1, 5]
    with workers.sharing_pool(2, data) as pool:
        assert workers.shared() is data
        assert pool.map(_read_shared, range(5)) == [30, 10, 40, 10, 50]
    assert workers.shared() is None


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_computing_commands_keep_freed_memory_on_linux():
    """mallopt accepts both settings (it returns 0 for a value out of its range)."""
    from pbrtool.jobs.process import prepare_computing_process

    assert prepare_computing_process() is True
