"""`bench.workers.kept_pool`: the maps inside one block share one pool's worker processes."""
from __future__ import annotations

import os

from bench.workers import kept_pool, local_imap


def _pid(_: int) -> int:
    return os.getpid()


def test_maps_in_a_block_run_on_the_same_workers_and_fresh_ones_after():
    with kept_pool(2):
        first = set(local_imap(_pid, range(8), jobs=2, desc="a", chunksize=1))
        second = set(local_imap(_pid, range(8), jobs=2, desc="b", chunksize=1))
        # both maps ran on one pool of two workers (a loaded machine may leave one of them idle in
        # a map, so each map's set alone can be a single process)
        assert os.getpid() not in first | second and len(first | second) <= 2
    after = set(local_imap(_pid, range(8), jobs=2, desc="c", chunksize=1))
    assert not after & (first | second)  # outside the block, a map has a pool of its own


def test_a_block_of_one_job_runs_in_process():
    with kept_pool(1):
        assert set(local_imap(_pid, range(3), jobs=1, desc="d")) == {os.getpid()}
