"""A run's samples kept in the geometry cache (`bench.sample_store`): stored and read back array
for array, let go one by one as the dataset is walked, and the same results as samples held in
memory."""
from __future__ import annotations

import gc
import pickle
import weakref

import numpy as np
import pytest

from bench.cache import GeometryCache
from bench.config import RunConfig
from bench.mesh_evaluator import EvalParams, MeshEvaluator
from bench.runner import prepare_data, run
from bench.sample_store import CachedSample, SampleMissing, record_samples, sample_key
from bench.validation_views import ValidationView, _Budget
from shapes.sample import Sample
from shapes.sample_record import record_of
from tests.meshes import bumpy_sphere


def _sample(seed: int, *, shipped: bool = False) -> Sample:
    base = bumpy_sphere(seed)
    if not shipped:
        return base
    n = base.mesh.n_vertices  # an id other than the mesh's name: both must come back
    return Sample(f"id{seed}", base.category, base.mesh, base.gt_points,
                  gt_heatmap=np.linspace(0.0, 1.0, n), gt_votes=np.arange(1.0, len(base.gt_points) + 1))


def test_a_stored_sample_reads_back_array_for_array(tmp_path):
    sample = _sample(3, shipped=True)
    [record] = record_samples([sample], GeometryCache(tmp_path))
    assert isinstance(record.source, CachedSample) and record.has_heatmap
    back = record.load()
    assert back is not sample
    assert (back.mesh_id, back.category, back.mesh.name) == (sample.mesh_id, sample.category, sample.mesh.name)
    assert back.mesh_id != back.mesh.name
    assert back.mesh.vertices.tobytes() == sample.mesh.vertices.tobytes()
    assert back.mesh.faces.tobytes() == sample.mesh.faces.tobytes()
    assert back.mesh.content_hash == sample.mesh.content_hash == record.content_hash
    assert back.mesh.identity_hash == sample.mesh.identity_hash
    for name in ("gt_points", "gt_heatmap", "gt_votes"):
        assert np.array_equal(getattr(back, name), getattr(sample, name))
    plain = record_samples([_sample(3)], GeometryCache(tmp_path))[0].load()
    assert plain.gt_heatmap is None and plain.gt_votes is None


def test_other_gt_is_another_entry(tmp_path):
    sample = _sample(1)
    moved = Sample(sample.mesh_id, sample.category, sample.mesh, sample.gt_points[::-1].copy())
    assert sample_key(sample) != sample_key(moved)
    cache = GeometryCache(tmp_path)
    first, second = record_samples([sample, moved], cache)
    assert first.load().gt_points.tolist() == sample.gt_points.tolist()
    assert second.load().gt_points.tolist() == moved.gt_points.tolist()


def test_each_sample_is_let_go_before_the_next_is_made(tmp_path):
    alive: list[weakref.ref] = []

    def walk():
        for seed in range(4):
            assert all(ref() is None for ref in alive), "an earlier sample is still held"
            sample = _sample(seed)
            alive.append(weakref.ref(sample))
            yield sample
            del sample

    records = record_samples(walk(), GeometryCache(tmp_path))
    gc.collect()
    assert len(records) == 4 and all(ref() is None for ref in alive)
    assert len(pickle.dumps(records)) < 4 * 2000  # ids, GT points and a cache key each: no mesh


@pytest.mark.parametrize("cache", [None, "disabled"])
def test_without_a_cache_the_records_hold_their_samples(tmp_path, cache):
    samples = [_sample(0), _sample(1)]
    records = record_samples(samples, None if cache is None else GeometryCache(tmp_path, enabled=False))
    assert [r.source for r in records] == samples and not any(tmp_path.iterdir())


def test_a_sample_gone_from_the_cache_is_named(tmp_path):
    cache = GeometryCache(tmp_path)
    [record] = record_samples([_sample(2)], cache)
    assert isinstance(record.source, CachedSample)
    path = cache.path_for(record.source.key)
    path.unlink()
    with pytest.raises(SampleMissing, match=str(path.name)):
        record.load()


def test_a_validation_view_of_a_record_holds_no_mesh_between_rounds(tmp_path):
    sample = _sample(4)
    [stored] = record_samples([sample], GeometryCache(tmp_path))
    loads = []

    class Counted:
        def load(self) -> Sample:
            loads.append(1)
            return stored.load()

    record = record_of(sample, Counted())
    params = EvalParams()
    saliency = sample.mesh.vertices[:, 0] + 0.1 * np.random.default_rng(0).standard_normal(sample.mesh.n_vertices)
    expected = MeshEvaluator(sample, params).grid_f1(saliency)
    view = ValidationView(record, params, _Budget(resident_bytes=0, field_bytes=0))
    for _ in range(3):
        assert view.grid_f1(saliency) == expected
        assert view._solver is None  # not resident: the solver and its mesh are dropped after each round
    assert len(loads) == 3  # built once, then loaded again only to rebuild the solver (rounds 2 and 3)


def _config(**kw) -> RunConfig:
    return RunConfig(methods=("random", "curvature"), dataset="synthetic-v1", n_shapes=12, seeds=(0,), **kw)


def test_prepared_data_holds_records_of_the_cache(tmp_path):
    with pytest.warns(UserWarning):  # the tiny splits are flagged
        data = prepare_data(_config(), cache=GeometryCache(tmp_path / "cache"))
    every = data.fit + data.tune + data.test
    assert len(every) == 12 and all(isinstance(r.source, CachedSample) for r in every)
    assert len(pickle.dumps(data)) < 12 * 2000
    with pytest.warns(UserWarning):
        held = prepare_data(_config(), cache=None)
    assert all(isinstance(r.source, Sample) for r in held.fit + held.tune + held.test)
    assert [r.mesh_id for r in held.test] == [r.mesh_id for r in data.test]


@pytest.mark.slow
def test_a_run_from_stored_samples_scores_as_one_from_samples_in_memory(tmp_path):
    with pytest.warns(UserWarning):
        stored = run(_config(), tmp_path / "stored", cache=GeometryCache(tmp_path / "cache"), log=lambda m: None)
    with pytest.warns(UserWarning):
        held = run(_config(), tmp_path / "held", cache=GeometryCache(tmp_path / "off", enabled=False),
                   log=lambda m: None)
    assert stored.read_text() == held.read_text()
    assert not any((tmp_path / "off").glob("*"))


def test_perturbed_test_sets_hold_stored_records_of_the_perturbed_copies(tmp_path):
    from bench.robustness import perturbed_test_sets, transfer_summary
    from shapes.perturb import Perturbation, perturb_sample

    cache = GeometryCache(tmp_path / "cache")
    with pytest.warns(UserWarning):
        data = prepare_data(_config(), cache=cache)
    noise = Perturbation("noise", 0.01)
    [made] = perturbed_test_sets(data, [noise], 3, jobs=1, cache=cache).values()
    assert len(made) == len(data.test) and all(isinstance(ps.sample.source, CachedSample) for ps in made)
    for ps, clean in zip(made, data.test, strict=True):
        direct = perturb_sample(clean.load(), noise, 3, None)
        back = ps.sample.load()
        assert ps.clean_id == clean.mesh_id and back.mesh_id == direct.sample.mesh_id
        assert back.mesh.content_hash == direct.sample.mesh.content_hash
        assert back.gt_points.tolist() == direct.sample.gt_points.tolist()
    assert transfer_summary(made)["faces_mean"] == np.mean([ps.sample.load().mesh.n_faces for ps in made])
