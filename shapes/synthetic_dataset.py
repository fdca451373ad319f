"""The synthetic dataset as `Sample`s, generated once per (seed, size) and cached on disk."""
from __future__ import annotations

from typing import Callable

import numpy as np

from geometry.mesh import Mesh
from shapes.sample import Sample

GENERATOR_VERSION = 2  # bump when shapes/synthetic/v1 changes its output


def load_synthetic(*, n_shapes: int = 400, seed: int = 0, cache=None, progress: Callable | None = None
                   ) -> list[Sample]:
    """`n_shapes` synthetic samples; shape i depends only on (i, seed) (see shapes.synthetic.v1)."""
    from shapes.synthetic.v1 import generate_shape

    def make(index: int) -> dict:
        shape = generate_shape(index, seed=seed, n_shapes=n_shapes)
        return {"vertices": shape.vertices, "faces": shape.faces, "gt_points": shape.gt_points,
                "mesh_id": np.array(shape.mesh_id), "category": np.array(shape.category)}

    indices = range(n_shapes)
    samples = []
    for index in (progress(indices, desc="synthetic shapes") if progress else indices):
        key = {"operator": "synthetic_shape", "version": GENERATOR_VERSION, "index": index, "seed": seed}
        arrays = cache.get_or_compute(key, lambda: make(index)) if cache is not None else make(index)
        mesh_id = str(arrays["mesh_id"])
        samples.append(Sample(mesh_id=mesh_id, category=str(arrays["category"]),
                              mesh=Mesh(arrays["vertices"], arrays["faces"], name=mesh_id),
                              gt_points=arrays["gt_points"]))
    return samples
