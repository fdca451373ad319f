"""Samples as records (`shapes.sample_record`) and datasets walked one sample at a time
(`shapes.catalog.iter_samples`): what splits read of a sample comes from its record, and a
mesh is loaded only where it is used."""
from __future__ import annotations

import pytest
import trimesh

from shapes.catalog import iter_samples, load_samples
from shapes.errors import DatasetError
from shapes.sample import Sample
from shapes.sample_record import LazySamples, SampleRecord, record_of, take
from shapes.splits import stratified_split, tuning_split
from tests.meshes import bumpy_sphere


class CountingSource:
    """A source that counts its loads."""

    def __init__(self, sample: Sample) -> None:
        self.sample, self.loads = sample, 0

    def load(self) -> Sample:
        self.loads += 1
        return self.sample


def _records(n: int, categories: int = 2) -> tuple[list[SampleRecord], list[CountingSource], list[Sample]]:
    samples = []
    for i in range(n):
        base = bumpy_sphere(i, subdivisions=1)
        samples.append(Sample(f"m{i:02d}", f"c{i % categories}", base.mesh, base.gt_points))
    sources = [CountingSource(s) for s in samples]
    return [record_of(s, source) for s, source in zip(samples, sources, strict=True)], sources, samples


def test_a_record_names_its_sample_without_holding_it():
    records, sources, samples = _records(1)
    record, sample = records[0], samples[0]
    assert (record.mesh_id, record.category, record.n_vertices, record.n_faces, record.content_hash) == (
        sample.mesh_id, sample.category, sample.mesh.n_vertices, sample.mesh.n_faces, sample.mesh.content_hash)
    assert record.gt_points.tolist() == sample.gt_points.tolist() and not record.gt_points.flags.writeable
    assert not record.has_heatmap and sources[0].loads == 0
    assert record.load() is sample and sources[0].loads == 1
    held = record_of(sample)  # no source: the sample is its own
    assert held.source is sample and held.load() is sample


def test_a_source_that_gives_another_sample_is_refused():
    records, sources, samples = _records(2)
    wrong = SampleRecord(mesh_id="m00", category="c0", gt_points=records[0].gt_points,
                         n_vertices=records[0].n_vertices, n_faces=records[0].n_faces,
                         content_hash=records[0].content_hash,
                         has_heatmap=False, source=sources[1])
    with pytest.raises(ValueError, match="its source gave 'm01'"):
        wrong.load()


def test_lazy_samples_load_on_indexing_only():
    records, sources, samples = _records(6)
    lazy = LazySamples(records)
    assert len(lazy) == 6 and bool(lazy)
    part = lazy[1:4]
    picked = lazy.take([5, 0])
    joined = part + picked
    in_front = [samples[2]] + part
    assert isinstance(part, LazySamples) and isinstance(joined, LazySamples) and isinstance(in_front, LazySamples)
    assert [r.mesh_id for r in joined.records] == ["m01", "m02", "m03", "m05", "m00"]
    assert [r.mesh_id for r in in_front.records] == ["m02", "m01", "m02", "m03"]
    assert sum(s.loads for s in sources) == 0  # slicing, taking and joining load nothing
    assert lazy[2] is samples[2] and sources[2].loads == 1
    assert [s.mesh_id for s in joined] == ["m01", "m02", "m03", "m05", "m00"]
    assert [s.loads for s in sources] == [1, 1, 2, 1, 0, 1]
    assert take(lazy, [0, 1]).records == (records[0], records[1])
    assert take(samples, [1, 0]) == [samples[1], samples[0]]


def test_splits_of_records_are_the_splits_of_their_samples():
    records, sources, samples = _records(24, categories=3)
    by_records = stratified_split(records, seed=5)
    by_samples = stratified_split(samples, seed=5)
    for part in ("train", "test"):
        assert [r.mesh_id for r in by_records[part]] == [s.mesh_id for s in by_samples[part]]
    fit_r, tune_r = tuning_split(by_records["train"], seed=5, fraction=0.2)
    fit_s, tune_s = tuning_split(by_samples["train"], seed=5, fraction=0.2)
    assert [r.mesh_id for r in tune_r] == [s.mesh_id for s in tune_s] and len(tune_r) > 0
    assert [r.mesh_id for r in fit_r] == [s.mesh_id for s in fit_s]
    assert sum(s.loads for s in sources) == 0


def _write_folder(root, n: int, broken: int | None = None):
    root.mkdir()
    for i in range(n):
        path = root / f"s{i}.obj"
        if i == broken:
            path.write_text("this is not a mesh\n")
            continue
        mesh = trimesh.creation.icosphere(subdivisions=1, radius=1.0 + i)
        path.write_text(trimesh.exchange.obj.export_obj(mesh))
        (root / f"s{i}.pid").write_text(f"{i}\n{i + 3}\n")
    return root


def test_iter_samples_gives_load_samples_one_at_a_time(tmp_path):
    root = _write_folder(tmp_path / "meshes", 3)
    listed = load_samples("folder", data_root=root)
    walked = list(iter_samples("folder", data_root=root))
    assert [s.mesh_id for s in walked] == [s.mesh_id for s in listed] == ["s0", "s1", "s2"]
    for a, b in zip(walked, listed, strict=True):
        assert a.mesh.content_hash == b.mesh.content_hash and a.gt_points.tolist() == b.gt_points.tolist()
    assert [s.mesh_id for s in iter_samples("folder", data_root=root, mesh_ids=["s2", "s0"])] == ["s0", "s2"]


def test_iter_samples_reads_a_file_only_when_its_sample_is_asked_for(tmp_path):
    root = _write_folder(tmp_path / "meshes", 3, broken=2)
    walked = iter_samples("folder", data_root=root)
    assert [next(walked).mesh_id, next(walked).mesh_id] == ["s0", "s1"]
    with pytest.raises(DatasetError, match="s2.obj"):
        next(walked)
    with pytest.raises(DatasetError, match="s2.obj"):
        load_samples("folder", data_root=root)


def test_synthetic_samples_walked_are_the_listed_ones():
    listed = load_samples("synthetic-v1", n_shapes=4)
    walked = list(iter_samples("synthetic-v1", n_shapes=4, map_fn=lambda fn, jobs: map(fn, jobs)))
    assert [(s.mesh_id, s.mesh.content_hash) for s in walked] == [(s.mesh_id, s.mesh.content_hash) for s in listed]
