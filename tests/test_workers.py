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
