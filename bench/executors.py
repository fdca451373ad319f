"""Where `bench` maps its work: the executor seam.

Every parallel map of the harness (shape generation, classical maps, trainings of learned
units, mesh-major evaluation, perturbations) goes through `parallel_imap` (here), which
hands it to the active executor. Methods, metrics and reports never know which one runs them.

- `LocalExecutor` (default, `--executor local`): a process pool on this machine, `--jobs`
  processes, one BLAS thread each (`bench.workers`).
- `RayExecutor` (`--executor ray`): Ray tasks. Items are cut into chunks (about four per CPU
  of the cluster, or the caller's chunk size), each chunk one task asking for one CPU, or for
  a learned unit's GPUs when it trains on CUDA (`resources={"gpu": True}`: `--gpus-per-unit`,
  default 1; fractions share a GPU). Every
  `Sample` or sample record in an item is put into Ray's object store once per executor and
  passed by reference, so a mesh (or a record that holds one) travels to the cluster once, not
  once per task. A task whose worker
  process dies is retried (`MAX_RETRIES`, Ray's task retries); an exception inside a task is
  not retried and fails the map as locally. `ray.init` starts a local instance (`num_cpus`
  = `--jobs`) unless `--ray-address` names a cluster (`auto`, `ray://host:port`).

The run folder stays the single source of truth: tasks write maps and checkpoints to it as
they do locally, and only the driver writes units and results.csv, so both executors give
the same results.csv. On a cluster the run folder and the geometry cache must be on storage
every node sees.
"""
from __future__ import annotations

import logging
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

from bench import workers
from bench.progress import progress

MAX_RETRIES = 3
CONNECT_TIMEOUT_S = 3.0


def _answers(address: str) -> bool:
    """Whether a TCP connection to a Ray address ("host:port" or "ray://host:port") opens
    (ray.init itself keeps retrying an address that does not answer)."""
    import socket

    host, _, port = address.removeprefix("ray://").rpartition(":")
    try:
        with socket.create_connection((host or "127.0.0.1", int(port)), timeout=CONNECT_TIMEOUT_S):
            return True
    except (OSError, ValueError):
        return False


class ExecutorError(RuntimeError):
    """The executor cannot start (Ray missing, a cluster address that does not answer)."""


class LocalExecutor:
    name = "local"

    def imap(self, fn, items: Sequence, *, jobs: int, desc: str, chunksize: int | None = None,
             resources: dict | None = None) -> Iterator:
        return workers.local_imap(fn, items, jobs=jobs, desc=desc, chunksize=chunksize)


class _Stored:
    """An object-store reference standing in for a Sample inside a task's item."""

    __slots__ = ("ref",)

    def __init__(self, ref) -> None:
        self.ref = ref


def _resolve(value):
    import ray

    if isinstance(value, _Stored):
        return ray.get(value.ref)
    if isinstance(value, tuple):
        return tuple(_resolve(v) for v in value)
    if isinstance(value, list) and value and isinstance(value[0], _Stored):
        return ray.get([v.ref for v in value])
    return value


def _run_chunk(fn, chunk: list) -> list:
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        return [fn(_resolve(item)) for item in chunk]


class RayExecutor:
    """Ray tasks (module docstring). `address`: None starts a local instance."""

    name = "ray"

    def __init__(self, address: str | None = None, *, num_cpus: int | None = None, gpus_per_unit: float = 1.0) -> None:
        try:
            import ray
        except ImportError:
            raise ExecutorError("--executor ray needs Ray: pip install 'schelling-bench[distributed]' "
                                "(or pip install ray)") from None
        self._ray = ray
        if not ray.is_initialized():
            if address not in (None, "auto") and not _answers(address):
                raise ExecutorError(f"--ray-address {address}: cannot join the Ray cluster (nothing answers there "
                                    f"within {CONNECT_TIMEOUT_S:g} s)")
            try:
                ray.init(address=address, num_cpus=None if address else num_cpus, include_dashboard=False,
                         logging_level=logging.ERROR, log_to_driver=False)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise ExecutorError(f"--ray-address {address}: cannot join the Ray cluster "
                                    f"({str(exc).splitlines()[0]})") from None
        self._remote = ray.remote(max_retries=MAX_RETRIES, retry_exceptions=False)(_run_chunk)
        self.gpus_per_unit = float(gpus_per_unit)
        self._stored: dict[int, tuple[object, _Stored]] = {}

    def cpus(self) -> int:
        return max(1, int(self._ray.cluster_resources().get("CPU", 1)))

    def _store(self, value):
        from shapes.sample import Sample
        from shapes.sample_record import SampleRecord

        if isinstance(value, (Sample, SampleRecord)):
            hit = self._stored.get(id(value))
            if hit is None:
                hit = self._stored[id(value)] = (value, _Stored(self._ray.put(value)))
            return hit[1]
        if isinstance(value, tuple):
            return tuple(self._store(v) for v in value)
        if isinstance(value, list) and value and all(isinstance(v, (Sample, SampleRecord)) for v in value):
            return [self._store(v) for v in value]
        return value

    def imap(self, fn, items: Sequence, *, jobs: int, desc: str, chunksize: int | None = None,
             resources: dict | None = None) -> Iterator:
        items = list(items)
        if not items:
            return
        size = chunksize or max(1, len(items) // (4 * self.cpus()))
        options: dict[str, float] = {"num_cpus": 1}
        if (resources or {}).get("gpu"):
            options["num_gpus"] = self.gpus_per_unit
        chunks = [[self._store(item) for item in items[i:i + size]] for i in range(0, len(items), size)]
        futures = [self._remote.options(**options).remote(fn, chunk) for chunk in chunks]
        bar = progress(None, total=len(items), desc=f"{desc} [ray]")
        fetched = 0
        try:
            for future in futures:
                results = self._ray.get(future)
                fetched += 1
                bar.update(len(results))
                yield from results
        finally:
            bar.close()
            if fetched < len(futures):  # left early (an error, an interrupt): stop what is still queued
                for future in futures[fetched:]:
                    self._ray.cancel(future)

    def shutdown(self) -> None:
        self._ray.shutdown()


_ACTIVE = [LocalExecutor()]


def active():
    return _ACTIVE[-1]


@contextmanager
def using(executor):
    """Make `executor` the one every `parallel_imap` goes through."""
    _ACTIVE.append(executor)
    try:
        yield executor
    finally:
        _ACTIVE.pop()


def make_executor(name: str, *, address: str | None = None, jobs: int = 1, gpus_per_unit: float = 1.0):
    if name == "local":
        return LocalExecutor()
    if name == "ray":
        return RayExecutor(address, num_cpus=jobs, gpus_per_unit=gpus_per_unit)
    raise ExecutorError(f"--executor must be local or ray, got {name!r}")


def parallel_imap(fn, items: Sequence, *, jobs: int, desc: str, chunksize: int | None = None,
                  resources: dict | None = None):
    """Lazy `map` with a progress bar on the active executor (`bench.executors`; the local
    process pool unless a command chose Ray), order kept. `resources` (e.g. {"num_gpus": 1})
    is what each task needs where the executor schedules by resource."""
    return active().imap(fn, items, jobs=jobs, desc=desc, chunksize=chunksize, resources=resources)


def parallel_map(fn, items: Sequence, *, jobs: int, desc: str, resources: dict | None = None) -> list:
    """`parallel_imap` collected into a list."""
    return list(parallel_imap(fn, items, jobs=jobs, desc=desc, resources=resources))
