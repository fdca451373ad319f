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
