"""SP's map is the same under another float-kernel path (docs/sp.md, "The same on every CPU").

The mesh is synthetic v3's bearing-0039 (8,280 vertices, simplified to 3,000): with float32
eigenvectors its map moved by 2.2e-4 of its maximum between OpenBLAS's Haswell and SkylakeX
kernels on one machine, and its extracted points changed. A child process with numpy's
dispatched kernels and OpenBLAS's AVX kernels switched off (`tests.simd_paths`) computes the
coarse map and the full map as a run stores it (float32); both must equal this process's bit
for bit. The float32-eigenvector map of the same mesh, which still moves between the paths,
shows that the two paths differ at all.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from geometry.mesh import Mesh
from methods.sp import SpectralSaliency, spectral_saliency
from shapes.synthetic.dataset import _generator
from tests.simd_paths import baseline_environment, dispatched_targets

pytestmark = pytest.mark.slow  # a 3,000-vertex eigenproblem in two processes, twice: about a minute

BEARING = 39  # synthetic v3, seed 0, 400 shapes: bearing-0039


def kernel_sensitive_maps(out: Path) -> None:
    """Write SP's maps of bearing-0039 to `out` (.npz): `coarse` (3,000,) and `full` (8,280,)
    float32 with the defaults, `single` (3,000,) with float32 eigenvectors and no rounding."""
    shape = _generator(3, {})(BEARING, seed=0, n_shapes=400)
    mesh = Mesh(shape.vertices, shape.faces, name=shape.mesh_id)
    method = SpectralSaliency()
    coarse = method.coarse_mesh(mesh)
    values = spectral_saliency(coarse.vertices, coarse.faces, saliency_bits=method.saliency_bits)
    single = spectral_saliency(coarse.vertices, coarse.faces, eigen_precision="single")
    np.savez(out, coarse=values, full=method.full_map(coarse, mesh, values).astype(np.float32), single=single)


def test_sp_map_is_bitwise_the_same_on_the_baseline_simd_path(tmp_path):
    if not dispatched_targets():
        pytest.skip("numpy uses no dispatched SIMD kernel here: there is no second path to try")
    theirs_path, ours_path = tmp_path / "baseline.npz", tmp_path / "default.npz"
    child = subprocess.run([sys.executable, "-c", "import sys; from pathlib import Path; from tests.test_sp_kernels "
                            "import kernel_sensitive_maps; kernel_sensitive_maps(Path(sys.argv[1]))", str(theirs_path)],
                           env=baseline_environment(), capture_output=True, text=True, timeout=900)
    assert child.returncode == 0, child.stderr[-3000:]
    kernel_sensitive_maps(ours_path)
    theirs, ours = np.load(theirs_path), np.load(ours_path)
    assert ours["full"].shape == (8280,) and ours["coarse"].shape == ours["single"].shape
    if np.array_equal(theirs["single"], ours["single"]):
        pytest.skip("float32 eigenvectors are the same on both paths here: the paths do not differ")
    np.testing.assert_array_equal(theirs["coarse"], ours["coarse"])
    np.testing.assert_array_equal(theirs["full"], ours["full"])
