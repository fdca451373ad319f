"""A sample without its mesh: what splits, task lists and result rows read, and how to load the rest.

A run holds one `SampleRecord` per mesh of its dataset (id, category, GT points, vertex count,
content hash: well under a kilobyte for a few dozen GT points) and loads a mesh only where a
step needs it, one at a time: a mesh-major task, one prediction, one training mesh being
prepared. Where the sample comes back from is the record's `source`, anything with
``load() -> Sample``: an entry of the harness's geometry cache (`bench.sample_store`), or the
`Sample` itself, which is its own source (the record then holds the mesh, as a list of samples
does).

`LazySamples` is a read-only sequence of Samples over records: indexing loads one sample and
keeps nothing, so a method's `fit` walks its training split a mesh at a time.
"""
from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Protocol, overload

import numpy as np

from shapes.sample import Sample


class SampleSource(Protocol):
    """Anything that gives a sample back on demand."""

    def load(self) -> Sample: ...


class Named(Protocol):
    """What splits and result rows read of a sample: a `Sample` or a `SampleRecord`."""

    @property
    def mesh_id(self) -> str: ...

    @property
    def category(self) -> str: ...


@dataclass(frozen=True, eq=False)
class SampleRecord:
    """A sample's identity and GT points, with the source that loads the whole sample.

    Attributes:
        mesh_id, category: as the sample's.
        gt_points: (K,) int64 ground-truth vertex ids, read-only.
        n_vertices: V of the mesh (a stored (V,) saliency map is checked against it).
        n_faces: F of the mesh.
        content_hash: the mesh's `Mesh.content_hash`.
        has_heatmap: whether the sample ships a GT heat map (`Sample.gt_heatmap`).
        source: loads the sample (`load() -> Sample`).
    """

    mesh_id: str
    category: str
    gt_points: np.ndarray
    n_vertices: int
    n_faces: int
    content_hash: str
    has_heatmap: bool
    source: SampleSource

    def load(self) -> Sample:
        """The whole sample, from the source; ValueError when the source gives another one."""
        sample = self.source.load()
        if sample.mesh_id != self.mesh_id or sample.n_vertices != self.n_vertices:
            raise ValueError(f"sample {self.mesh_id!r} ({self.n_vertices} vertices): its source gave "
                             f"{sample.mesh_id!r} with {sample.n_vertices} vertices")
        return sample


# What a step that loads its mesh takes: a record, or a Sample held in memory (its own source).
# Both have mesh_id, category, gt_points, n_vertices, n_faces, content_hash, has_heatmap and
# load() -> Sample.
SampleLike = Sample | SampleRecord


def record_of(sample: Sample, source: SampleSource | None = None) -> SampleRecord:
    """The record of `sample`; `source` loads it again (None: the sample itself, kept in memory)."""
    points = np.array(sample.gt_points, dtype=np.int64)
    points.setflags(write=False)
    return SampleRecord(mesh_id=sample.mesh_id, category=sample.category, gt_points=points,
                        n_vertices=sample.n_vertices, n_faces=sample.n_faces, content_hash=sample.content_hash,
                        has_heatmap=sample.gt_heatmap is not None, source=sample if source is None else source)


class LazySamples(Sequence[Sample]):
    """Samples loaded from their records one at a time (module docstring).

    Args:
        items: records (or samples, which load as themselves), in order.
    """

    def __init__(self, items: Iterable[SampleRecord | Sample]) -> None:
        self._items = tuple(items)

    @property
    def records(self) -> tuple[SampleRecord | Sample, ...]:
        return self._items

    def __len__(self) -> int:
        return len(self._items)

    @overload
    def __getitem__(self, index: int) -> Sample: ...

    @overload
    def __getitem__(self, index: slice) -> LazySamples: ...

    def __getitem__(self, index: int | slice) -> Sample | LazySamples:
        if isinstance(index, slice):
            return LazySamples(self._items[index])
        return self._items[index].load()

    def __iter__(self) -> Iterator[Sample]:
        return (item.load() for item in self._items)

    def take(self, indices: Iterable[int]) -> LazySamples:
        """The samples at `indices`, still unloaded."""
        return LazySamples(self._items[int(i)] for i in indices)

    def __add__(self, other: Sequence) -> LazySamples:
        """These samples, then `other`'s (a LazySamples, or samples)."""
        return LazySamples(self._items + _items_of(other))

    def __radd__(self, other: Sequence) -> LazySamples:
        return LazySamples(_items_of(other) + self._items)

    def __repr__(self) -> str:
        return f"LazySamples({len(self)} samples)"


def unloaded(samples: Iterable) -> Iterable:
    """The items of `samples` without loading them: a LazySamples' records (or samples), any other
    iterable as it is. What reads only identities (mesh id, content hash, GT points) walks these."""
    return samples.records if isinstance(samples, LazySamples) else samples


def _items_of(samples: Sequence) -> tuple:
    return samples.records if isinstance(samples, LazySamples) else tuple(samples)


def take(samples: Sequence, indices: Sequence[int]) -> Sequence:
    """`samples` at `indices`: a LazySamples stays unloaded, any other sequence gives a list."""
    if isinstance(samples, LazySamples):
        return samples.take(indices)
    return [samples[i] for i in indices]
