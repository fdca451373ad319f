"""The classical methods of section 7 on the real meshes (``SCHELLING_SHARED_MESHES``; skipped
when absent): a finite value per vertex on every file, as a user's scan would get."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from geometry.io import load_mesh
from methods.msg import MeshSaliency
from methods.sp import SpectralSaliency

METHODS = {"msg": MeshSaliency, "sp": lambda: SpectralSaliency(target_vertices=400)}  # a small target: fast


@pytest.mark.parametrize("name", sorted(METHODS))
def test_a_finite_value_per_vertex_on_every_real_mesh(name, shared_meshes):
    paths = sorted(shared_meshes.glob("*.obj"))
    for path in paths:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mesh = load_mesh(path)
        out = METHODS[name]().predict(mesh)
        assert out.shape == (mesh.n_vertices,) and np.all(np.isfinite(out)), path.name
