"""The synthetic generators give the same bits on every x86-64 SIMD path
(`shapes.synthetic.portable`): a child process with numpy's dispatched kernels, OpenBLAS's AVX
kernels and torch's vector kernels off generates one shape of every v1 and v2 category, and
every vertex coordinate, face, GT index, vote count and click-distribution value equals this
process's."""
from __future__ import annotations

import hashlib
import json
import subprocess
import sys

import numpy as np
import pytest

from shapes.synthetic.dataset import _generator
from tests.simd_paths import baseline_environment, dispatched_targets

pytestmark = pytest.mark.slow  # child processes or a full tiny run: make test-fast leaves them out

# (version, index): indices 0-5 are v1's six categories, 0-15 v2's sixteen; 400 is v2's default
# size; of v3, the creatures with widened poses and features and the four classes it adds.
SHAPES = [(1, i) for i in range(6)] + [(2, i) for i in range(16)] + [(3, i) for i in (0, 1, 16, 17, 18, 19)]


def fingerprints(shapes=SHAPES) -> dict[str, str]:
    """{"v<version>/<index>": SHA-256 of the shape's vertices, faces and GT indices}."""
    out = {}
    for version, index in shapes:
        shape = _generator(version, {})(index, seed=0, n_shapes=60 if version == 1 else 400)
        digest = hashlib.sha256()
        for array in (shape.vertices, shape.faces, shape.gt_points, shape.gt_votes, shape.gt_distribution):
            if array is not None:
                digest.update(np.ascontiguousarray(array).tobytes())
        out[f"v{version}/{index}"] = digest.hexdigest()
    return out


def test_every_category_is_bitwise_the_same_on_the_baseline_simd_path():
    if not dispatched_targets():
        pytest.skip("numpy uses no dispatched SIMD kernel here: there is no second path to try")
    child = subprocess.run([sys.executable, "-c", "import json; from tests.test_synthetic_portable import "
                            "fingerprints; print(json.dumps(fingerprints()))"],
                           env=baseline_environment(), capture_output=True, text=True, timeout=900)
    assert child.returncode == 0, child.stderr[-3000:]
    theirs, ours = json.loads(child.stdout.strip().splitlines()[-1]), fingerprints()
    assert [k for k in ours if ours[k] != theirs[k]] == []
