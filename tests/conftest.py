"""Shared fixtures: one thread for exact comparisons, a session icosphere, the real meshes'
folder (skipped when absent). The meshes are built in tests/meshes.py, the small runs in
tests/runs.py."""
from __future__ import annotations

from pathlib import Path

import pytest

from geometry.mesh import Mesh
from tests.meshes import SHARED_MESHES, icosphere


@pytest.fixture()
def one_thread():
    """One BLAS and one torch thread for the test, as the harness's workers run (exact
    comparisons; threads fighting over two shared cores made SP's eigen-decomposition 50x
    slower), restored after."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        try:
            import torch  # here, not at module level: the classical tests never import torch
        except ImportError:  # the classical methods need no torch
            yield
            return
        previous = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            yield
        finally:
            torch.set_num_threads(previous)


@pytest.fixture(scope="session")
def sphere_mesh() -> Mesh:
    return icosphere(3)


@pytest.fixture(scope="session")
def shared_meshes() -> Path:
    if not SHARED_MESHES.is_dir() or not any(SHARED_MESHES.glob("*.obj")):
        pytest.skip(f"real test meshes not found at {SHARED_MESHES}")
    return SHARED_MESHES
