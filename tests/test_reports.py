"""The reporting layer: tables, golden checks, figures, report page and CLI commands."""
from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.cli import main as bench_main
from bench.cli import make_parser
from reports import golden as gold
from reports import reported as rep
from reports import run_tables as rt
from reports import significance as sig
from reports import tables as tb

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("reports")


@pytest.fixture(scope="module")
def run_dir(workdir) -> Path:
    out = workdir / "run"
    rc = bench_main(["run", "--methods", "random,curvature", "--dataset", "synthetic-v1", "--n-shapes", "12",
                     "--out", str(out), "--cache-dir", str(workdir / "cache")])
    assert rc == 0
    return out


def copy_run(src: Path, dst: Path, *, dataset: str | None = None) -> Path:
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("report"))
    if dataset:
        info = json.loads((dst / "run.json").read_text())
        info["config"]["dataset"] = dataset
        (dst / "run.json").write_text(json.dumps(info))
    return dst


def parse(argv: list[str]):
    """Run a subcommand without `bench.cli.main`'s error handling, so an exception reaches the test."""
    args = make_parser().parse_args(argv)
    return args.func(args)


def has_nan(text: str) -> bool:
    return re.search(r"\bnan\b", text, flags=re.IGNORECASE) is not None


def all_text(table: tb.Table) -> str:
    return table.to_markdown() + table.to_latex() + table.to_csv()


# ---------------------------------------------------------------- reported numbers


def test_reported_numbers_follow_the_paper():
    labels = [r.label for r in rep.TABLE1]
    assert labels == ["MSG", "SP", "PointNet++", "PointNet++*", "DynGraphCNN", "DynGraphCNN*", "DS-Net",
                      "CA-SAMNet", "MMA-POINet", "SchellingFormer"]
    assert [r.suite_method for r in rep.TABLE1] == ["msg", "sp", "pointnet2", "pointnet2-sphm", "dgcnn",
                                                    "dgcnn-sphm", "meshcnn-sphm", None, None, "schellingformer"]
    assert rep.table1_row_for("schellingformer").f1 == 0.6507
    assert rep.table1_row_for("msg").tpr is None
    grid = [(features, laplacian) for _, features, laplacian in tb.ABLATION_GRID]
    assert [(features, laplacian) for features, laplacian, _ in rep.TABLE2] == grid
    assert rep.TABLE3[0].f1 == rep.TABLE1[8].f1  # the paper's CNN row equals MMA-POINet's
    assert [r.suite_method for r in rep.TABLE3] == ["meshcnn-sphm", "dgcnn-sphm", "schellingformer"]


def test_ablation_names():
    assert tb.ablation_variant_name("xyz", False) == "schellingformer[features=xyz,laplacian=off]"
    assert tb.ablation_variant_name("xyz+gauss+gaussdiff", True) == "schellingformer"
    assert len({tb.ablation_variant_name(features, laplacian) for _, features, laplacian in tb.ABLATION_GRID}) == 4
    with pytest.raises(ValueError):
        tb.ablation_variant_name("xyz+curvature", False)


# ---------------------------------------------------------------- tables


def with_values(src: Path, dst: Path, values: dict[str, dict[str, float | None]]) -> Path:
    """A copy of a run whose per-mesh metric values are set by construction: values[method][metric]
    on every test mesh (None: the row is dropped, as for MDE on a mesh without a match)."""
    copy_run(src, dst)
    res = pd.read_csv(dst / "results.csv", dtype={"mesh_id": str})
    for method, metrics in values.items():
        for metric, value in metrics.items():
            mask = (res["method"] == method) & (res["metric"] == metric)
            res = res[~mask] if value is None else res.assign(value=res["value"].where(~mask, value))
    res.to_csv(dst / "results.csv", index=False)
    return dst


def test_table1_rows_columns_and_bold(run_dir, workdir):
    # random is better on FDR, curvature on the rest; only curvature has an MDE in the second copy
    chosen = {"random": {"f1": 0.2, "tpr": 0.3, "fdr": 0.6, "mde": 0.03},
              "curvature": {"f1": 0.5, "tpr": 0.4, "fdr": 0.7, "mde": 0.02}}
    data = tb.report_data(with_values(run_dir, workdir / "bold", chosen))
    t = tb.table1(data)
    # paper order (only reported-only rows of it here), then suite extras at the end in run order
    assert t.row_labels() == ["CA-SAMNet", "MMA-POINet", "random", "curvature"]
    assert t.columns[:5] == ["method", "F1 ↑", "TPR ↑", "FDR ↓", "MDE ↓"]
    assert all("not comparable" in c for c in t.columns if "reported" in c)
    assert not any(c.startswith("Δ") for c in t.columns)
    # reported-only rows are marked and carry the paper's numbers, no measured value
    rows = dict(zip(t.row_labels(), t.rows, strict=True))
    note = t.columns.index("note")
    for label in ("CA-SAMNet", "MMA-POINet"):
        assert tb.NO_CODE in rows[label][note].text
        assert rows[label][1].text == tb.DASH
    assert rows["MMA-POINet"][t.columns.index("F1 reported (Chen 2012, not comparable)")].text == "0.5258"
    # bold on the best measured value of each column, respecting the arrow
    expected = {"f1": "curvature", "tpr": "curvature", "fdr": "random", "mde": "curvature"}
    for metric, best in expected.items():
        header = f"{tb.LABELS[metric]} {'↑' if metric in ('f1', 'tpr') else '↓'}"
        bold = [label for label, cell in zip(t.row_labels(), t.column(header), strict=True) if cell.bold]
        assert bold == [best], (metric, bold)
        assert f"**{rows[best][t.columns.index(header)].text}**" in t.to_markdown()
    assert rows["curvature"][t.columns.index("F1 ↑")].text.startswith("0.500 [0.500, 0.500]")
    assert "\\textbf{" in t.to_latex() and "\\toprule" in t.to_latex()
    assert not has_nan(all_text(t))
    # one method with an MDE: nothing to compare, so no bold in that column; a tie: no bold either
    chosen["random"].update(mde=None, f1=0.5)
    t = tb.table1(tb.report_data(with_values(run_dir, workdir / "bold_single", chosen)))
    for header in ("MDE ↓", "F1 ↑"):
        assert not any(cell.bold for cell in t.column(header)), header
    assert [cell.bold for cell in t.column("TPR ↑")][-2:] == [False, True]


def test_deltas_only_on_schelling2012(run_dir, workdir):
    fake = copy_run(run_dir, workdir / "fake_chen", dataset="schelling2012")
    # pretend curvature is the suite's msg so a paper row has a measured value
    res = pd.read_csv(fake / "results.csv", dtype={"mesh_id": str})
    res.loc[res["method"] == "curvature", "method"] = "msg"
    res.to_csv(fake / "results.csv", index=False)
    data = tb.report_data(fake)
    t = tb.table1(data)
    assert "ΔF1 (ours − reported)" in t.columns
    assert "F1 reported" in t.columns and not any("not comparable" in c for c in t.columns)
    rows = dict(zip(t.row_labels(), t.rows, strict=True))
    ours = data.value("msg", "f1")
    delta = rows["MSG (msg)"][t.columns.index("ΔF1 (ours − reported)")].text
    assert float(delta.replace("−", "-")) == pytest.approx(ours - 0.1934, abs=1e-3)
    assert rows["MSG (msg)"][t.columns.index("ΔTPR (ours − reported)")].text == tb.DASH  # not reported
    assert rows["CA-SAMNet"][t.columns.index("ΔF1 (ours − reported)")].text == tb.DASH  # not measured
    assert t.row_labels()[0] == "MSG (msg)" and t.row_labels()[-1] == "random"
    assert not has_nan(all_text(t))
    record = next(r for r in t.records if r["method"] == "msg")
    assert record["f1_delta"] == pytest.approx(ours - 0.1934)


def test_tables_2_3_and_per_category(run_dir):
    data = tb.report_data(run_dir)
    t2 = tb.table2(data)
    assert t2.columns[:5] == ["variant", "Coordinates", "Gaussian", "GaussDiff", "Laplacian"]
    assert t2.row_labels() == ["Coordinates", "+Gaussian", "+GaussDiff", "+Laplacian"]
    assert [c.text for c in t2.column("Laplacian")] == ["", "", "", "✓"]
    assert [c.text for c in t2.column("Gaussian")] == ["", "✓", "✓", "✓"]
    assert any("no ablation variants" in n for n in t2.notes)
    t3 = tb.table3(data)
    assert t3.row_labels() == ["w/ CNN (meshcnn-sphm)", "w/ point CNN (dgcnn-sphm)", "w/ Transformer (schellingformer)"]
    assert any("no meshcnn-sphm row" in n for n in t3.notes) and any("inconsistent" in n for n in t3.notes)
    pc = tb.per_category(data)
    assert pc.columns == ["category", "n", "random", "curvature"]
    cats = sorted(data.results["category"].unique())
    assert pc.row_labels() == cats + ["all"]
    all_row = pc.rows[-1]
    assert float(all_row[3].text) == pytest.approx(data.value("curvature", "f1"), abs=5e-4)
    for t in (t2, t3, pc):
        assert not has_nan(all_text(t))


def test_ablation_variants_and_seeds(run_dir, workdir):
    """Renamed copies of the measured methods stand in for ablation variants and several seeds."""
    fake = copy_run(run_dir, workdir / "fake_ablation")
    res = pd.read_csv(fake / "results.csv", dtype={"mesh_id": str})
    a = res[res["method"] == "random"].assign(method=tb.ablation_variant_name("xyz", False))
    b = res[res["method"] == "curvature"].assign(method="schellingformer")
    c = b.assign(seed=1, value=b["value"] * 0.9)
    pd.concat([res, a, b, c]).to_csv(fake / "results.csv", index=False)
    data = tb.report_data(fake)
    assert data.multi_seed
    t2 = tb.table2(data)
    assert not any("no ablation variants" in n for n in t2.notes)
    rows = dict(zip(t2.row_labels(), t2.rows, strict=True))
    assert rows["Coordinates"][5].text != tb.NA and rows["+Gaussian"][5].text == tb.NA
    assert rows["+Laplacian"][5].bold  # schellingformer beats the xyz variant on F1
    assert "F1 sd over seeds" in t2.columns
    t1 = tb.table1(data)
    assert "SchellingFormer (schellingformer)" in t1.row_labels()
    assert tb.ablation_variant_name("xyz", False) not in t1.row_labels()
    sd = dict(zip(t1.row_labels(), t1.column("F1 sd over seeds"), strict=True))
    assert sd["random"].text == tb.DASH and float(sd["SchellingFormer (schellingformer)"].text) > 0
    pc = tb.per_category(data)
    assert "schellingformer sd over seeds" in pc.columns
    for t in (t1, t2, pc):
        assert not has_nan(all_text(t))


def _paired_run(run_dir: Path, dst: Path) -> Path:
    """A copy where curvature plays schellingformer, beside a twin of it and a copy worse by 0.2 everywhere."""
    fake = copy_run(run_dir, dst)
    res = pd.read_csv(fake / "results.csv", dtype={"mesh_id": str})
    ref = res[res["method"] == "curvature"].assign(method="schellingformer")
    twin = ref.assign(method="twin")
    worse = ref.assign(method="worse")
    worse.loc[worse["metric"] == "f1", "value"] -= 0.2
    pd.concat([res, ref, twin, worse]).to_csv(fake / "results.csv", index=False)
    return fake


def test_paired_table_and_table1_marks(run_dir, workdir):
    fake = _paired_run(run_dir, workdir / "fake_paired")
    data = tb.report_data(fake)
    pairs = {p.method: p for p in data.paired()}
    assert list(pairs) == ["random", "curvature", "twin", "worse"]  # Table 1 order, the reference left out
    assert pairs["worse"].excludes_zero and pairs["worse"].mean_diff == pytest.approx(0.2)
    assert not pairs["twin"].excludes_zero and not pairs["curvature"].excludes_zero
    assert pairs["twin"].n_meshes == data.results["mesh_id"].nunique()
    # Table 1: the marker exactly on the rows whose paired CI excludes zero
    t1 = tb.table1(data)
    f1_cells = dict(zip(t1.row_labels(), t1.column("F1 ↑"), strict=True))
    marked = {label for label, cell in f1_cells.items() if cell.text.endswith(tb.PAIRED_MARK)}
    expected = {label for label, r in zip(t1.row_labels(), t1.records, strict=True)
                if r["method"] in pairs and pairs[r["method"]].excludes_zero}
    assert marked == expected and "worse" in marked and "twin" not in marked
    assert "SchellingFormer (schellingformer)" not in marked
    assert sum(tb.PAIRED_MARK in cell.text for cell in t1.column("F1 ↑")) == len(expected)
    assert tb.PAIRED_NOTE in t1.notes and tb.PAIRED_NOTE in t1.to_markdown()
    assert "$^\\dagger$" in t1.to_latex()
    record = next(r for r in t1.records if r["method"] == "worse")
    assert record["f1_paired_excludes_zero"] is True
    # the paired table
    pt = rt.paired_table(data)
    assert pt.columns == ["group", "reference", "method", "ΔF1 (reference − method)", "excludes 0", "meshes",
                          "seeds", "sd over seeds"]
    rows = {row[2].text: row for row in pt.rows}
    assert [c.text for c in pt.column("group")] == ["against classical"] * 2 + ["other method"] * 2
    assert {c.text for c in pt.column("reference")} == {"schellingformer"}
    assert rows["worse"][3].text == "+0.200 [+0.200, +0.200]" and rows["worse"][4].text == "yes"
    assert rows["twin"][3].text == "+0.000 [+0.000, +0.000]" and rows["twin"][4].text == "no"
    assert rows["twin"][5].text == str(pairs["twin"].n_meshes)
    assert rows["twin"][6].text == "1 / 1" and rows["twin"][7].text == tb.DASH
    assert "95% paired bootstrap CI" in pt.notes[0]
    assert pt.records[0]["group"] == "against classical" and pt.records[0]["reference"] == "schellingformer"
    assert not has_nan(all_text(pt)) and not has_nan(all_text(t1))
    # the same Table 1 without the reference: no marks, no note, no paired table
    plain = tb.report_data(run_dir)
    assert plain.paired() == [] and rt.paired_table(plain) is None
    t1_plain = tb.table1(plain)
    assert not any(tb.PAIRED_MARK in c.text for row in t1_plain.rows for c in row)
    assert tb.PAIRED_NOTE not in t1_plain.notes


def _loss_run(run_dir: Path, dst: Path) -> Path:
    """A copy with every learned method of Table 1 as curvature's F1 shifted by a constant (LOSS_SHIFTS)."""
    fake = copy_run(run_dir, dst)
    res = pd.read_csv(fake / "results.csv", dtype={"mesh_id": str})
    base = res[res["method"] == "curvature"]
    parts = [res]
    for method, shift in LOSS_SHIFTS.items():
        part = base.assign(method=method)
        part.loc[part["metric"] == "f1", "value"] += shift
        parts.append(part)
    pd.concat(parts).to_csv(fake / "results.csv", index=False)
    return fake


# schellingformer-bce and pointnet2 tie: schellingformer − pointnet2 (+0.3) excludes zero, the like-for-like
# schellingformer-bce − pointnet2 (0) does not; dgcnn-sphm ties with schellingformer, dgcnn is 0.2 below
# schellingformer-bce, pointnet2-sphm 0.2 below schellingformer.
LOSS_SHIFTS = {"schellingformer": 0.0, "schellingformer-bce": -0.3, "pointnet2": -0.3, "dgcnn": -0.5,
               "pointnet2-sphm": -0.2, "dgcnn-sphm": 0.0}


def test_table1_marks_refer_to_the_schellingformer_on_the_same_loss(run_dir, workdir):
    data = tb.report_data(_loss_run(run_dir, workdir / "fake_losses"))
    chosen = {m: p.reference for m, p in sig.like_for_like(data.paired()).items()}
    assert chosen == {"pointnet2": "schellingformer-bce", "dgcnn": "schellingformer-bce",
                      "pointnet2-sphm": "schellingformer", "dgcnn-sphm": "schellingformer",
                      "random": "schellingformer", "curvature": "schellingformer"}
    t1 = tb.table1(data)
    marked = {r["method"] for r, cell in zip(t1.records, t1.column("F1 ↑"), strict=True)
              if cell.text.endswith(tb.PAIRED_MARK)}
    assert {"pointnet2-sphm", "dgcnn"} <= marked
    assert not marked & {"pointnet2", "dgcnn-sphm", "curvature", "schellingformer", "schellingformer-bce"}
    records = {r["method"]: r for r in t1.records}
    assert records["pointnet2"]["f1_paired_reference"] == "schellingformer-bce"
    assert records["pointnet2"]["f1_paired_excludes_zero"] is False
    assert records["schellingformer-bce"]["f1_paired_reference"] is None
    assert tb.PAIRED_NOTE in t1.notes and "schellingformer-bce for BCE rows" in tb.PAIRED_NOTE
    # the paired table: group column, rows in group order, the loss question answered per network
    pt = rt.paired_table(data)
    got = [(row[0].text, row[1].text, row[2].text, row[3].text) for row in pt.rows]
    assert got[:7] == [
        ("architecture, region loss", "schellingformer", "pointnet2-sphm", "+0.200 [+0.200, +0.200]"),
        ("architecture, region loss", "schellingformer", "dgcnn-sphm", "+0.000 [+0.000, +0.000]"),
        ("architecture, BCE loss", "schellingformer-bce", "pointnet2", "+0.000 [+0.000, +0.000]"),
        ("architecture, BCE loss", "schellingformer-bce", "dgcnn", "+0.200 [+0.200, +0.200]"),
        ("loss, same network", "schellingformer", "schellingformer-bce", "+0.300 [+0.300, +0.300]"),
        ("loss, same network", "pointnet2-sphm", "pointnet2", "+0.100 [+0.100, +0.100]"),
        ("loss, same network", "dgcnn-sphm", "dgcnn", "+0.500 [+0.500, +0.500]")]
    assert [g for g, *_ in got[7:]] == ["against classical"] * 4
    assert [(r, m) for _, r, m, _ in got[7:]] == [("schellingformer", "random"), ("schellingformer", "curvature"),
                                                  ("schellingformer-bce", "random"),
                                                  ("schellingformer-bce", "curvature")]
    assert [r["group"] for r in pt.records] == [g for g, *_ in got]
    assert "architecture, BCE loss: schellingformer-bce minus" in pt.notes[1]
    assert "across losses" not in pt.notes[1]
    assert "| group | reference | method |" in pt.to_markdown()
    assert "group,reference,method,mean_diff" in pt.to_csv()
    assert not has_nan(all_text(pt)) and not has_nan(all_text(t1))


def test_table3_note_states_the_different_inputs(run_dir):
    notes = " ".join(tb.table3(tb.report_data(run_dir)).notes)
    assert "same features" not in notes
    for needle in ("same loss, training budget and shared extraction", "unit vertex normal", "MeshCNN's five edge",
                   "face tokens", "Gaussian curvature and GaussDiff", "backbone plus input, not the backbone alone"):
        assert needle in notes, needle


def test_paired_table_seed_spread(run_dir, workdir):
    fake = copy_run(run_dir, workdir / "fake_paired_seeds")
    res = pd.read_csv(fake / "results.csv", dtype={"mesh_id": str})
    ref = res[res["method"] == "curvature"].assign(method="schellingformer")
    ref1 = ref.assign(seed=1)
    ref1.loc[ref1["metric"] == "f1", "value"] += 0.1  # seed 1 of the reference better by 0.1 on every mesh
    pd.concat([res, ref, ref1]).to_csv(fake / "results.csv", index=False)
    data = tb.report_data(fake)
    pairs = {p.method: p for p in data.paired()}
    cur = pairs["curvature"]  # against the single-seed original: seed diffs 0 and 0.1
    assert (cur.n_seeds_ref, cur.n_seeds_other) == (2, 1)
    assert cur.seed_diffs == pytest.approx([0.0, 0.1]) and cur.mean_diff == pytest.approx(0.05)
    pt = rt.paired_table(data)
    row = next(row for row in pt.rows if row[2].text == "curvature")
    assert row[6].text == "2 / 1" and row[7].text == f"{np.std([0.0, 0.1], ddof=1):.3f}"


def test_training_budget_table(run_dir, workdir):
    data = tb.report_data(run_dir)
    assert rt.training_table(data) is None  # no unit carries "training"
    fake = copy_run(run_dir, workdir / "fake_training")
    info = json.loads((fake / "run.json").read_text())
    info["units"]["curvature__seed0"]["training"] = {"steps": 1200, "best_step": 900, "best_val_f1": 0.4567,
                                                     "stop_reason": "plateau", "lr_drops": 2, "max_steps": 5000}
    (fake / "run.json").write_text(json.dumps(info))
    info["units"]["random__seed0"]["training"] = {"steps": 300, "in_region_share": {"mean": 0.0362},
                                                  "gradients": {"clipped_share": 0.25},
                                                  "capacity": {"parameters": 1223145, "forward_flops": 195000000}}
    info["units"]["random__seed0"]["method_config"] = {"loss": "region", "grad_clip": 2.0, "loss_reduction": "mean",
                                                       "loss_scale": 10.0, "tau": 0.015, "tau_reference_sigma": 0.01,
                                                       "heat_sigma_factor": 0.02, "pos_weight": 10.0, "lr": 0.05}
    (fake / "run.json").write_text(json.dumps(info))
    t = rt.training_table(tb.report_data(fake))
    assert t.columns == ["method", "seed", "steps", "best step", "best val F1", "stop reason", "optimizer",
                         "loss options", "in region", "clipped", "parameters", "GFLOP"]
    rows = {row[0].text: [c.text for c in row] for row in t.rows}
    assert rows["curvature"][:6] == ["curvature", "0", "1200", "900", "0.457", "plateau"]
    assert rows["random"][6:] == ["sgd lr 0.05",  # recorded before the optimizer option: SGD
                                  "region: grad_clip 2, loss_reduction mean, loss_scale 10, tau 0.015, "
                                  "tau_reference_sigma 0.01, heat_sigma_factor 0.02",
                                  "3.6%", "25%", "1,223,145", "0.195"]
    assert rows["curvature"][9:] == [tb.NA, tb.NA, tb.NA]  # a unit without the records
    record = {r["method"]: r for r in t.records}["curvature"]
    assert record["max_steps"] == 5000 and record["lr_drops"] == 2
    assert {r["method"]: r for r in t.records}["random"]["parameters"] == 1223145
    assert "built-in calibration" in t.notes[1]
    assert not has_nan(all_text(t))


# ---------------------------------------------------------------- golden


def test_golden_round_trip_and_update(run_dir, workdir):
    path = workdir / "golden.json"
    assert parse(["check", str(run_dir), "--golden", str(path)]) == 2  # no file yet, none written
    assert not path.exists()
    assert parse(["check", str(run_dir), "--golden", str(path), "--update", "--tol", "random/f1=0.5"]) == 0
    golden = json.loads(path.read_text())
    assert golden["provenance"]["dataset"] == "synthetic-v1" and golden["provenance"]["commit"] is not None
    entries = golden["entries"]
    for name in ("curvature/f1", "curvature/tpr", "curvature/fdr", "curvature/mde", "curvature/n_meshes",
                 "curvature/seed0/top_percent", "curvature/seed0/min_separation", "split/n_test"):
        assert name in entries
    assert entries["curvature/f1"]["tolerance"] == 1e-9
    assert entries["random/f1"]["tolerance"] == 0.5  # per-entry override
    assert entries["split/n_test"]["tolerance"] == 0
    assert gold.check_against_golden(run_dir, golden) == []
    assert parse(["check", str(run_dir), "--golden", str(path)]) == 0
    # --update rewrites the file (and keeps the override policy)
    golden["entries"]["curvature/f1"]["value"] = 0.0
    path.write_text(json.dumps(golden))
    assert parse(["check", str(run_dir), "--golden", str(path)]) == 1
    assert parse(["check", str(run_dir), "--golden", str(path), "--update"]) == 0
    rewritten = json.loads(path.read_text())
    assert rewritten["entries"]["curvature/f1"]["value"] > 0
    assert rewritten["entries"]["random/f1"]["tolerance"] == 0.5
    assert parse(["check", str(run_dir), "--golden", str(path)]) == 0


def test_perturbed_results_fail_with_clear_diff(run_dir, workdir, capsys):
    golden = gold.make_golden(run_dir, tolerances={})
    bad = copy_run(run_dir, workdir / "perturbed")
    res = pd.read_csv(bad / "results.csv", dtype={"mesh_id": str})
    mask = (res["method"] == "curvature") & (res["metric"] == "f1")
    res.loc[mask, "value"] = res.loc[mask, "value"] + 1e-6  # above the 1e-9 tolerance
    res = res[res["method"] != "random"]  # a whole method gone
    res.to_csv(bad / "results.csv", index=False)
    diffs = gold.check_against_golden(bad, golden)
    kinds = {(d.entry, d.kind) for d in diffs}
    assert ("curvature/f1", "changed") in kinds and ("random/f1", "missing") in kinds
    assert ("curvature/tpr", "changed") not in kinds
    text = gold.format_differences(diffs)
    assert "curvature/f1" in text and "tolerance 1e-09" in text and "difference +1e-06" in text
    golden_path = workdir / "golden_bad.json"
    gold.write_golden(golden_path, golden)
    before = golden_path.read_text()
    assert parse(["check", str(bad), "--golden", str(golden_path)]) == 1
    out = capsys.readouterr().out
    assert "FAILED" in out and "CHANGED  curvature/f1" in out and "MISSING  random/f1" in out
    assert golden_path.read_text() == before  # check never writes without --update


def test_changed_metric_definition_fails(run_dir, workdir, capsys):
    golden_path = workdir / "golden_def.json"
    assert parse(["check", str(run_dir), "--golden", str(golden_path), "--update"]) == 0
    other = workdir / "run_r010"
    assert bench_main(["run", "--methods", "random,curvature", "--dataset", "synthetic-v1", "--n-shapes", "12",
                       "--out", str(other), "--cache-dir", str(workdir / "cache"), "--tolerance", "0.1"]) == 0
    assert parse(["check", str(other), "--golden", str(golden_path)]) == 1
    out = capsys.readouterr().out
    assert "CONFIG   config.eval.tolerance: golden 0.05 -> run 0.1" in out
    assert any(f"CHANGED  {m}/{k}" in out for m in ("random", "curvature") for k in ("f1", "tpr"))


def test_extra_entries_reported(run_dir):
    golden = gold.make_golden(run_dir, tolerances={})
    del golden["entries"]["curvature/mde"]
    golden["entries"]["msg/f1"] = {"value": 0.2, "tolerance": 1e-9}
    kinds = {(d.entry, d.kind) for d in gold.check_against_golden(run_dir, golden)}
    assert kinds == {("curvature/mde", "extra"), ("msg/f1", "missing")}


# ---------------------------------------------------------------- figures and report


@pytest.mark.slow
def test_report_and_figures(run_dir, workdir, capsys):
    from reports.report import write_report

    path = write_report(run_dir, cache_dir=workdir / "cache")
    out = path.parent
    for name in ("table1", "table2", "table3", "per_category"):
        for ext in ("md", "tex", "csv"):
            f = out / f"{name}.{ext}"
            assert f.exists() and f.stat().st_size > 0
            assert not has_nan(f.read_text()), f
    for png in ("f1_vs_tolerance.png", "saliency_grid.png"):
        data = (out / png).read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 10_000, png
    assert not (out / "loss_curves.png").exists()  # no learned method: skipped quietly
    assert not (out / "learning_curves.png").exists()
    assert not (out / "paired_differences.md").exists()  # no schellingformer: no paired table
    text = path.read_text()
    for absent in ("Paired differences", "Training budget", "learning_curves.png", tb.PAIRED_MARK):
        assert absent not in text, absent
    for needle in ("Table 1", "no ablation variants", "no CNN row", "Per-category F1", "f1_vs_tolerance.png",
                   "saliency_grid.png", "commit", "dirty", "curvature__seed0", "Package versions"):
        assert needle in text, needle
    assert not has_nan(text)
    # the CLI command writes the same folder
    assert parse(["report", str(run_dir)]) == 0
    assert "report.md" in capsys.readouterr().out


def write_old_log(folder: Path, n: int = 10) -> None:
    """The older train_log.csv format: epoch, train_loss, val_loss, lr, seconds."""
    folder.mkdir(parents=True, exist_ok=True)
    epochs = np.arange(1, n + 1)
    pd.DataFrame({"epoch": epochs, "train_loss": 1.0 / epochs, "val_loss": 1.2 / epochs,
                  "lr": 0.05, "seconds": 1.0}).to_csv(folder / "train_log.csv", index=False)


def write_new_log(folder: Path, *, f1: bool = True, n: int = 8) -> None:
    """The current format: step, epoch, train_loss, val_loss, val_f1 (first round empty), lr, seconds."""
    folder.mkdir(parents=True, exist_ok=True)
    k = np.arange(1, n + 1)
    val_f1 = np.minimum(0.1 * k, 0.5) - 0.02 * (k > 6) if f1 else np.full(n, np.nan)
    val_f1 = val_f1.astype(float)
    val_f1[0] = np.nan
    pd.DataFrame({"step": 50 * k, "epoch": k, "train_loss": 1.0 / k, "val_loss": 1.1 / k, "val_f1": val_f1,
                  "lr": 0.05, "seconds": 2.0}).to_csv(folder / "train_log.csv", index=False)


def test_loss_curves_from_train_logs(run_dir, workdir):
    from reports import figures

    fake = workdir / "fake_logs"
    write_old_log(fake / "models" / "pointnet2" / "seed0")
    write_old_log(fake / "models" / "schellingformer" / "seed0")
    png = figures.loss_curves(fake, workdir / "loss.png")
    assert png is not None and png.read_bytes()[:8] == PNG_MAGIC
    assert figures.loss_curves(run_dir, workdir / "none.png") is None
    new = workdir / "fake_logs_new"
    write_new_log(new / "models" / "schellingformer" / "seed0")
    write_new_log(new / "models" / "schellingformer" / "seed1")
    png = figures.loss_curves(new, workdir / "loss_new.png")
    assert png is not None and png.read_bytes()[:8] == PNG_MAGIC
    (_, _, log), = [e for e in figures.training_logs(new) if e[1] == 0]
    x, kind = figures.log_x(log)
    assert kind == "step" and x.tolist() == [50.0 * k for k in range(1, 9)]
    (_, _, old), = [e for e in figures.training_logs(fake) if e[0] == "pointnet2"]
    assert figures.log_x(old)[1] == "epoch"


def test_learning_curves_both_log_formats(run_dir, workdir):
    from reports import figures, plotting

    assert figures.learning_curves(run_dir, workdir / "lc_none.png") is None  # no logs
    assert not (workdir / "lc_none.png").exists()
    old = workdir / "lc_old"
    write_old_log(old / "models" / "pointnet2" / "seed0")
    write_old_log(old / "models" / "dgcnn" / "seed0")
    assert figures.learning_quantity(figures.training_logs(old)) == "val_loss"
    png = figures.learning_curves(old, workdir / "lc_old.png")
    assert png is not None and png.read_bytes()[:8] == PNG_MAGIC and png.stat().st_size > 10_000
    new = workdir / "lc_new"
    for seed in (0, 1, 2):
        write_new_log(new / "models" / "schellingformer" / f"seed{seed}")
    write_new_log(new / "models" / "dgcnn" / "seed0", f1=False)  # no scorer: val_f1 empty
    write_old_log(new / "models" / "pointnet2" / "seed0")
    assert figures.learning_quantity(figures.training_logs(new)) == "val_f1"
    png = figures.learning_curves(new, workdir / "lc_new.png")
    assert png is not None and png.read_bytes()[:8] == PNG_MAGIC and png.stat().st_size > 10_000
    only_nan = workdir / "lc_nan"
    write_new_log(only_nan / "models" / "dgcnn" / "seed0", f1=False)
    assert figures.learning_quantity(figures.training_logs(only_nan)) == "val_loss"
    assert figures.learning_curves(only_nan, workdir / "lc_nan.png") is not None
    colours = plotting.method_colours(["a", "b", "a", "c"])
    assert list(colours) == ["a", "b", "c"] and len(set(colours.values())) == 3


def test_report_with_paired_training_and_learning_curves(run_dir, workdir):
    from reports.report import write_report

    fake = _paired_run(run_dir, workdir / "fake_full")
    info = json.loads((fake / "run.json").read_text())
    info["units"]["curvature__seed0"]["training"] = {"steps": 400, "best_step": 350, "best_val_f1": 0.5,
                                                     "stop_reason": "budget", "lr_drops": 0, "max_steps": 400}
    (fake / "run.json").write_text(json.dumps(info))
    write_new_log(fake / "models" / "schellingformer" / "seed0")
    write_old_log(fake / "models" / "dgcnn" / "seed0")
    path = write_report(fake, cache_dir=workdir / "cache", n_meshes=1)
    out, text = path.parent, path.read_text()
    for name in ("paired_differences", "training_budget"):
        for ext in ("md", "tex", "csv"):
            assert (out / f"{name}.{ext}").stat().st_size > 0 and not has_nan((out / f"{name}.{ext}").read_text())
    for png in ("loss_curves.png", "learning_curves.png"):
        assert (out / png).read_bytes()[:8] == PNG_MAGIC
    for needle in ("## Paired differences", "95% paired bootstrap CI over test meshes", "seeds averaged per mesh",
                   rt.DELTA_HEADER, "| against classical | schellingformer | random |", "## Training budget",
                   "| curvature | 0 | 400 | 350 | 0.500 | budget |", "![learning curves](learning_curves.png)",
                   "Validation F1", tb.PAIRED_NOTE):
        assert needle in text, needle
    # learning curves come right after the loss curves
    assert text.index("loss_curves.png") < text.index("learning_curves.png") < text.index("## Provenance")
    table1_md = text[text.index("## Table 1"):text.index("## Paired differences")]
    worse_row = next(line for line in table1_md.splitlines() if line.startswith("| worse |"))
    twin_row = next(line for line in table1_md.splitlines() if line.startswith("| twin |"))
    assert tb.PAIRED_MARK in worse_row and tb.PAIRED_MARK not in twin_row
    assert not has_nan(text)


def test_mesh_choice_is_deterministic(run_dir):
    from reports.figures import choose_meshes

    data = tb.report_data(run_dir)
    chosen = choose_meshes(data, 3)
    assert chosen == choose_meshes(tb.report_data(run_dir), 3)
    cats = [c for _, c in chosen]
    assert cats == sorted(cats) and len(chosen) == min(3, data.results["mesh_id"].nunique())


def test_table1_means_recomputed_from_results_csv_by_hand(run_dir, workdir):
    """Table 1's means against an independent computation: the csv module and plain averages
    over results.csv (seeds first averaged per mesh), not the summary code the tables use."""
    import csv
    from collections import defaultdict

    assert bench_main(["report", str(run_dir)]) == 0
    per_mesh = defaultdict(list)
    with open(run_dir / "results.csv") as handle:
        for row in csv.DictReader(handle):
            if row["split"] == "test" and row["metric"] in ("f1", "tpr", "fdr"):
                per_mesh[(row["method"], row["metric"], row["mesh_id"])].append(float(row["value"]))
    means = defaultdict(list)
    for (method, metric, _), values in per_mesh.items():
        means[(method, metric)].append(sum(values) / len(values))
    with open(run_dir / "report" / "table1.csv") as handle:
        table = {row["method"]: row for row in csv.DictReader(handle) if row["f1"] not in ("", "n/a")}
    for method in ("random", "curvature"):
        for metric in ("f1", "tpr", "fdr"):
            values = means[(method, metric)]
            assert float(table[method][metric]) == pytest.approx(sum(values) / len(values), abs=1e-12)
            assert int(table[method][f"n_{metric}"]) == len(values)


def test_every_method_of_all_gets_its_own_colour():
    from methods.registry import method_names
    from reports.plotting import method_colours

    colours = method_colours(method_names() + ["external-a", "external-b"])
    assert len(set(colours.values())) == len(colours)


def test_a_one_seed_run_says_so_with_the_recorded_seed_spread(run_dir, workdir):
    """Table 1 and the paired table of a run whose learned units have one seed each name the seed
    spread recorded for its dataset and profile; with several seeds, or none recorded, they do not
    claim one; both tables say which calibration cell the learned rows used."""
    import pandas as pd

    from reports.recorded_spread import RECORDED

    fake = copy_run(run_dir, workdir / "one_seed", dataset="synthetic-v2")
    results = pd.read_csv(fake / "results.csv")
    results.loc[results["method"] == "curvature", "method"] = "schellingformer-bce"
    results.loc[results["method"] == "random", "method"] = "dgcnn"
    results.to_csv(fake / "results.csv", index=False)
    info = json.loads((fake / "run.json").read_text())
    info["config"]["methods"] = ["schellingformer-bce", "dgcnn"]
    (fake / "run.json").write_text(json.dumps(info))
    data = tb.report_data(fake)
    spread = RECORDED[("synthetic-v2", "quick")].f1_sd
    note = next(n for n in tb.table1(data).notes if n.startswith("One training seed"))
    assert f"schellingformer-bce {spread['schellingformer-bce']:.3f}" in note and f"dgcnn {spread['dgcnn']:.3f}" in note
    paired = rt.paired_table(data)
    assert note in paired.notes
    assert any(n.startswith("Learned rows: every network of a loss at that loss's shared calibration cell")
               for n in paired.notes)
    info["config"]["dataset"] = "shrec07-bim"
    (fake / "run.json").write_text(json.dumps(info))
    other = next(n for n in tb.table1(tb.report_data(fake)).notes if n.startswith("One training seed"))
    assert "No seed spread is recorded for shrec07-bim" in other
    two = results.copy()
    two["seed"] = 1
    pd.concat([results, two]).to_csv(fake / "results.csv", index=False)
    assert not any(n.startswith("One training seed") for n in tb.table1(tb.report_data(fake)).notes)
    info["config"]["calibration"] = {"file": "/x/calibration.json", "choice": "per-network"}
    (fake / "run.json").write_text(json.dumps(info))
    assert any("own best calibration cell" in n for n in rt.paired_table(tb.report_data(fake)).notes)
