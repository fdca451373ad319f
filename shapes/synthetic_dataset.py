"""The synthetic datasets as `Sample`s, generated once per (version, options, seed, index) and cached."""
from __future__ import annotations

from typing import Callable

import numpy as np

from geometry.mesh import Mesh
from shapes.sample import Sample

GENERATOR_VERSION = {1: 3, 2: 3}  # per dataset version: bump whenever its generator changes its output


def _generator(version: int, options: dict):
    if version == 1:
        from shapes.synthetic.v1 import generate_shape

        if options:
            raise ValueError("synthetic v1 takes no options")
        return generate_shape
    from shapes.synthetic.v2 import V2Options, generate_shape as generate_v2

    v2_options = V2Options(**options)

    def generate(index, *, seed, n_shapes):
        return generate_v2(index, seed=seed, n_shapes=n_shapes, options=v2_options)
    return generate


def shape_arrays(job: tuple) -> dict:
    """One shape's arrays from (version, options, index, seed, n_shapes, cache), read from or
    written to the cache; a top-level function so that worker processes can run it."""
    version, options, index, seed, n_shapes, cache = job

    def make() -> dict:
        shape = _generator(version, options)(index, seed=seed, n_shapes=n_shapes)
        return {"vertices": shape.vertices, "faces": shape.faces, "gt_points": shape.gt_points,
                "mesh_id": np.array(shape.mesh_id), "category": np.array(shape.category)}

    key = {"operator": "synthetic_shape", "version": GENERATOR_VERSION[version], "index": index, "seed": seed}
    if version != 1:
        key.update(dataset_version=version, options=dict(sorted(options.items())))
    return cache.get_or_compute(key, make) if cache is not None else make()


def load_synthetic(*, n_shapes: int = 400, seed: int = 0, cache=None, progress: Callable | None = None,
                   version: int = 2, options: dict | None = None, map_fn: Callable | None = None) -> list[Sample]:
    """`n_shapes` samples of synthetic v1 or v2 (`shapes.synthetic.v1`, `shapes.synthetic.v2`);
    shape i depends only on (i, seed) and, for v2, the options (`v2.V2Options` fields).

    `map_fn(fn, jobs) -> list`, when given, runs the per-shape generation (e.g. over worker
    processes); shapes are independent, so the result is the same."""
    options = dict(options or {})
    _generator(version, options)  # reject bad options before any work
    jobs = [(version, options, index, seed, n_shapes, cache) for index in range(n_shapes)]
    if map_fn is not None:
        all_arrays = map_fn(shape_arrays, jobs)
    else:
        all_arrays = [shape_arrays(job) for job in (progress(jobs, desc=f"synthetic v{version} shapes")
                                                     if progress else jobs)]
    samples = []
    for arrays in all_arrays:
        mesh_id = str(arrays["mesh_id"])
        samples.append(Sample(mesh_id=mesh_id, category=str(arrays["category"]),
                              mesh=Mesh(arrays["vertices"], arrays["faces"], name=mesh_id),
                              gt_points=arrays["gt_points"]))
    return samples
