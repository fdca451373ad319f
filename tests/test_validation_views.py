"""The per-round validation views (`bench.validation_views`): the grid F1 of `MeshEvaluator`
bit for bit, whatever the budgets, with each mesh's weight-independent work done once."""
from __future__ import annotations

import numpy as np
import pytest

from bench.mesh_evaluator import EvalParams, MeshEvaluator
from bench.runner import TunedF1Score
from bench.validation_views import reset_views, validation_view, view_counts
from shapes.poor_meshes import uv_capsule
from tests.meshes import bumpy_sphere


@pytest.fixture(autouse=True)
def fresh_views():
    reset_views()
    yield
    reset_views()


def _maps(sample, n: int, seed: int = 0) -> list[np.ndarray]:
    """Smooth maps with noise (many separated maxima) and one with plateaus (saliency ties)."""
    rng = np.random.default_rng(seed)
    v = sample.mesh.vertices
    maps = [v @ rng.normal(size=3) + 0.3 * rng.standard_normal(len(v)) for _ in range(n - 1)]
    return [*maps, np.round(v[:, 0] * 4) / 4]


@pytest.mark.parametrize("geodesic", ["heat", "steiner"])
@pytest.mark.parametrize("resident_bytes", [2 ** 40, 0])
@pytest.mark.parametrize("field_bytes", [2 ** 40, 0])
def test_grid_f1_equals_the_evaluators_in_every_round(geodesic, resident_bytes, field_bytes):
    reset_views(resident_bytes=resident_bytes, field_bytes=field_bytes)
    params = EvalParams(geodesic=geodesic)
    samples = [bumpy_sphere(0), bumpy_sphere(1, subdivisions=3)]
    for sample in samples:
        maps = _maps(sample, 4)
        expected = [MeshEvaluator(sample, params).grid_f1(m) for m in maps]
        for _round in range(2):  # the second round reads what the first kept
            assert [validation_view(sample, params).grid_f1(m) for m in maps] == expected


def test_a_mesh_that_falls_back_to_steiner_keeps_its_backend_when_rebuilt():
    reset_views(resident_bytes=0)
    sample, params = uv_capsule(), EvalParams()
    maps = _maps(sample, 3, seed=4)
    with pytest.warns(UserWarning, match="Steiner"):
        expected = [MeshEvaluator(sample, params).grid_f1(m) for m in maps]
    with pytest.warns(UserWarning, match="Steiner"):  # the guard runs once, at the first build
        first = [validation_view(sample, params).grid_f1(m) for m in maps]
    assert first == expected
    assert [validation_view(sample, params).grid_f1(m) for m in _maps(sample, 3, seed=5)] == \
        [MeshEvaluator(sample, params).grid_f1(m) for m in _maps(sample, 3, seed=5)]


def test_a_repeated_round_solves_nothing_and_builds_no_solver():
    reset_views(resident_bytes=0)  # not resident: a miss would need a rebuild
    params, sample = EvalParams(), bumpy_sphere(2, subdivisions=3)
    saliency = _maps(sample, 1)[0]
    validation_view(sample, params).grid_f1(saliency)
    before = view_counts()
    assert before["solvers_built"] == 1 and before["fields_solved"] > 0
    validation_view(sample, params).grid_f1(saliency)
    after = view_counts()
    assert after["solvers_built"] == 1 and after["fields_solved"] == before["fields_solved"]
    # every field the first round asked for (solved or already kept) is read from the views
    assert after["fields_kept"] - before["fields_kept"] == before["fields_kept"] + before["fields_solved"]
    # a new map whose points differ rebuilds the (non-resident) solver once for that mesh
    validation_view(sample, params).grid_f1(-saliency)
    assert view_counts()["solvers_built"] == 2


def test_kept_fields_are_a_truncated_fraction_of_dense_ones():
    params, sample = EvalParams(), bumpy_sphere(3, subdivisions=4)
    view = validation_view(sample, params)
    view.grid_f1(_maps(sample, 1)[0])
    kept = view_counts()["fields_solved"]
    dense = kept * 8 * sample.mesh.n_vertices
    assert view.nbytes - view.gt_fields.nbytes < 0.5 * dense


def test_tuned_f1_score_counts_its_own_rounds():
    params, samples = EvalParams(), [bumpy_sphere(0), bumpy_sphere(1)]
    maps = [_maps(s, 1)[0] for s in samples]
    TunedF1Score(samples, params)(maps)
    score = TunedF1Score(samples, params)  # a second unit in the same process
    value = score(maps)
    counts = score.counts()
    assert counts["fields_kept"] > 0 and counts["fields_solved"] == 0 and counts["solvers_built"] == 0
    assert counts["kept_field_bytes"] == view_counts()["kept_field_bytes"] > 0
    grids = [MeshEvaluator(s, params).grid_f1(m) for s, m in zip(samples, maps, strict=True)]
    assert value == score.combine(grids)


def test_a_full_field_budget_drops_only_the_fields_a_round_did_not_read():
    params, sample = EvalParams(), bumpy_sphere(2, subdivisions=3)
    first = _maps(sample, 2, seed=8)[0]
    view = validation_view(sample, params)
    view.grid_f1(first)
    used = view_counts()["kept_field_bytes"]
    reset_views(field_bytes=used)  # full after one round
    view = validation_view(sample, params)
    view.grid_f1(first)
    kept_after_first = set(view._fields)
    second = -first
    expected = MeshEvaluator(sample, params).grid_f1(second)
    assert view.grid_f1(second) == expected
    read = view._read
    assert set(view._fields) <= read and view_counts()["kept_field_bytes"] <= used + 1
    assert kept_after_first - read, "the second map reads other points"


def test_the_resident_budget_shares_a_quarter_of_the_memory_between_the_trainings():
    from bench.validation_views import RESIDENT_SOLVER_BYTES, resident_budget

    gib = 2 ** 30
    assert resident_budget(2, memory_bytes=24 * gib) == RESIDENT_SOLVER_BYTES  # 3 GiB each: capped
    assert resident_budget(16, memory_bytes=64 * gib) == gib
    assert resident_budget(0, memory_bytes=4 * gib) == gib  # at least one training
    assert 0 < resident_budget(2) <= RESIDENT_SOLVER_BYTES  # this machine's memory


def test_a_lower_resident_budget_admits_no_more_solvers_and_changes_no_number():
    from bench.validation_views import set_resident_budget

    params = EvalParams()
    first, second = bumpy_sphere(0), bumpy_sphere(1, subdivisions=3)
    assert validation_view(first, params).resident
    set_resident_budget(0)
    view = validation_view(second, params)
    assert validation_view(first, params).resident and not view.resident
    saliency = _maps(second, 1)[0]
    assert view.grid_f1(saliency) == MeshEvaluator(second, params).grid_f1(saliency)
