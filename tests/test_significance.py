"""Paired differences of per-mesh F1 (reports.significance) on hand-made results tables."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from metrics.aggregate import bootstrap_mean_ci
from reports import significance as sig

REF = "schellingformer"


def rows(method: str, values: dict, *, seed: int = 0, metric: str = "f1", split: str = "test",
         perturbation: str = "none") -> list[dict]:
    """Long-format rows: one per mesh of `values` ({mesh_id: value})."""
    return [{"method": method, "dataset": "synthetic", "split": split, "mesh_id": mesh, "category": "star",
             "seed": seed, "perturbation": perturbation, "metric": metric, "value": v} for mesh, v in values.items()]


def frame(*parts: list[dict]) -> pd.DataFrame:
    return pd.DataFrame([r for part in parts for r in part])


def by_method(pairs: list[sig.PairedDifference]) -> dict[str, sig.PairedDifference]:
    return {p.method: p for p in pairs}


BASE = {f"m{i}": v for i, v in enumerate([0.9, 0.5, 0.7, 0.3, 0.6, 0.8, 0.4, 0.55])}


def test_mean_difference_matches_hand_computation():
    ref = {"a": 0.8, "b": 0.6, "c": 0.5, "d": 0.9}
    other = {"a": 0.7, "b": 0.65, "c": 0.2, "e": 0.1}  # d and e unpaired
    results = frame(rows(REF, ref), rows("other", other),
                    rows("other", {"a": 0.0}, split="train"),  # not test
                    rows("other", {"b": 0.0}, perturbation="noise"),  # not clean
                    rows("other", {"c": 0.0}, metric="tpr"))  # not F1
    (pair,) = sig.paired_differences(results, n_resamples=500, seed=3)
    diffs = np.array([0.8 - 0.7, 0.6 - 0.65, 0.5 - 0.2])  # meshes a, b, c
    assert pair.reference == REF and pair.method == "other"
    assert pair.n_meshes == 3
    assert pair.mean_diff == pytest.approx((0.1 - 0.05 + 0.3) / 3)
    expected = bootstrap_mean_ci(values=diffs, n_resamples=500, seed=3)
    assert (pair.ci_low, pair.ci_high) == pytest.approx((expected.low, expected.high))
    assert pair.seed_diffs == [] and pair.seed_sd is None
    assert (pair.n_seeds_ref, pair.n_seeds_other) == (1, 1)


def test_identical_method_has_zero_difference_and_keeps_zero():
    results = frame(rows(REF, BASE), rows("twin", BASE))
    (pair,) = sig.paired_differences(results)
    assert pair.mean_diff == 0.0 and pair.ci_low == 0.0 and pair.ci_high == 0.0
    assert not pair.excludes_zero


def test_uniformly_worse_method_excludes_zero():
    noisy = {m: v - 0.2 + (0.01 if i % 2 else -0.01) for i, (m, v) in enumerate(BASE.items())}
    results = frame(rows(REF, BASE), rows("worse", {m: v - 0.2 for m, v in BASE.items()}), rows("noisy", noisy))
    pairs = by_method(sig.paired_differences(results))
    worse = pairs["worse"]
    assert worse.mean_diff == pytest.approx(0.2)
    assert worse.ci_low == pytest.approx(0.2) and worse.ci_high == pytest.approx(0.2)
    assert worse.excludes_zero
    noisy_pair = pairs["noisy"]
    assert noisy_pair.excludes_zero and 0.19 <= noisy_pair.ci_low < 0.2 < noisy_pair.ci_high <= 0.21
    # the other way round the sign flips and zero is still excluded
    flipped = by_method(sig.paired_differences(results, reference="worse"))[REF]
    assert flipped.mean_diff == pytest.approx(-0.2) and flipped.excludes_zero


def test_mixed_differences_keep_zero():
    other = {m: v + (0.3 if i % 2 else -0.3) for i, (m, v) in enumerate(BASE.items())}
    (pair,) = sig.paired_differences(frame(rows(REF, BASE), rows("mixed", other)))
    assert pair.mean_diff == pytest.approx(0.0, abs=1e-12)
    assert pair.ci_low < 0 < pair.ci_high and not pair.excludes_zero


def test_seeds_are_averaged_per_mesh_before_pairing():
    # reference: seed 0 has meshes a and b, seed 1 only a. Averaged first: a = 0.5, b = 0.0;
    # pooling the three rows would give a mean of 1/3 over "3 meshes".
    results = frame(rows(REF, {"a": 1.0, "b": 0.0}, seed=0), rows(REF, {"a": 0.0}, seed=1),
                    rows("other", {"a": 0.0, "b": 0.0}))
    (pair,) = sig.paired_differences(results, n_resamples=300, seed=1)
    assert pair.n_meshes == 2
    assert pair.mean_diff == pytest.approx(0.25)
    pooled = results[results["method"] == REF]["value"].mean() - 0.0
    assert pooled == pytest.approx(1 / 3) and pair.mean_diff != pytest.approx(pooled)
    expected = bootstrap_mean_ci(values=np.array([0.5, 0.0]), n_resamples=300, seed=1)
    assert (pair.ci_low, pair.ci_high) == pytest.approx((expected.low, expected.high))
    # only the reference has several seeds: each of its seeds against the other's single seed
    assert (pair.n_seeds_ref, pair.n_seeds_other) == (2, 1)
    assert pair.seed_diffs == pytest.approx([0.5, 0.0])
    assert pair.seed_sd == pytest.approx(np.std([0.5, 0.0], ddof=1))


def test_seed_k_pairs_with_seed_k():
    ref = [{"a": 0.8, "b": 0.6}, {"a": 0.7, "b": 0.7}, {"a": 0.9, "b": 0.5}]
    other = [{"a": 0.5, "b": 0.5}, {"a": 0.6, "b": 0.4}, {"a": 0.2, "b": 0.6}]
    results = frame(*[rows(REF, v, seed=k) for k, v in enumerate(ref)],
                    *[rows("other", v, seed=k) for k, v in enumerate(other)])
    (pair,) = sig.paired_differences(results)
    expected = [np.mean([r[m] - o[m] for m in "ab"]) for r, o in zip(ref, other)]  # 0.2, 0.2, 0.3
    assert pair.seed_diffs == pytest.approx(expected)
    assert pair.seed_sd == pytest.approx(np.std(expected, ddof=1))
    assert (pair.n_seeds_ref, pair.n_seeds_other) == (3, 3)
    # mean over meshes of the seed-averaged difference
    mesh_diff = [np.mean([r[m] for r in ref]) - np.mean([o[m] for o in other]) for m in "ab"]
    assert pair.mean_diff == pytest.approx(np.mean(mesh_diff))


def test_only_the_other_method_has_several_seeds():
    results = frame(rows(REF, {"a": 0.6, "b": 0.6}),
                    rows("other", {"a": 0.5, "b": 0.3}, seed=0), rows("other", {"a": 0.1, "b": 0.3}, seed=4))
    (pair,) = sig.paired_differences(results)
    assert (pair.n_seeds_ref, pair.n_seeds_other) == (1, 2)
    assert pair.seed_diffs == pytest.approx([0.2, 0.4])
    assert pair.seed_sd == pytest.approx(np.std([0.2, 0.4], ddof=1))
    assert pair.mean_diff == pytest.approx(np.mean([0.6 - 0.3, 0.6 - 0.3]))


def test_reference_absent_and_unpaired_methods():
    assert sig.paired_differences(frame(rows("a", BASE), rows("b", BASE))) == []
    results = frame(rows(REF, {"a": 0.5}), rows("elsewhere", {"z": 0.5}), rows("b", {"a": 0.25}),
                    rows("schellingformer[features=xyz,laplacian=off]", {"a": 0.5}))
    pairs = sig.paired_differences(results)
    assert [p.method for p in pairs] == ["b", "schellingformer[features=xyz,laplacian=off]"]
    single = pairs[0]
    assert single.n_meshes == 1 and single.mean_diff == pytest.approx(0.25)
    assert not single.excludes_zero  # one mesh: no interval to speak of
    ordered = sig.paired_differences(results, methods=["schellingformer[features=xyz,laplacian=off]", "b", "nope"])
    assert [p.method for p in ordered] == ["schellingformer[features=xyz,laplacian=off]", "b"]
    table = sig.as_frame(pairs)
    assert list(table.columns) == list(sig.PairedDifference.__dataclass_fields__)
    assert table["mean_diff"].tolist() == pytest.approx([0.25, 0.0])
