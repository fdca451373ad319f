"""A run's samples on disk, not in memory: each mesh and its GT stored in the geometry cache.

`record_samples` walks a dataset's samples as its adapter yields them
(`shapes.catalog.iter_samples`), writes each one into the geometry cache (an entry named by its
id, category, mesh name, mesh content and GT: written once, and found again by a later command
on the same dataset) and keeps only its `shapes.sample_record.SampleRecord`, whose source
(`CachedSample`) reads the entry back. A run then holds one small record per mesh, and each step
loads the meshes it works on one at a time, so its memory does not grow with the collection.
A sample read back is the sample stored, array for array (the same float64 vertices, so the same
content hash and the same numbers downstream).

Without a cache (None, or `--no-cache`), a record's source is the sample itself: the meshes stay
in memory.
"""
from __future__ import annotations

import hashlib
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from bench.cache import GeometryCache
from geometry.mesh import Mesh
from shapes.sample import Sample
from shapes.sample_record import SampleRecord, record_of


class SampleMissing(FileNotFoundError):
    """A stored sample is no longer in the geometry cache (removed while the command ran)."""


def sample_key(sample: Sample) -> dict:
    """The cache key of a sample: its id, category, mesh name, mesh content hash and a hash of its
    GT arrays (points, and the heat map and vote counts when it has them)."""
    gt = hashlib.sha256(np.ascontiguousarray(sample.gt_points, np.int64).tobytes())
    for name, values in (("heatmap", sample.gt_heatmap), ("votes", sample.gt_votes)):
        gt.update(name.encode())
        gt.update(b"-" if values is None else np.ascontiguousarray(values, np.float64).tobytes())
    return {"operator": "sample", "mesh_id": sample.mesh_id, "category": sample.category,
            "name": sample.mesh.name, "mesh": sample.content_hash, "gt": gt.hexdigest()}


def sample_arrays(sample: Sample) -> dict[str, np.ndarray]:
    """What an entry holds: vertices (V, 3) float64, faces (F, 3) int64, gt_points (K,) int64, and
    gt_heatmap (V,) and gt_votes (K,) float64 when the sample has them."""
    arrays = {"vertices": sample.mesh.vertices, "faces": sample.mesh.faces, "gt_points": sample.gt_points}
    if sample.gt_heatmap is not None:
        arrays["gt_heatmap"] = sample.gt_heatmap
    if sample.gt_votes is not None:
        arrays["gt_votes"] = sample.gt_votes
    return arrays


@dataclass(frozen=True)
class CachedSample:
    """The source of a record whose sample is stored in the geometry cache at `root` under `key`."""

    root: str
    key: dict = field(hash=False)

    def load(self) -> Sample:
        cache = GeometryCache(self.root)
        arrays = cache.get(self.key)
        if arrays is None:
            raise SampleMissing(f"{cache.path_for(self.key)}: sample {self.key['mesh_id']!r} is no longer in the "
                                f"geometry cache; run the command again (it stores the dataset's samples anew)")
        return Sample(mesh_id=self.key["mesh_id"], category=self.key["category"],
                      mesh=Mesh(arrays["vertices"], arrays["faces"], name=self.key["name"]),
                      gt_points=arrays["gt_points"], gt_heatmap=arrays.get("gt_heatmap"),
                      gt_votes=arrays.get("gt_votes"))


def record_samples(samples: Iterable[Sample], cache: GeometryCache | None) -> list[SampleRecord]:
    """One record per sample, in order, each sample stored in `cache` as it comes and then let go
    (module docstring); with no cache, or a disabled one, each record holds its sample."""
    records = []
    for sample in samples:
        if cache is None or not cache.enabled:
            records.append(record_of(sample))
            continue
        key = sample_key(sample)
        cache.put(key, sample_arrays(sample))
        records.append(record_of(sample, CachedSample(str(cache.root), key)))
        del sample  # let it go before the next one is made
    return records
