"""`bench robustness` end to end on a tiny run: rows, reuse of units, resume, damage, errors, report."""
from __future__ import annotations

import json
import shutil

import pandas as pd
import pytest

from bench.cli import main
from tests import runs
from tests.runs import SMALL_LEARNED_RUN, TINY

pytestmark = pytest.mark.slow  # child processes or a full tiny run: make test-fast leaves them out

PERTURB = "noise@0.3,decimate@0.5,rotate@90"


@pytest.fixture(scope="module")
def robust_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("robust")
    out, cache = runs.tiny_run(tmp, *SMALL_LEARNED_RUN), str(tmp / "cache")
    clean = (out / "results.csv").read_text()
    assert main(["robustness", str(out), "--perturb", PERTURB, "--cache-dir", cache]) == 0
    return out, cache, clean


def test_every_unit_gets_rows_per_perturbation_paired_by_clean_mesh(robust_run):
    out, _, _ = robust_run
    rows = pd.read_csv(out / "results.csv")
    assert set(rows["perturbation"]) == {"none", "noise@0.3", "decimate@0.5", "rotate@90"}
    clean = rows[rows["perturbation"] == "none"]
    for label, part in rows[rows["perturbation"] != "none"].groupby("perturbation"):
        f1, clean_f1 = part[part["metric"] == "f1"], clean[clean["metric"] == "f1"]
        # one F1 row per (method, clean mesh id): rows pair with the clean ones
        pairs = sorted(zip(f1["method"], f1["mesh_id"], strict=True))
        assert pairs == sorted(zip(clean_f1["method"], clean_f1["mesh_id"], strict=True)), label
        for method in ("random", "curvature", "pointnet2"):
            mine, theirs = part[part["method"] == method], clean[clean["method"] == method]
            assert set(mine["top_percent"]) == set(theirs["top_percent"])  # the clean (t, d), not retuned
    # curvature is rotation invariant: every metric of every mesh as on the clean mesh
    key = ["mesh_id", "metric"]
    turned = rows[(rows["method"] == "curvature") & (rows["perturbation"] == "rotate@90")].set_index(key)["value"]
    base = clean[clean["method"] == "curvature"].set_index(key)["value"]
    repeat = turned[turned.index.get_level_values("metric").str.startswith("repeatability@")]
    pd.testing.assert_series_equal(turned.drop(repeat.index).sort_index(), base.sort_index(), check_exact=False,
                                   rtol=0, atol=1e-9)
    # ... and it finds the same points again: every detection repeated at every radius and count
    assert len(repeat) and (repeat == 1.0).all()
    assert not any(m.startswith("repeatability@") for m in clean["metric"].unique())
    shaken = rows[(rows["method"] == "random") & (rows["perturbation"] == "decimate@0.5")
                  & (rows["metric"] == "repeatability@r=0.05")]["value"]
    assert len(shaken) and shaken.mean() < 1.0
    info = json.loads((out / "run.json").read_text())
    assert set(info["robustness"]["perturbations"]) == set(PERTURB.split(","))
    assert info["robustness"]["perturbations"]["decimate@0.5"]["transfer_max"] > 0
    assert info["robustness"]["perturbations"]["noise@0.3"]["transfer_max"] == 0


def test_learned_units_are_loaded_not_retrained(robust_run):
    out, _, _ = robust_run
    model = out / "models" / "pointnet2" / "seed0" / "best.pt"
    assert model.exists()
    record = json.loads((out / "units" / "pointnet2__seed0~noise@0.3.json").read_text())
    assert record["clean_unit"] == "pointnet2__seed0" and "training" not in record
    assert (out / "saliency" / "pointnet2" / "seed0").glob("*~noise@0.3.npy")


def test_rerun_keeps_everything_and_bench_run_keeps_the_robust_rows(robust_run, tmp_path, capsys):
    out, cache, _ = robust_run
    run = tmp_path / "copy"
    shutil.copytree(out, run)
    before = (run / "results.csv").read_text()
    assert main(["robustness", str(run), "--perturb", PERTURB, "--cache-dir", cache]) == 0
    assert "scored" not in capsys.readouterr().err
    assert (run / "results.csv").read_text() == before
    assert main(["run", "--methods", *SMALL_LEARNED_RUN, *TINY, "--out", str(run), "--cache-dir", cache]) == 0
    assert (run / "results.csv").read_text() == before


def test_a_damaged_or_missing_robust_unit_is_recomputed_to_the_same_rows(robust_run, tmp_path):
    from bench.store import DamagedFileWarning

    out, cache, _ = robust_run
    run = tmp_path / "damaged"
    shutil.copytree(out, run)
    expected = (run / "results.csv").read_text()
    unit = run / "units" / "curvature__seed0~decimate@0.5.csv"
    unit.write_text(unit.read_text()[:-30])
    for path in (run / "units").glob("random__seed0~noise@0.3.*"):  # as if killed before it finished
        path.unlink()
    with pytest.warns(DamagedFileWarning, match="curvature__seed0~decimate@0.5"):
        assert main(["robustness", str(run), "--perturb", PERTURB, "--cache-dir", cache]) == 0
    assert (run / "results.csv").read_text() == expected


def test_bench_run_with_perturb_equals_run_then_robustness(robust_run, tmp_path):
    out, cache, _ = robust_run
    one_go = tmp_path / "one-go"
    assert main(["run", "--methods", *SMALL_LEARNED_RUN, *TINY, "--out", str(one_go), "--cache-dir", cache,
                 "--perturb", PERTURB]) == 0
    assert (one_go / "results.csv").read_text() == (out / "results.csv").read_text()


@pytest.mark.parametrize("args, needle", [
    (["--perturb", "nosie"], "argument --perturb: unknown perturbation 'nosie' (did you mean 'noise'?)"),
    (["--perturb", "decimate@3"], "argument --perturb: perturbation decimate@3: level out of range"),
])
def test_bad_perturbations_are_one_line(robust_run, args, needle, capsys):
    out, cache, _ = robust_run
    with pytest.raises(SystemExit) as stop:
        main(["robustness", str(out), *args, "--cache-dir", cache])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1


def test_robustness_without_a_run_is_one_line(tmp_path, capsys):
    assert main(["robustness", str(tmp_path / "nothing"), "--perturb", "noise@0.1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "run.json: missing; run bench run" in err and len(err.splitlines()) == 1


def test_report_shows_the_robustness_tables_and_figures(robust_run, tmp_path):
    out, cache, _ = robust_run
    run = tmp_path / "report"
    shutil.copytree(out, run)
    assert main(["report", str(run), "--cache-dir", cache]) == 0
    text = (run / "report" / "report.md").read_text()
    assert "## Robustness" in text and "### Retained F1 per method" in text and "decimate@0.5" in text
    assert "### Ground truth carried across" in text
    for name in ("f1_vs_strength.png", "perturbation_grid.png", "robustness.csv", "robustness_summary.csv",
                 "repeatability.png", "repeatability.csv", "protocols.csv", "iou_vs_threshold.png"):
        assert (run / "report" / name).exists(), name
    assert "### Repeatability of the clean detections" in text and "## Other benchmarks' protocols" in text
    repeat = pd.read_csv(run / "report" / "repeatability.csv").set_index("method")
    assert repeat.loc["curvature", "rotate@90"] == 1.0  # a rotation-invariant method repeats every point
    clean_table = (run / "report" / "table1.md").read_text() if (run / "report" / "table1.md").exists() else ""
    assert "noise@" not in clean_table  # the paper tables stay clean
