"""Worker processes for per-mesh work: one BLAS thread each, and none outlives the run.

A run killed with SIGKILL cannot stop its pool, and idle pool workers would wait on their
queue for ever. Each worker therefore asks Linux to send it SIGTERM when its parent dies
(``prctl(PR_SET_PDEATHSIG)``) and, everywhere, watches its parent's pid from a daemon thread
and exits once the parent is gone (``PARENT_POLL_S``).
"""
from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager

from bench.progress import progress

PARENT_POLL_S = 1.0
_PR_SET_PDEATHSIG = 1


def _exit_with_parent(parent: int) -> None:
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
        except (OSError, AttributeError):
            pass

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="parent-watchdog").start()


def init_worker(parent: int) -> None:
    """Pool initialiser: one BLAS thread per process (so `--jobs N` does not oversubscribe) and
    exit when the parent process `parent` dies."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
    _exit_with_parent(parent)


_KEPT_POOL: dict = {}  # {"jobs": int, "pool": ProcessPoolExecutor} inside `kept_pool`


@contextmanager
def kept_pool(jobs: int):
    """Every `local_imap` of `jobs` processes inside the block runs on one pool, so that what
    its workers keep in memory (prepared training meshes, validation views) serves every map
    of the block: `bench calibrate` walks its stages one map at a time. Outside a block, each
    map has a pool of its own."""
    if jobs <= 1 or _KEPT_POOL:
        yield
        return
    pool = ProcessPoolExecutor(max_workers=jobs, initializer=init_worker, initargs=(os.getpid(),))
    _KEPT_POOL.update(jobs=jobs, pool=pool)
    try:
        yield
    finally:
        _KEPT_POOL.clear()
        pool.shutdown(cancel_futures=True)


def local_imap(fn, items: Sequence, *, jobs: int, desc: str, chunksize: int | None = None):
    """Lazy `map` with a progress bar, over `jobs` local processes when jobs > 1 (order kept)."""
    if jobs <= 1 or len(items) < 2:
        yield from (fn(item) for item in progress(items, desc=desc))
        return
    chunksize = chunksize or max(1, len(items) // (4 * jobs))
    if _KEPT_POOL.get("jobs") == jobs:
        yield from progress(_KEPT_POOL["pool"].map(fn, items, chunksize=chunksize), total=len(items), desc=desc)
        return
    with ProcessPoolExecutor(max_workers=jobs, initializer=init_worker, initargs=(os.getpid(),)) as pool:
        yield from progress(pool.map(fn, items, chunksize=chunksize), total=len(items), desc=desc)
