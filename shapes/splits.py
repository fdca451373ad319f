"""Seeded, category-stratified train/test splits (docs/protocol.md section 5)."""
from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from typing import TypeVar

import numpy as np

from shapes.sample_record import Named

S = TypeVar("S", bound=Named)  # a Sample or a SampleRecord: only mesh_id and category are read

TEST_FRACTION = 0.15  # 3 of 20 per category: the 340/60 split of the Chen 2012 data


def stratified_split(samples: Sequence[S], *, seed: int, test_fraction: float = TEST_FRACTION
                     ) -> dict[str, list[S]]:
    """Split samples into "train" and "test", the same fraction from every category.

    Within a category, samples are ordered by mesh_id, permuted by a generator seeded with
    (seed, category), and the first round(test_fraction * n) go to test (at least one when
    the category has two or more samples). Independent of input order.

    Returns:
        {"train": [...], "test": [...]} each sorted by (category, mesh_id).
    """
    by_category: dict[str, list[S]] = defaultdict(list)
    for sample in samples:
        by_category[sample.category].append(sample)
    train: list[S] = []
    test: list[S] = []
    for category in sorted(by_category):
        members = sorted(by_category[category], key=lambda s: s.mesh_id)
        n_test = int(round(test_fraction * len(members)))
        n_test = min(max(n_test, 1), len(members) - 1) if len(members) >= 2 else 0
        entropy = [seed] + [ord(c) for c in category]
        order = np.random.default_rng(np.random.SeedSequence(entropy)).permutation(len(members))
        chosen = set(order[:n_test].tolist())
        for i, sample in enumerate(members):
            (test if i in chosen else train).append(sample)
    key = lambda s: (s.category, s.mesh_id)  # noqa: E731
    return {"train": sorted(train, key=key), "test": sorted(test, key=key)}


def carve_validation(samples: Sequence[S], *, seed: int, fraction: float = 0.1) -> tuple[list[S], list[S]]:
    """Split a training list into (train, validation), stratified like `stratified_split`."""
    parts = stratified_split(samples, seed=seed + 7919, test_fraction=fraction)
    return parts["train"], parts["test"]


def tuning_split(samples: Sequence[S], *, seed: int, fraction: float) -> tuple[list[S], list[S]]:
    """(fit, tune): the tuning split carved from a training list, stratified like
    `stratified_split`; when every category is a singleton (tiny smoke runs), a seeded
    max(1, round(fraction * n)) of all samples instead. Empty only for fewer than 2 samples."""
    fit, tune = carve_validation(samples, seed=seed, fraction=fraction)
    if tune or len(samples) < 2:
        return fit, tune
    ordered = sorted(samples, key=lambda s: (s.category, s.mesh_id))
    n_tune = min(len(ordered) - 1, max(1, int(round(fraction * len(ordered)))))
    chosen = set(np.random.default_rng([seed, 7919]).permutation(len(ordered))[:n_tune].tolist())
    return ([s for i, s in enumerate(ordered) if i not in chosen], [s for i, s in enumerate(ordered) if i in chosen])
