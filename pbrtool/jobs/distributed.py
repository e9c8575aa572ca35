"""Scene bakes in parallel through Dask: local worker processes or an existing cluster. Results
are byte-identical to a serial run (each scene is one task running the serial code)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from pbrtool.errors import InputError
from pbrtool.jobs.progress import Progress, stage
from pbrtool.lazy import distributed

__all__ = ["map_on_cluster", "bake_distributed", "check_scheduler", "DEFAULT_TIMEOUT"]

DEFAULT_TIMEOUT = 5.0  # seconds to reach a scheduler and hear its handshake
# a Dask comm's first message, the handshake: an 8-byte little-endian length, then msgpack frames that
# name the peer's pickle protocol (distributed.comm.core, Comm.handshake_info)
HANDSHAKE_MARK = b"pickle-protocol"
MAX_HANDSHAKE = 1 << 16

# Dask's workers set MALLOC_TRIM_THRESHOLD_, which also stops glibc adapting its mmap threshold:
# every large NumPy temporary is then mmapped and page-faulted afresh (measured: 4x the system
# time and no speed-up on 2 cores). Keep glibc's defaults, one BLAS thread.
WORKER_ENVIRONMENT = {"OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1, "OPENBLAS_NUM_THREADS": 1}


def _host_port(address: str) -> tuple[str, int]:
    rest = address.split("://", 1)[1] if "://" in address else address
    host, _, port = rest.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InputError(f"{address!r} is not a scheduler address; give tcp://HOST:PORT (e.g. tcp://127.0.0.1:8786)")
    return host.strip("[]"), int(port)


def _handshake_incomplete(data: bytes) -> bool:
    """Whether more of a plausible handshake is to come (a length past MAX_HANDSHAKE is not Dask's)."""
    length = int.from_bytes(data[:8], "little")
    return length <= MAX_HANDSHAKE and len(data) < 8 + length


def check_scheduler(address: str, timeout: float = DEFAULT_TIMEOUT) -> None:
    """InputError unless a Dask scheduler answers at `address` within `timeout` seconds: a refused or
    silent port, or a peer that is not Dask (an HTTP server waits for a request; anything else sends
    something else), is reported before distributed tries it (it waited 400 s on an HTTP port, and read
    a garbage length as 3 EiB to allocate). Only tcp:// is probed; tls:// goes straight to Dask."""
    if address.startswith(("tls://", "ucx://", "inproc://")):
        return
    import socket  # lazy: only --scheduler probes a port (`pbrtool lint` of files does without)

    host, port = _host_port(address)
    try:
        with socket.create_connection((host, port), timeout=timeout) as peer:
            peer.settimeout(timeout)
            data = b""
            while len(data) < 8 or _handshake_incomplete(data):
                chunk = peer.recv(4096)
                if not chunk:
                    break
                data += chunk
    except TimeoutError:
        raise InputError(f"{address}: no Dask scheduler answered within {timeout:g} s (the port is open but "
                         "silent: another kind of server?); check the address, or raise --timeout") from None
    except OSError as problem:
        raise InputError(f"cannot reach the Dask scheduler {address}: {problem.strerror or problem}") from None
    length = int.from_bytes(data[:8], "little") if len(data) >= 8 else 0
    if not 0 < length <= MAX_HANDSHAKE or HANDSHAKE_MARK not in data[8:8 + length]:
        raise InputError(f"{address}: the peer is not a Dask scheduler (it did not send Dask's handshake); "
                         "check the address and port")


def _client(workers: int, scheduler: str | None, timeout: float = DEFAULT_TIMEOUT):
    module, dask = distributed()
    if scheduler is not None:
        check_scheduler(scheduler, timeout)
        client = module.Client(scheduler, timeout=f"{timeout}s")
        try:
            client.wait_for_workers(1, timeout=timeout)
        except (TimeoutError, OSError):
            client.close()
            raise InputError(f"the Dask scheduler {scheduler} has no workers (none joined within {timeout:g} s); "
                             "start some (dask worker ADDRESS), or raise --timeout") from None
        return client, None
    dask.config.set({"distributed.nanny.pre-spawn-environ": WORKER_ENVIRONMENT})
    cluster = module.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None)
    return module.Client(cluster), cluster


def bake_distributed(task: Callable[[str, bool, float | None], dict], paths: Sequence[Path], force: bool,
                     accuracy: float | None, workers: int, scheduler: str | None, progress: Progress | None,
                     done: Callable[[Path, dict | None, str | None], None], timeout: float = DEFAULT_TIMEOUT) -> None:
    """Submit task(path, force, accuracy) per scene (a module-level function: workers import it by
    name; it returns {"error": message} for a scene that fails as users' scenes fail, so the workers
    log no traceback for it); report each with done(path, manifest, error)."""
    module, _ = distributed()
    try:
        client, cluster = _client(workers, scheduler, timeout)
    except OSError as problem:
        raise InputError(f"cannot reach the Dask scheduler {scheduler}: {problem}") from None
    try:
        futures = {client.submit(task, str(path), force, accuracy, pure=False): path for path in paths}
        with stage(progress, "scenes", len(futures)) as advance:
            for future in module.as_completed(futures):
                path = futures[future]
                try:
                    outcome = future.result()
                except Exception as problem:  # noqa: BLE001 - a task's failure is reported; the others go on
                    done(path, None, f"{type(problem).__name__}: {problem}".splitlines()[0])
                else:
                    if set(outcome) == {"error"}:
                        done(path, None, outcome["error"])
                    else:
                        done(path, outcome, None)
                advance(1)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def map_on_cluster(task: Callable, items: Sequence, scheduler: str, timeout: float = DEFAULT_TIMEOUT) -> list:
    """task(item) for each item on an existing Dask cluster, the results in the items' order (a
    module-level function: workers import it by name; they must see the same files)."""
    try:
        client, cluster = _client(0, scheduler, timeout)
    except OSError as problem:
        raise InputError(f"cannot reach the Dask scheduler {scheduler}: {problem}") from None
    try:
        return client.gather([client.submit(task, item, pure=False) for item in items])
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
