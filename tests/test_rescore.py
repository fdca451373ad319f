"""`bench rescore`: a run's rows recomputed from its stored maps and points, with no method run."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pytest

from bench.cli import main
from bench.store import RunStore
from tests import runs
from tests.runs import SMALL_LEARNED_RUN

pytestmark = pytest.mark.slow  # a full tiny run: make test-fast leaves it out

NEW = ("ap@", "iou_", "fne@", "fpe@", "saliency_")


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rescore")
    out, cache = runs.tiny_run(tmp, *SMALL_LEARNED_RUN), str(tmp / "cache")
    return out, cache


def as_if_written_before_the_new_metrics(run) -> None:
    """Drop the neighbouring protocols' rows from every unit (checksums rewritten: an intact old folder)."""
    store = RunStore(run)
    for unit, record in store.unit_records().items():
        rows = pd.read_csv(store.unit_csv(unit), keep_default_na=False)
        rows = rows[~rows["metric"].str.startswith(NEW)]
        store.finish_unit(unit, rows.to_dict("records"), record)
    store.rebuild_results(json.loads((run / "run.json").read_text())["unit_order"])


def test_rescore_adds_the_new_rows_and_keeps_every_old_one(tiny_run, tmp_path, monkeypatch):
    out, cache = tiny_run
    run = tmp_path / "old"
    shutil.copytree(out, run)
    as_if_written_before_the_new_metrics(run)
    before = pd.read_csv(run / "results.csv")
    assert not before["metric"].str.startswith(NEW).any()
    saliency_files = {p: p.stat().st_mtime_ns for p in (run / "saliency").rglob("*.npy")}

    import methods.learning.method as learned  # no training and no prediction may happen

    monkeypatch.setattr(learned.LearnedMethod, "fit", lambda *a, **k: pytest.fail("rescore trained a model"))
    assert main(["rescore", str(run), "--cache-dir", cache, "--jobs", "1"]) == 0
    after = pd.read_csv(run / "results.csv")
    key = ["method", "seed", "mesh_id", "metric"]
    old = after[~after["metric"].str.startswith(NEW)].set_index(key)["value"].sort_index()
    pd.testing.assert_series_equal(old, before.set_index(key)["value"].sort_index(), check_exact=True)
    fresh = pd.read_csv(out / "results.csv").set_index(key)["value"].sort_index()
    pd.testing.assert_series_equal(after.set_index(key)["value"].sort_index(), fresh, check_exact=True)
    assert {p: p.stat().st_mtime_ns for p in (run / "saliency").rglob("*.npy")} == saliency_files
    record = json.loads((run / "units" / "curvature__seed0.json").read_text())
    assert len(record["rescored"]) == 1 and record["rescored"][0]["rows_after"] > record["rescored"][0]["rows_before"]
    assert json.loads((run / "run.json").read_text())["rescores"][-1]["kept"] == []
    assert main(["rescore", str(run), "--cache-dir", cache, "--jobs", "1"]) == 0  # appended, not overwritten
    assert len(json.loads((run / "units" / "curvature__seed0.json").read_text())["rescored"]) == 2


def test_rescore_names_a_unit_whose_map_is_gone_and_keeps_it(tiny_run, tmp_path, capsys):
    out, cache = tiny_run
    run = tmp_path / "lost"
    shutil.copytree(out, run)
    lost = sorted((run / "saliency" / "random" / "seed0").glob("*.npy"))[-1]
    lost.unlink()
    before = (run / "units" / "random__seed0.csv").read_text()
    assert main(["rescore", str(run), "--cache-dir", cache, "--jobs", "1"]) == 0
    printed = capsys.readouterr().out
    assert "kept as it was: random__seed0" in printed and lost.stem in printed
    assert (run / "units" / "random__seed0.csv").read_text() == before


def test_rescore_of_a_folder_without_a_run_is_one_line(tmp_path, capsys):
    assert main(["rescore", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "run.json: missing" in err and "Traceback" not in err


def test_report_of_an_old_run_says_rescore_and_then_shows_the_protocols(tiny_run, tmp_path):
    out, cache = tiny_run
    run = tmp_path / "report"
    shutil.copytree(out, run)
    as_if_written_before_the_new_metrics(run)
    assert main(["report", str(run), "--cache-dir", cache, "--no-html"]) == 0
    assert f"bench rescore {run}" in (run / "report" / "report.md").read_text()
    assert main(["rescore", str(run), "--cache-dir", cache, "--jobs", "1"]) == 0
    assert main(["report", str(run), "--cache-dir", cache, "--no-html"]) == 0
    table = pd.read_csv(run / "report" / "protocols.csv").set_index("method")
    assert {"ap@r=0.05", "iou_matched@r=0.05", "iou_unmatched@r=0.05", "saliency_auc"} <= set(table.columns)
    assert (run / "report" / "iou_vs_threshold.png").exists()
    # the table is the mean over test meshes of the per-mesh rows
    rows = pd.read_csv(run / "results.csv")
    ap = rows[(rows["method"] == "curvature") & (rows["metric"] == "ap@r=0.05")]["value"].mean()
    assert table.loc["curvature", "ap@r=0.05"] == pytest.approx(ap, abs=1e-12)


def test_keypointnet_class_pooled_map_equals_the_pooled_ranking_of_the_records(tiny_run, tmp_path):
    from metrics.ranked import pooled_average_precision

    out, cache = tiny_run
    run = tmp_path / "pooled"
    shutil.copytree(out, run)
    assert main(["report", str(run), "--cache-dir", cache, "--no-html"]) == 0
    table = pd.read_csv(run / "report" / "keypointnet_map.csv").set_index("method")
    record = json.loads((run / "units" / "curvature__seed0.json").read_text())
    rows = pd.read_csv(run / "results.csv")
    n_gt = rows[(rows["method"] == "curvature") & (rows["metric"] == "n_gt")].set_index("mesh_id")
    per_category = []
    for category, part in n_gt.groupby("category"):
        ranked = [record["ranked_detections"][m] for m in part.index]
        per_category.append(pooled_average_precision(scores=[r["scores"] for r in ranked],
                                                     true_positives=[r["hits"] for r in ranked],
                                                     n_gt=part["value"].astype(int).tolist()))
        assert table.loc["curvature", category] == pytest.approx(per_category[-1], abs=1e-12)
    assert table.loc["curvature", "map"] == pytest.approx(np.mean(per_category), abs=1e-12)
    hits = record["ranked_detections"][n_gt.index[0]]["hits"]
    ap_row = rows[(rows["method"] == "curvature") & (rows["metric"] == "ap@r=0.05")
                  & (rows["mesh_id"] == n_gt.index[0])]
    from metrics.ranked import average_precision
    assert ap_row["value"].iloc[0] == pytest.approx(
        average_precision(is_true_positive=hits, n_gt=int(n_gt["value"].iloc[0])), abs=1e-12)
