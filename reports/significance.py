"""Paired differences of per-mesh F1: a reference minus each method, in like-for-like groups by loss.

For a reference method (default ``schellingformer``) and each other method of a run, on the
clean test rows (``split == "test"``, ``perturbation == "none"``, ``metric == "f1"``):

1. each method's per-mesh F1 is averaged over that method's seeds;
2. the two (N,) per-mesh vectors are paired by ``mesh_id`` over the meshes both methods have,
   and the difference vector d = reference − other is formed;
3. the mean of d gets a 95% paired bootstrap CI: mesh indices of d are resampled
   (`metrics.aggregate.bootstrap_mean_ci`, with the run's ``eval.bootstrap_resamples`` and
   ``eval.bootstrap_seed``). ``excludes_zero`` is True when that CI does not contain 0 (never
   for fewer than 2 paired meshes, where the CI collapses to the mean).

The spread over seeds: when both methods have two or more seeds in common, seed k of the
reference is paired with seed k of the other (mean over their common meshes of the per-mesh
difference), and the sd (ddof=1) of these per-seed differences is reported. When only one of
the two has several seeds, each of its seeds is paired with the other's single seed. With one
seed each there is no spread (``seed_diffs`` empty, ``seed_sd`` None).

Methods that share no test mesh with the reference are left out. Ablation variants
(``schellingformer[...]``) are included when the run holds them.

Like-for-like comparisons (`grouped_differences`, the report's headline): each pair of a run
gets a group from the methods' training loss and network (`methods.registry`: ``loss``,
``architecture``; a variant ``name[...]`` has its base's, unless it sets ``loss=...``). The
references are the SchellingFormer on each loss: ``schellingformer`` (region loss) and
``schellingformer-bce`` (BCE); a plain variant such as ``schellingformer[loss=bce]`` stands in
for a registered name the run lacks. Groups, in this order:

- "architecture, region loss": ``schellingformer`` minus each other network on the region loss
  (pointnet2-sphm, dgcnn-sphm);
- "architecture, BCE loss": ``schellingformer-bce`` minus each other network on BCE (pointnet2,
  dgcnn);
- "architecture at equal capacity": the SchellingFormer on a loss minus each other network
  on it resized to its size, and a resized SchellingFormer (at the baselines' size) minus each
  plain other network on its loss; a resized variant sets only ``width`` / ``dgcnn_emb``
  (`methods.registry.CAPACITY_METHODS`, their parameter counts in the training-budget table);
- "loss, same network": per network with both losses in the run, its region-loss model minus
  its BCE model (schellingformer − schellingformer-bce, pointnet2-sphm − pointnet2,
  dgcnn-sphm − dgcnn), SchellingFormer first, then the run's order;
- "against classical": each reference (region first) minus each classical method;
- "SchellingFormer variant": a SchellingFormer variant (ablation) against the reference on its loss;
- "across losses": a learned method without a SchellingFormer on its loss in the run, against
  the one on the other loss (network and loss both differ);
- "other method": a method outside the registry (e.g. imported predictions) against the region
  reference (the BCE one without it);
- "against a shape prior": every method that is not a floor (classical, learned, imported) minus
  each shape-agnostic prior of the run (registry ``floor="prior"``: centroid, agd). A classical
  baseline that cannot beat them measures what the dataset's landmarks share with the prior.

`like_for_like` picks per method the pair that Table 1's mark refers to. Pure functions, no disk.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import NamedTuple

import pandas as pd

from methods.registry import CAPACITY_OPTIONS, REGISTRY, UnknownMethodError, parse_method_ref
from metrics import paired
from metrics.paired import METRIC, PairedDifference, paired_difference
from metrics.rows import clean_test_rows

REFERENCE = "schellingformer"
REFERENCE_BCE = "schellingformer-bce"
REFERENCE_ARCHITECTURE = "schellingformer"

LOSSES = ("region", "bce")  # the losses with a SchellingFormer reference, headline order
ARCHITECTURE_GROUPS = {"region": "architecture, region loss", "bce": "architecture, BCE loss"}
GROUP_CAPACITY = "architecture at equal capacity"
GROUP_LOSS = "loss, same network"
GROUP_CLASSICAL = "against classical"
GROUP_VARIANT = "SchellingFormer variant"
GROUP_ACROSS = "across losses"
GROUP_OTHER = "other method"
GROUP_FLOOR = "against a shape prior"
GROUPS = (*ARCHITECTURE_GROUPS.values(), GROUP_CAPACITY, GROUP_LOSS, GROUP_CLASSICAL, GROUP_VARIANT, GROUP_ACROSS,
          GROUP_OTHER, GROUP_FLOOR)


def paired_differences(results: pd.DataFrame, *, reference: str = REFERENCE, **options) -> list[PairedDifference]:
    """`metrics.paired.paired_differences` with the report's default reference (SchellingFormer)."""
    return paired.paired_differences(results, reference=reference, **options)


# ---------------------------------------------------------------- like-for-like groups


@dataclass(frozen=True)
class TrainingKind:
    """What the grouping needs to know of a method name (`training_kind`)."""

    registered: bool  # its base name is in methods.registry
    learned: bool
    loss: str | None  # "region" | "bce" | a variant's loss=...; None for classical and unregistered methods
    architecture: str | None
    plain: bool  # no variant option other than loss=...
    floor: str | None = None  # the registry's floor kind: "chance", "prior" or None
    resized: bool = False  # a learned variant that sets only its size (methods.registry.CAPACITY_OPTIONS)


def training_kind(method: str) -> TrainingKind:
    """Registry loss and network of `method`, a variant taking its base's unless it sets loss=..."""
    try:
        base, options = parse_method_ref(method)
    except UnknownMethodError:
        base, options = method, {}
    spec = REGISTRY.get(base)
    if spec is None:
        return TrainingKind(registered=False, learned=False, floor=None, loss=None, architecture=None,
                            plain=not options)
    loss = str(options["loss"]) if spec.learned and "loss" in options else spec.loss
    return TrainingKind(registered=True, learned=spec.learned, floor=spec.floor, loss=loss,
                        architecture=spec.architecture, plain=not set(options) - {"loss"},
                        resized=spec.learned and bool(options) and set(options) <= CAPACITY_OPTIONS)


class Comparison(NamedTuple):
    group: str
    reference: str
    method: str


def _plain_model(methods: list[str], kinds: dict[str, TrainingKind], architecture: str, loss: str) -> str | None:
    """The run's plain model of `architecture` on `loss`: a registered name before a bracketed variant."""
    found = [m for m in methods if kinds[m].plain and kinds[m].architecture == architecture and kinds[m].loss == loss]
    found.sort(key=lambda m: "[" in m)
    return found[0] if found else None


def references(methods: list[str]) -> dict[str, str]:
    """{loss: the SchellingFormer trained on it} among `methods`, losses in LOSSES order."""
    kinds = {m: training_kind(m) for m in methods}
    found = {loss: _plain_model(methods, kinds, REFERENCE_ARCHITECTURE, loss) for loss in LOSSES}
    return {loss: m for loss, m in found.items() if m is not None}


def _loss_pairs(methods: list[str], kinds: dict[str, TrainingKind]) -> list[Comparison]:
    """Per network with a plain model on both losses: region-loss model minus BCE model."""
    networks = list(dict.fromkeys([REFERENCE_ARCHITECTURE] + [kinds[m].architecture for m in methods
                                                              if kinds[m].learned]))
    out = []
    for network in networks:
        region, bce = (_plain_model(methods, kinds, network, loss) for loss in ("region", "bce"))
        if region and bce:
            out.append(Comparison(GROUP_LOSS, region, bce))
    return out


def _resized_reference_pairs(methods: list[str], kinds: dict[str, TrainingKind]) -> list[Comparison]:
    """A resized SchellingFormer (e.g. at the baselines' size) minus each plain other network
    on its loss: the architecture question at equal capacity."""
    out = []
    for small in methods:
        kind = kinds[small]
        if not (kind.resized and kind.architecture == REFERENCE_ARCHITECTURE):
            continue
        out += [Comparison(GROUP_CAPACITY, small, m) for m in methods
                if kinds[m].learned and kinds[m].plain and kinds[m].loss == kind.loss
                and kinds[m].architecture != REFERENCE_ARCHITECTURE]
    return out


def comparison_plan(methods: list[str]) -> list[Comparison]:
    """Every (group, reference, method) of a run with `methods` (see the module docstring), by group.

    Args:
        methods: the run's method names, in display order (the order within each group).
    Returns:
        The comparisons, GROUPS order, stable within a group.
    """
    methods = list(dict.fromkeys(methods))
    kinds = {m: training_kind(m) for m in methods}
    refs = references(methods)
    primary = next(iter(refs.values()), None)
    classical = [m for m in methods if kinds[m].registered and not kinds[m].learned]
    plan = [Comparison(GROUP_CLASSICAL, ref, m) for ref in refs.values() for m in classical]
    for m in methods:
        kind = kinds[m]
        if m in refs.values() or m in classical:
            continue
        if not kind.registered:
            group, ref = GROUP_OTHER, primary
        elif kind.loss in refs:
            if kind.architecture == REFERENCE_ARCHITECTURE:
                group = GROUP_VARIANT
            else:
                group = GROUP_CAPACITY if kind.resized else ARCHITECTURE_GROUPS[kind.loss]
            ref = refs[kind.loss]
        else:
            group, ref = GROUP_ACROSS, primary
        if ref is not None:
            plan.append(Comparison(group, ref, m))
    plan += _resized_reference_pairs(methods, kinds)
    plan += _loss_pairs(methods, kinds)
    priors = [m for m in methods if kinds[m].floor == "prior"]
    plan += [Comparison(GROUP_FLOOR, m, prior) for prior in priors for m in methods if kinds[m].floor is None]
    return sorted(plan, key=lambda c: GROUPS.index(c.group))


def grouped_differences(results: pd.DataFrame, *, methods: list[str] | None = None, n_resamples: int = 2000,
                        seed: int = 0, metric: str = METRIC) -> list[PairedDifference]:
    """`paired_difference` of every comparison of `comparison_plan`, each with its group.

    Args:
        results: long-format results (see `clean_test_rows`).
        methods: the methods in display order (default: the results' order); methods without
            clean rows are left out before planning.
        n_resamples, seed: bootstrap resamples and resampling seed (the run's eval config).
        metric: the per-mesh metric compared.
    Returns:
        One PairedDifference per comparison whose two methods share a mesh, GROUPS order.
    """
    rows = clean_test_rows(results, metric=metric)
    by_method = dict(tuple(rows.groupby("method", sort=False)))
    order = methods if methods is not None else list(dict.fromkeys(rows["method"]))
    out = []
    for group, ref, method in comparison_plan([m for m in order if m in by_method]):
        pair = paired_difference(by_method[ref], by_method[method], reference=ref, method=method,
                                 n_resamples=n_resamples, seed=seed)
        if pair is not None:
            out.append(replace(pair, group=group))
    return out


def like_for_like(pairs: list[PairedDifference]) -> dict[str, PairedDifference]:
    """{method: its pair against the SchellingFormer on its own loss} from `grouped_differences`.

    A classical or unregistered method gets its pair against the region-loss SchellingFormer (the
    BCE one when the run has none); pairs of "loss, same network", "across losses" and "against a
    shape prior" never count,
    so a reference and a method without a SchellingFormer on its loss have no entry.
    """
    out: dict[str, PairedDifference] = {}
    for pair in pairs:
        if pair.group in (GROUP_LOSS, GROUP_ACROSS, GROUP_FLOOR):
            continue
        if pair.group == GROUP_CAPACITY and training_kind(pair.reference).resized:
            continue  # a resized SchellingFormer is no row's reference
        current = out.get(pair.method)
        if current is None or (training_kind(pair.reference).loss == "region"
                               and training_kind(current.reference).loss != "region"):
            out[pair.method] = pair
    return out


def as_frame(pairs: list[PairedDifference]) -> pd.DataFrame:
    """One row per PairedDifference (columns: its fields)."""
    columns = list(PairedDifference.__dataclass_fields__)
    return pd.DataFrame([asdict(p) for p in pairs], columns=columns)
