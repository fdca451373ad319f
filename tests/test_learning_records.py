"""A learned method's fit over `LazySamples` (`shapes.sample_record`): its training and
validation sets stay unloaded, and the data digest and the prepared-list key are read from the
records, the same values as over the samples themselves."""
from __future__ import annotations

import numpy as np

from methods.learning.checkpoints import data_digest
from methods.learning.config import LearnConfig
from methods.learning.data import prepared_key
from methods.learning.loop import _fit_sets, split_validation
from shapes.sample import Sample
from shapes.sample_record import LazySamples, record_of
from tests.meshes import bumpy_sphere
from tests.test_sample_record import CountingSource, _records


def test_a_fit_keeps_lazy_samples_unloaded_and_reads_identities_from_records():
    records, sources, samples = _records(10)
    lazy = LazySamples(records)
    train, val = split_validation(lazy, seed=3, fraction=0.3)
    train_list, val_list = split_validation(samples, seed=3, fraction=0.3)
    assert isinstance(train, LazySamples) and isinstance(val, LazySamples)
    assert [r.mesh_id for r in train.records] == [s.mesh_id for s in train_list]
    assert [r.mesh_id for r in val.records] == [s.mesh_id for s in val_list] and len(val_list) == 3
    cfg = LearnConfig()
    fit_train, fit_val = _fit_sets(cfg, lazy, lazy[:2])
    assert isinstance(fit_train, LazySamples) and isinstance(fit_val, LazySamples)
    assert data_digest(records) == data_digest(samples)
    assert prepared_key(cfg, lazy) == prepared_key(cfg, samples)
    assert data_digest(records[:9]) != data_digest(samples)
    assert sum(s.loads for s in sources) == 0


def test_prepared_key_loads_a_record_only_for_a_heat_map_it_ships():
    base = bumpy_sphere(0, subdivisions=1)
    heat = np.linspace(0, 1, base.mesh.n_vertices)
    with_map = Sample("h", "c", base.mesh, base.gt_points, gt_heatmap=heat)
    source = CountingSource(with_map)
    lazy = LazySamples([record_of(with_map, source)])
    from_dataset, from_points = LearnConfig(heat_source="dataset"), LearnConfig(heat_source="points")
    assert prepared_key(from_dataset, lazy) == prepared_key(from_dataset, [with_map]) and source.loads == 1
    assert prepared_key(from_points, lazy) == prepared_key(from_points, [with_map]) and source.loads == 1
    assert prepared_key(from_points, lazy) != prepared_key(from_dataset, lazy)


def _nbytes(value) -> int:
    if isinstance(value, np.ndarray):
        return int(value.nbytes)
    if isinstance(value, dict):
        return sum(_nbytes(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return sum(_nbytes(v) for v in value)
    return 0


def test_training_items_keep_nothing_the_size_of_their_mesh():
    import torch

    from methods.learning import data as data_module
    from methods.learning.config import resolve_config

    cfg = resolve_config("pointnet2", "region", "tiny")  # 192 points per mesh
    meshes = [bumpy_sphere(0, subdivisions=3), bumpy_sphere(1, subdivisions=4)]  # 642 and 2,562 vertices
    data_module._PREPARED.clear()
    full = data_module.prepare_samples(cfg, meshes)
    slim = data_module.prepare_samples(cfg, meshes, interpolation=False)
    for a, b in zip(full, slim, strict=True):
        assert set(b) == set(a) - set(data_module.INTERPOLATION_KEYS)
        assert all(np.array_equal(a[k], b[k]) for k in ("pos", "extra", "target", "in_region"))
    assert _nbytes(slim[0]) == _nbytes(slim[1])  # bounded by max_points, whatever the mesh's size
    assert _nbytes(full[1]) > _nbytes(full[0]) + 2000 * 3 * 8
    batches = [data_module.make_batch(cfg, items, torch.device("cpu"), rng=np.random.default_rng(0))
               for items in (full, slim)]
    assert batches[0].keys() == batches[1].keys()
    assert batches[0]["offsets"] == batches[1]["offsets"]
    for key in ("x", "target", "in_region"):
        assert torch.equal(batches[0][key], batches[1][key])


def test_a_fit_prepares_its_training_meshes_without_the_interpolation(monkeypatch):
    from methods.learning import loop
    from methods.learning.config import resolve_config

    asked = []
    prepare = loop.prepare_samples

    def spy(cfg, samples, desc="prepare", **kw):
        asked.append((desc, kw.get("interpolation", True)))
        return prepare(cfg, samples, desc, **kw)

    monkeypatch.setattr(loop, "prepare_samples", spy)
    cfg = resolve_config("pointnet2", "region", "tiny", epochs=1)
    meshes = [bumpy_sphere(i) for i in range(3)]
    loop.train_model(cfg, LazySamples(meshes[:2]), LazySamples(meshes[2:]))
    assert sorted(asked) == [(" prepare train", False), (" prepare val", True)]
