"""`bench datasets validate`: priors, random and curvature on the tuning split, paired gaps."""
from __future__ import annotations

import json

import pytest

from bench.cli import main
from bench.validate import METHODS, Validity, validity_table

pytestmark = pytest.mark.slow  # four methods on a small synthetic set: make test-fast leaves it out


def test_validate_scores_the_tuning_split_only_and_pairs_the_gaps(tmp_path, capsys):
    out, cache = tmp_path / "validate", str(tmp_path / "cache")
    assert main(["datasets", "validate", "synthetic-v1", "--n-shapes", "24", "--out", str(out), "--cache-dir", cache,
                 "--jobs", "1"]) == 0
    printed = capsys.readouterr().out
    assert "| synthetic-v1 |" in printed and "curvature − method" in printed
    record = json.loads((out / "synthetic-v1" / "validity.json").read_text())
    assert set(record["f1"]) == set(METHODS) and set(record["gaps"]) == set(METHODS) - {"curvature"}
    # the maps are those of the tuning split, and none of the test split
    from bench.cache import GeometryCache
    from bench.config import RunConfig
    from bench.runner import prepare_data

    data = prepare_data(RunConfig(methods=METHODS, dataset="synthetic-v1", n_shapes=24), cache=GeometryCache(cache))
    stored = {p.stem for p in (out / "synthetic-v1" / "saliency" / "curvature" / "seed0").glob("*.npy")}
    assert stored == {s.mesh_id for s in data.tune} and not stored & {s.mesh_id for s in data.test}
    assert record["n_meshes"] == len(data.tune)
    # each gap is the paired mean of the per-mesh F1 at the chosen cells
    gap = record["gaps"]["centroid"][0]
    assert gap == pytest.approx(record["f1"]["curvature"][0] - record["f1"]["centroid"][0], abs=1e-12)


def test_the_verdict_flags_a_prior_ahead_only_when_its_paired_ci_is_below_zero():
    f1 = {m: (0.5, 0.4, 0.6) for m in METHODS}
    behind = Validity("a", 10, f1, {"random": (0.3, 0.2, 0.4), "centroid": (0.05, -0.01, 0.1),
                                    "agd": (0.0, -0.05, 0.05)}, {})
    ahead = Validity("b", 10, f1, {"random": (0.3, 0.2, 0.4), "centroid": (0.05, -0.01, 0.1),
                                   "agd": (-0.1, -0.15, -0.02)}, {})
    assert not behind.prior_ahead and ahead.prior_ahead
    table = validity_table([behind, ahead])
    assert "- a: no prior is ahead" in table and "- b: **a shape-agnostic prior is ahead" in table
