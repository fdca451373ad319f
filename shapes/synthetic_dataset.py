"""The synthetic datasets as `Sample`s, generated once per (version, options, seed, index) and cached."""
from __future__ import annotations

from typing import Callable

import numpy as np

from geometry.mesh import Mesh
from shapes.sample import Sample

GENERATOR_VERSION = {1: 2, 2: 2}  # per dataset version: bump whenever its generator changes its output


def load_synthetic(*, n_shapes: int = 400, seed: int = 0, cache=None, progress: Callable | None = None,
                   version: int = 2, options: dict | None = None) -> list[Sample]:
    """`n_shapes` samples of synthetic v1 or v2 (`shapes.synthetic.v1`, `shapes.synthetic.v2`);
    shape i depends only on (i, seed) and, for v2, the options (`v2.V2Options` fields)."""
    options = dict(options or {})
    if version == 1:
        from shapes.synthetic.v1 import generate_shape

        if options:
            raise ValueError("synthetic v1 takes no options")
        generate = generate_shape
    else:
        from shapes.synthetic.v2 import V2Options, generate_shape as generate_v2

        v2_options = V2Options(**options)

        def generate(index, *, seed, n_shapes):
            return generate_v2(index, seed=seed, n_shapes=n_shapes, options=v2_options)

    def make(index: int) -> dict:
        shape = generate(index, seed=seed, n_shapes=n_shapes)
        return {"vertices": shape.vertices, "faces": shape.faces, "gt_points": shape.gt_points,
                "mesh_id": np.array(shape.mesh_id), "category": np.array(shape.category)}

    indices = range(n_shapes)
    samples = []
    for index in (progress(indices, desc=f"synthetic v{version} shapes") if progress else indices):
        key = {"operator": "synthetic_shape", "version": GENERATOR_VERSION[version], "index": index, "seed": seed}
        if version != 1:
            key.update(dataset_version=version, options=dict(sorted(options.items())))
        arrays = cache.get_or_compute(key, lambda: make(index)) if cache is not None else make(index)
        mesh_id = str(arrays["mesh_id"])
        samples.append(Sample(mesh_id=mesh_id, category=str(arrays["category"]),
                              mesh=Mesh(arrays["vertices"], arrays["faces"], name=mesh_id),
                              gt_points=arrays["gt_points"]))
    return samples
