"""Paired differences of per-mesh F1 (reports.significance) on hand-made results tables."""
from __future__ import annotations

from dataclasses import asdict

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
    expected = [np.mean([r[m] - o[m] for m in "ab"]) for r, o in zip(ref, other, strict=True)]  # 0.2, 0.2, 0.3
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


# ---------------------------------------------------------------- like-for-like groups

SF_BCE = "schellingformer-bce"
OFFSETS = {REF: 0.0, SF_BCE: -0.1, "pointnet2": -0.25, "pointnet2-sphm": -0.05, "dgcnn": -0.2,
           "dgcnn-sphm": -0.15, "random": -0.4, "msg": -0.3}  # per-mesh F1 = BASE + offset, every mesh


def offset_results(offsets: dict[str, float], seeds: int = 2) -> pd.DataFrame:
    """Each method at BASE + its offset on every mesh and seed: every paired difference is a constant."""
    return frame(*[rows(m, {k: v + off for k, v in BASE.items()}, seed=s) for m, off in offsets.items()
                   for s in range(seeds)])


def triples(pairs: list[sig.PairedDifference]) -> list[tuple[str, str, str]]:
    return [(p.group, p.reference, p.method) for p in pairs]


def test_pairs_are_grouped_by_training_loss():
    pairs = sig.grouped_differences(offset_results(OFFSETS), n_resamples=200)
    assert triples(pairs) == [
        ("architecture, region loss", REF, "pointnet2-sphm"), ("architecture, region loss", REF, "dgcnn-sphm"),
        ("architecture, BCE loss", SF_BCE, "pointnet2"), ("architecture, BCE loss", SF_BCE, "dgcnn"),
        ("loss, same network", REF, SF_BCE), ("loss, same network", "pointnet2-sphm", "pointnet2"),
        ("loss, same network", "dgcnn-sphm", "dgcnn"),
        ("against classical", REF, "random"), ("against classical", REF, "msg"),
        ("against classical", SF_BCE, "random"), ("against classical", SF_BCE, "msg")]
    for p in pairs:
        expected = OFFSETS[p.reference] - OFFSETS[p.method]
        assert p.mean_diff == pytest.approx(expected), (p.reference, p.method)
        assert (p.ci_low, p.ci_high) == pytest.approx((expected, expected))  # constant difference
        assert p.excludes_zero and p.n_meshes == len(BASE) and (p.n_seeds_ref, p.n_seeds_other) == (2, 2)
        assert p.seed_diffs == pytest.approx([expected, expected]) and p.seed_sd == pytest.approx(0.0)
    got = {(p.reference, p.method): p.mean_diff for p in pairs}
    assert got[(SF_BCE, "pointnet2")] == pytest.approx(0.15) and got[(REF, "dgcnn-sphm")] == pytest.approx(0.15)
    assert got[("pointnet2-sphm", "pointnet2")] == pytest.approx(0.2) and got[(REF, SF_BCE)] == pytest.approx(0.1)
    # the display order decides the order within a group, never the group order
    order = ["msg", "random", "dgcnn", "dgcnn-sphm", "pointnet2", "pointnet2-sphm", SF_BCE, REF]
    reordered = triples(sig.grouped_differences(offset_results(OFFSETS), methods=order, n_resamples=200))
    assert reordered[:2] == [("architecture, region loss", REF, "dgcnn-sphm"),
                             ("architecture, region loss", REF, "pointnet2-sphm")]
    assert reordered[4:7] == [("loss, same network", REF, SF_BCE), ("loss, same network", "dgcnn-sphm", "dgcnn"),
                              ("loss, same network", "pointnet2-sphm", "pointnet2")]


def test_grouped_pair_has_the_single_pair_statistics():
    ref = [{"a": 0.8, "b": 0.6, "c": 0.4}, {"a": 0.7, "b": 0.7, "c": 0.1}]
    other = [{"a": 0.5, "b": 0.5, "c": 0.3}, {"a": 0.6, "b": 0.2, "c": 0.35}]
    results = frame(*[rows(SF_BCE, v, seed=k) for k, v in enumerate(ref)],
                    *[rows("dgcnn", v, seed=k) for k, v in enumerate(other)])
    (grouped,) = sig.grouped_differences(results, n_resamples=300, seed=5)
    (single,) = sig.paired_differences(results, reference=SF_BCE, n_resamples=300, seed=5)
    assert grouped.group == "architecture, BCE loss" and single.group is None
    assert asdict(grouped) == {**asdict(single), "group": "architecture, BCE loss"}


def test_runs_without_the_bce_schellingformer_have_fewer_rows():
    offsets = {m: v for m, v in OFFSETS.items() if m != SF_BCE}
    pairs = sig.grouped_differences(offset_results(offsets, seeds=1), n_resamples=200)
    assert triples(pairs) == [
        ("architecture, region loss", REF, "pointnet2-sphm"), ("architecture, region loss", REF, "dgcnn-sphm"),
        ("loss, same network", "pointnet2-sphm", "pointnet2"), ("loss, same network", "dgcnn-sphm", "dgcnn"),
        ("against classical", REF, "random"), ("against classical", REF, "msg"),
        ("across losses", REF, "pointnet2"), ("across losses", REF, "dgcnn")]
    assert pairs[-1].mean_diff == pytest.approx(0.2)
    marked = sig.like_for_like(pairs)
    assert "pointnet2" not in marked and "dgcnn" not in marked  # no SchellingFormer on BCE to compare with
    assert {m: p.reference for m, p in marked.items()} == {"pointnet2-sphm": REF, "dgcnn-sphm": REF,
                                                           "random": REF, "msg": REF}
    # only the BCE SchellingFormer: it is the reference of the classical rows too
    only_bce = sig.grouped_differences(offset_results({SF_BCE: 0.0, "dgcnn": -0.1, "random": -0.3}, seeds=1))
    assert triples(only_bce) == [("architecture, BCE loss", SF_BCE, "dgcnn"), ("against classical", SF_BCE, "random")]
    assert sig.grouped_differences(frame(rows("random", BASE), rows("msg", BASE))) == []


def test_like_for_like_is_the_schellingformer_on_the_same_loss():
    pairs = sig.grouped_differences(offset_results(OFFSETS), n_resamples=200)
    chosen = sig.like_for_like(pairs)
    assert {m: p.reference for m, p in chosen.items()} == {
        "pointnet2-sphm": REF, "dgcnn-sphm": REF, "pointnet2": SF_BCE, "dgcnn": SF_BCE, "random": REF, "msg": REF}
    assert chosen["pointnet2"].mean_diff == pytest.approx(0.15)  # not schellingformer − pointnet2 = 0.25
    assert REF not in chosen and SF_BCE not in chosen


def test_variants_take_their_base_loss_unless_they_set_one():
    ablation = "schellingformer[features=xyz,laplacian=off]"
    assert sig.training_kind(ablation) == sig.TrainingKind(registered=True, learned=True, loss="region",
                                                           architecture="schellingformer", plain=False)
    assert sig.training_kind("schellingformer[loss=bce]").loss == "bce"
    assert sig.training_kind("schellingformer[loss=bce]").plain
    assert sig.training_kind("dgcnn").loss == "bce" and sig.training_kind("pointnet2-sphm").loss == "region"
    assert sig.training_kind("msg") == sig.TrainingKind(registered=True, learned=False, loss=None, architecture=None,
                                                        plain=True)
    assert not sig.training_kind("imported").registered and not sig.training_kind("bad[x]").registered
    # a plain loss=bce variant stands in for schellingformer-bce; an ablation is compared on its own loss
    plan = sig.comparison_plan([REF, "schellingformer[loss=bce]", ablation, "dgcnn", "dgcnn-sphm", "imported"])
    assert plan == [
        sig.Comparison("architecture, region loss", REF, "dgcnn-sphm"),
        sig.Comparison("architecture, BCE loss", "schellingformer[loss=bce]", "dgcnn"),
        sig.Comparison("loss, same network", REF, "schellingformer[loss=bce]"),
        sig.Comparison("loss, same network", "dgcnn-sphm", "dgcnn"),
        sig.Comparison("SchellingFormer variant", REF, ablation),
        sig.Comparison("other method", REF, "imported")]
    with_registered = sig.comparison_plan([REF, "schellingformer[loss=bce]", SF_BCE])
    assert with_registered == [sig.Comparison("loss, same network", REF, SF_BCE),
                               sig.Comparison("SchellingFormer variant", SF_BCE, "schellingformer[loss=bce]")]


def test_every_method_but_the_floors_is_paired_against_each_shape_prior():
    offsets = {**OFFSETS, "centroid": 0.05, "agd": 0.12}
    pairs = [p for p in sig.grouped_differences(offset_results(offsets), n_resamples=200)
             if p.group == sig.GROUP_FLOOR]
    non_floors = [m for m in offsets if m not in ("random", "centroid", "agd")]
    assert sorted((p.reference, p.method) for p in pairs) == sorted(
        (m, prior) for prior in ("centroid", "agd") for m in non_floors)
    for p in pairs:
        assert p.mean_diff == pytest.approx(offsets[p.reference] - offsets[p.method])
    assert "centroid" in sig.like_for_like(pairs + sig.grouped_differences(offset_results(offsets), n_resamples=200))
    assert all(p.group != sig.GROUP_FLOOR for p in sig.like_for_like(
        sig.grouped_differences(offset_results(offsets), n_resamples=200)).values())


def test_resized_networks_form_the_equal_capacity_group():
    """A baseline widened to SchellingFormer's size is compared with the SchellingFormer on its
    loss under "architecture at equal capacity", and a SchellingFormer at the baselines' size
    with each plain baseline on its loss; a resized SchellingFormer is no row's reference."""
    small, wide = "schellingformer-bce[width=0.22]", "dgcnn[width=1.6,dgcnn_emb=512]"
    assert sig.training_kind(wide).resized and sig.training_kind(small).resized
    assert not sig.training_kind("dgcnn[k=10]").resized and not sig.training_kind("dgcnn").resized
    plan = sig.comparison_plan([SF_BCE, "dgcnn", small, wide])
    assert plan == [
        sig.Comparison("architecture, BCE loss", SF_BCE, "dgcnn"),
        sig.Comparison(sig.GROUP_CAPACITY, SF_BCE, wide),
        sig.Comparison(sig.GROUP_CAPACITY, small, "dgcnn"),
        sig.Comparison("SchellingFormer variant", SF_BCE, small)]
    offsets = {SF_BCE: 0.30, "dgcnn": 0.25, small: 0.28, wide: 0.26}
    pairs = sig.grouped_differences(offset_results(offsets), n_resamples=200)
    capacity = {(p.reference, p.method): p.mean_diff for p in pairs if p.group == sig.GROUP_CAPACITY}
    assert capacity == {(SF_BCE, wide): pytest.approx(0.04), (small, "dgcnn"): pytest.approx(0.03)}
    marks = sig.like_for_like(pairs)
    assert marks["dgcnn"].reference == SF_BCE and marks[wide].reference == SF_BCE
