"""The on-disk geometry cache: keyed by content and parameters, robust to corruption."""
from __future__ import annotations

import numpy as np
import pytest

from bench.cache import GeometryCache


def test_hit_miss_and_key_sensitivity(tmp_path):
    cache = GeometryCache(tmp_path)
    calls = []

    def compute():
        calls.append(1)
        return {"x": np.arange(3)}

    key = {"operator": "demo", "mesh": "abc", "k": 8}
    np.testing.assert_array_equal(cache.get_or_compute(key, compute)["x"], np.arange(3))
    cache.get_or_compute(key, compute)
    cache.get_or_compute({**key, "k": 9}, compute)
    assert len(calls) == 2 and cache.hits == 1


def test_corrupt_entry_is_recomputed(tmp_path):
    cache = GeometryCache(tmp_path)
    key = {"operator": "demo"}
    cache.get_or_compute(key, lambda: {"x": np.ones(4)})
    cache.path_for(key).write_bytes(b"garbage")
    with pytest.warns(UserWarning, match="corrupt cache entry"):
        out = cache.get_or_compute(key, lambda: {"x": np.zeros(4)})
    np.testing.assert_array_equal(out["x"], np.zeros(4))
    assert GeometryCache(tmp_path).get_or_compute(key, lambda: {"x": np.full(4, 7.0)})["x"][0] == 0.0


def test_classical_saliency_is_cached_by_config_and_mesh(tmp_path):
    from bench.runner import classical_saliency
    from tests.meshes import icosphere

    cache = GeometryCache(tmp_path)
    mesh = icosphere(2)
    first = classical_saliency("random", {"seed": 1}, mesh, cache)
    again = classical_saliency("random", {"seed": 1}, mesh, cache)
    other = classical_saliency("random", {"seed": 2}, mesh, cache)
    assert cache.hits == 1 and cache.misses == 2
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)


def test_classical_saliency_lends_the_cache_to_a_memoising_method(tmp_path):
    """SP keeps its coarse map in the cache: a second option set that changes only the transfer
    reads it (one hit) and still gets its own map entry (three misses: two maps, one coarse map)."""
    from bench.runner import classical_saliency
    from methods.sp import SpectralSaliency
    from tests.meshes import noisy_ellipsoid

    cache = GeometryCache(tmp_path)
    mesh = noisy_ellipsoid(3)
    barycentric = classical_saliency("sp", {"target_vertices": 300}, mesh, cache)
    nearest = classical_saliency("sp", {"target_vertices": 300, "transfer": "nearest"}, mesh, cache)
    assert cache.misses == 3 and cache.hits == 1
    np.testing.assert_array_equal(barycentric, SpectralSaliency(target_vertices=300).predict(mesh))
    np.testing.assert_array_equal(nearest, SpectralSaliency(target_vertices=300, transfer="nearest").predict(mesh))


def test_run_folder_and_cache_files_honour_the_umask(tmp_path):
    """Atomic writes go through mkstemp (mode 0600); the files must get the umask's mode, so that a
    shared run folder's collaborators can read them."""
    import os
    import stat

    from bench.cache import GeometryCache
    from bench.store import atomic_write_text

    old = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "run" / "results.csv", "a,b\n")
        cache = GeometryCache(tmp_path / "cache")
        cache.get_or_compute({"operator": "test"}, lambda: {"x": np.zeros(3)})
        written = [tmp_path / "run" / "results.csv", *(tmp_path / "cache").rglob("*.npz")]
        assert len(written) == 2
        for path in written:
            assert stat.S_IMODE(path.stat().st_mode) == 0o644, path
    finally:
        os.umask(old)
