"""The synthetic datasets as `Sample`s, generated once per (version, options, seed, index) and cached."""
from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from geometry.mesh import Mesh
from shapes.sample import Sample

GENERATOR_VERSION = {1: 3, 2: 3, 3: 4}  # per dataset version: bump whenever its generator changes its output


def options_type(version: int) -> type:
    """The options dataclass of synthetic v2 or v3 (``V2Options``, ``V3Options``)."""
    if version == 2:
        from shapes.synthetic.v2 import V2Options

        return V2Options
    from shapes.synthetic.v3 import V3Options

    return V3Options


def _generator(version: int, options: dict):
    if version == 1:
        from shapes.synthetic.v1 import generate_shape

        if options:
            raise ValueError("synthetic v1 takes no options")
        return generate_shape
    if version == 2:
        from shapes.synthetic.v2 import generate_shape as generate_versioned
    else:
        from shapes.synthetic.v3 import generate_shape as generate_versioned
    typed_options = options_type(version)(**options)

    def generate(index, *, seed, n_shapes):
        return generate_versioned(index, seed=seed, n_shapes=n_shapes, options=typed_options)
    return generate


def shape_arrays(job: tuple) -> dict:
    """One shape's arrays from (version, options, index, seed, n_shapes, cache), read from or
    written to the cache; a top-level function so that worker processes can run it."""
    version, options, index, seed, n_shapes, cache = job

    def make() -> dict:
        shape = _generator(version, options)(index, seed=seed, n_shapes=n_shapes)
        arrays = {"vertices": shape.vertices, "faces": shape.faces, "gt_points": shape.gt_points,
                  "mesh_id": np.array(shape.mesh_id), "category": np.array(shape.category)}
        if shape.gt_votes is not None:
            arrays.update(gt_votes=shape.gt_votes, gt_heatmap=shape.gt_distribution)
        return arrays

    key = {"operator": "synthetic_shape", "version": GENERATOR_VERSION[version], "index": index, "seed": seed}
    if version != 1:
        key.update(dataset_version=version, options=dict(sorted(options.items())))
    return cache.get_or_compute(key, make) if cache is not None else make()


def load_synthetic(*, n_shapes: int = 400, seed: int = 0, cache=None, progress: Callable | None = None,
                   version: int = 2, options: dict | None = None, map_fn: Callable | None = None) -> list[Sample]:
    """`n_shapes` samples of synthetic v1, v2 or v3 (`shapes.synthetic.v1`, `.v2`, `.v3`); shape i
    depends only on (i, seed) and, for v2 and v3, the options (`V2Options`, `V3Options` fields).
    v3 samples carry the simulated study's vote counts (gt_votes) and click distribution
    (gt_heatmap, used as the training target and by the saliency-agreement scores).

    `map_fn(fn, jobs) -> list`, when given, runs the per-shape generation (e.g. over worker
    processes); shapes are independent, so the result is the same."""
    return list(iter_synthetic(n_shapes=n_shapes, seed=seed, cache=cache, progress=progress, version=version,
                               options=options, map_fn=map_fn))


def iter_synthetic(*, n_shapes: int = 400, seed: int = 0, cache=None, progress: Callable | None = None,
                   version: int = 2, options: dict | None = None, map_fn: Callable | None = None
                   ) -> Iterator[Sample]:
    """`load_synthetic`'s samples one at a time, in index order; `map_fn` may return a lazy
    iterable (the shapes are then made as they are asked for)."""
    options = dict(options or {})
    _generator(version, options)  # reject bad options before any work
    jobs = [(version, options, index, seed, n_shapes, cache) for index in range(n_shapes)]
    if map_fn is not None:
        all_arrays = map_fn(shape_arrays, jobs)
    else:
        all_arrays = (shape_arrays(job) for job in (progress(jobs, desc=f"synthetic v{version} shapes")
                                                     if progress else jobs))
    for arrays in all_arrays:
        mesh_id = str(arrays["mesh_id"])
        yield Sample(mesh_id=mesh_id, category=str(arrays["category"]),
                     mesh=Mesh(arrays["vertices"], arrays["faces"], name=mesh_id),
                     gt_points=arrays["gt_points"], gt_heatmap=arrays.get("gt_heatmap"),
                     gt_votes=arrays.get("gt_votes"))
