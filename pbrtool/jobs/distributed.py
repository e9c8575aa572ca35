"""Scene bakes in parallel through Dask: local worker processes or an existing cluster. Results
are byte-identical to a serial run (each scene is one task running the serial code)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from pbrtool.errors import InputError
from pbrtool.jobs.progress import Progress, stage
from pbrtool.lazy import distributed

__all__ = ["bake_distributed"]

# Dask's workers set MALLOC_TRIM_THRESHOLD_, which also stops glibc adapting its mmap threshold:
# every large NumPy temporary is then mmapped and page-faulted afresh (measured: 4x the system
# time and no speed-up on 2 cores). Keep glibc's defaults, one BLAS thread.
WORKER_ENVIRONMENT = {"OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1, "OPENBLAS_NUM_THREADS": 1}


def _client(workers: int, scheduler: str | None):
    module, dask = distributed()
    if scheduler is not None:
        return module.Client(scheduler, timeout="20s"), None
    dask.config.set({"distributed.nanny.pre-spawn-environ": WORKER_ENVIRONMENT})
    cluster = module.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None)
    return module.Client(cluster), cluster


def bake_distributed(task: Callable[[str, bool, float | None], dict], paths: Sequence[Path], force: bool,
                     accuracy: float | None, workers: int, scheduler: str | None, progress: Progress | None,
                     done: Callable[[Path, dict | None, str | None], None]) -> None:
    """Submit task(path, force, accuracy) per scene (a module-level function: workers import it by
    name); report each with done(path, manifest, error)."""
    module, _ = distributed()
    try:
        client, cluster = _client(workers, scheduler)
    except OSError as problem:
        raise InputError(f"cannot reach the Dask scheduler {scheduler}: {problem}") from None
    try:
        futures = {client.submit(task, str(path), force, accuracy, pure=False): path for path in paths}
        with stage(progress, "scenes", len(futures)) as advance:
            for future in module.as_completed(futures):
                path = futures[future]
                try:
                    done(path, future.result(), None)
                except Exception as problem:  # noqa: BLE001 - a task's failure is reported; the others go on
                    done(path, None, str(problem))
                advance(1)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
