"""`bench datasets validate NAME`: does a dataset measure local shape, or a prior that ignores it?

On the dataset's tuning split (never its test split), the shape-agnostic priors (`centroid`,
`agd`), the chance floor (`random`) and the simplest local-geometry baseline (`curvature`) are run
exactly as `bench run` runs them: the same split, maps, (t, d) tuned on the tuning split with the
grid-edge rule. Each is then scored on the tuning meshes at its chosen (t, d). Reported: each
method's mean F1 with a 95% bootstrap CI, and the paired per-mesh gap curvature − each other
method with its 95% paired bootstrap CI. Nothing here is tuned to make a dataset pass.

Reading [suite choice]: the dataset is flagged when a prior is ahead of curvature, i.e. the paired
CI of curvature − prior lies below 0. A benchmark on which a shape-agnostic prior beats
local-geometry baselines measures the prior: its landmarks sit where "far from the middle" puts
them, and a learned method can score well without seeing the shape's detail.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.cache import GeometryCache
from bench.config import RunConfig
from bench.mesh_major import UnitRef, scores_per_unit
from bench.runner import predict_all, prepare_data, tune_units
from bench.store import RunStore, atomic_write_json
from methods.registry import create_method
from metrics.aggregate import bootstrap_mean_ci
from shapes.catalog import canonical_dataset

REFERENCE = "curvature"
PRIORS = ("centroid", "agd")
METHODS = ("random", *PRIORS, REFERENCE)


@dataclass(frozen=True)
class Validity:
    dataset: str
    n_meshes: int  # tuning meshes scored
    f1: dict  # {method: (mean, low, high)}
    gaps: dict  # {method: (mean, low, high)} of curvature − method, paired per mesh
    extraction: dict  # {method: (t, d)} chosen on the tuning split

    @property
    def prior_ahead(self) -> bool:
        """A shape-agnostic prior beats curvature: the paired CI of curvature − prior lies below 0."""
        return any(self.gaps[p][2] < 0 for p in PRIORS)

    def as_dict(self) -> dict:
        return {"dataset": self.dataset, "n_meshes": self.n_meshes, "f1": self.f1, "gaps": self.gaps,
                "extraction": self.extraction, "prior_ahead": self.prior_ahead}


def validate_dataset(ref: str, *, out: str | Path, data_root: str | None = None, n_shapes: int = 400,
                     data_seed: int = 0, jobs: int = 1, cache: GeometryCache | None = None) -> Validity:
    """Score METHODS on the tuning split of dataset `ref`; maps and the result go under `out`."""
    config = RunConfig(methods=METHODS, dataset=canonical_dataset(ref), data_root=data_root, n_shapes=n_shapes,
                       data_seed=data_seed)
    store = RunStore(out)
    data = prepare_data(config, cache=cache, jobs=jobs)
    for name in METHODS:
        predict_all(create_method(name), name, {}, data.tune, store, 0, jobs=jobs, cache=cache,
                    desc=f"{name} on the tuning split")
    units = [UnitRef(name, 0) for name in METHODS]
    tuned, _, _ = tune_units(data.tune, units, config.eval, store.root, jobs)
    frozen = [UnitRef(u.method, 0, t.top_percent, t.min_separation) for u, t in zip(units, tuned, strict=True)]
    results = scores_per_unit(data.tune, frozen, config.eval, store.root, jobs=jobs)
    per_mesh = {name: np.array([r.scores.f1 for r in res]) for name, res in zip(METHODS, results, strict=True)}
    boot = {"n_resamples": config.eval.bootstrap_resamples, "seed": config.eval.bootstrap_seed}

    def ci(values):
        s = bootstrap_mean_ci(values=values, **boot)
        return (s.mean, s.low, s.high)

    validity = Validity(dataset=config.dataset, n_meshes=len(data.tune),
                        f1={m: ci(v) for m, v in per_mesh.items()},
                        gaps={m: ci(per_mesh[REFERENCE] - per_mesh[m]) for m in METHODS if m != REFERENCE},
                        extraction={m: (t.top_percent, t.min_separation) for m, t in zip(METHODS, tuned, strict=True)})
    atomic_write_json(store.root / "validity.json", validity.as_dict())
    return validity


def validity_table(reports: list[Validity]) -> str:
    """Markdown: one row per (dataset, method), F1 and the paired gap curvature − method."""
    lines = ["| dataset | tuning meshes | method | F1 [95% CI] | curvature − method [95% paired CI] |",
             "|:---|---:|:---|---:|---:|"]
    for v in reports:
        for m in METHODS:
            mean, low, high = v.f1[m]
            gap = "–" if m == REFERENCE else "{:+.3f} [{:+.3f}, {:+.3f}]".format(*v.gaps[m])
            lines.append(f"| {v.dataset} | {v.n_meshes} | {m} | {mean:.3f} [{low:.3f}, {high:.3f}] | {gap} |")
    verdicts = [f"- {v.dataset}: " + ("**a shape-agnostic prior is ahead of curvature**: the benchmark measures the "
                                      "prior more than local shape" if v.prior_ahead else
                                      "no prior is ahead of curvature (paired CI)") for v in reports]
    return "\n".join(lines + [""] + verdicts)
