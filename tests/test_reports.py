"""The reporting layer: tables, golden checks, figures, report page and CLI commands."""
from __future__ import annotations

import argparse
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.cli import main as bench_main
from reports import golden as gold
from reports import reported as rep
from reports import tables as tb
from reports.cli_commands import add_report_parsers

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("reports")


@pytest.fixture(scope="module")
def run_dir(workdir) -> Path:
    out = workdir / "run"
    rc = bench_main(["run", "--methods", "random,curvature", "--n-shapes", "12", "--out", str(out),
                     "--cache-dir", str(workdir / "cache")])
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
    parser = argparse.ArgumentParser(prog="bench")
    add_report_parsers(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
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
                                                    "dgcnn-sphm", None, None, None, "schellingformer"]
    assert rep.table1_row_for("schellingformer").f1 == 0.6507
    assert rep.table1_row_for("msg").tpr is None
    assert [(f, l) for f, l, _ in rep.TABLE2] == list(tb.ABLATION_GRID)
    assert rep.TABLE3[0].f1 == rep.TABLE1[8].f1  # the paper's CNN row equals MMA-POINet's


def test_ablation_names():
    assert tb.ablation_variant_name("xyz", False) == "schellingformer[features=xyz,laplacian=off]"
    assert tb.ablation_variant_name("xyz+gauss+gaussdiff", True) == "schellingformer"
    assert len({tb.ablation_variant_name(f, l) for f, l in tb.ABLATION_GRID}) == 4
    with pytest.raises(ValueError):
        tb.ablation_variant_name("xyz+curvature", False)


# ---------------------------------------------------------------- tables


def test_table1_rows_columns_and_bold(run_dir):
    data = tb.load_run(run_dir)
    t = tb.table1(data)
    # paper order (only reported-only rows of it here), then suite extras at the end in run order
    assert t.row_labels() == ["DS-Net", "CA-SAMNet", "MMA-POINet", "random", "curvature"]
    assert t.columns[:5] == ["method", "F1 ↑", "TPR ↑", "FDR ↓", "MDE ↓"]
    assert all("not comparable" in c for c in t.columns if "reported" in c)
    assert not any(c.startswith("Δ") for c in t.columns)
    # reported-only rows are marked and carry the paper's numbers, no measured value
    rows = dict(zip(t.row_labels(), t.rows))
    note = t.columns.index("note")
    for label in ("DS-Net", "CA-SAMNet", "MMA-POINet"):
        assert tb.NO_CODE in rows[label][note].text
        assert rows[label][1].text == tb.DASH
    assert rows["DS-Net"][t.columns.index("F1 reported (Chen 2012, not comparable)")].text == "0.4872"
    # bold on the best measured value of each column, respecting the arrow
    summary = data.summary
    for metric in ("f1", "tpr", "fdr", "mde"):
        header = f"{tb.LABELS[metric]} {'↑' if metric in ('f1', 'tpr') else '↓'}"
        values = summary[metric].astype(float)
        best = values.idxmax() if metric in ("f1", "tpr") else values.idxmin()
        bold = [label for label, cell in zip(t.row_labels(), t.column(header)) if cell.bold]
        assert bold == [best], (metric, bold)
        assert f"**{rows[best][t.columns.index(header)].text}**" in t.to_markdown()
    assert "\\textbf{" in t.to_latex() and "\\toprule" in t.to_latex()
    assert not has_nan(all_text(t))


def test_deltas_only_on_schelling2012(run_dir, workdir):
    fake = copy_run(run_dir, workdir / "fake_chen", dataset="schelling2012")
    # pretend curvature is the suite's msg so a paper row has a measured value
    res = pd.read_csv(fake / "results.csv", dtype={"mesh_id": str})
    res.loc[res["method"] == "curvature", "method"] = "msg"
    res.to_csv(fake / "results.csv", index=False)
    data = tb.load_run(fake)
    t = tb.table1(data)
    assert "ΔF1 (ours − reported)" in t.columns
    assert "F1 reported" in t.columns and not any("not comparable" in c for c in t.columns)
    rows = dict(zip(t.row_labels(), t.rows))
    ours = data.value("msg", "f1")
    delta = rows["MSG (msg)"][t.columns.index("ΔF1 (ours − reported)")].text
    assert float(delta.replace("−", "-")) == pytest.approx(ours - 0.1934, abs=1e-3)
    assert rows["MSG (msg)"][t.columns.index("ΔTPR (ours − reported)")].text == tb.DASH  # not reported
    assert rows["DS-Net"][t.columns.index("ΔF1 (ours − reported)")].text == tb.DASH  # not measured
    assert t.row_labels()[0] == "MSG (msg)" and t.row_labels()[-1] == "random"
    assert not has_nan(all_text(t))
    record = next(r for r in t.records if r["method"] == "msg")
    assert record["f1_delta"] == pytest.approx(ours - 0.1934)


def test_tables_2_3_and_per_category(run_dir):
    data = tb.load_run(run_dir)
    t2 = tb.table2(data)
    assert t2.columns[:5] == ["variant", "Coordinates", "Gaussian", "GaussDiff", "Laplacian"]
    assert t2.row_labels() == ["Coordinates", "+Gaussian", "+GaussDiff", "+Laplacian"]
    assert [c.text for c in t2.column("Laplacian")] == ["", "", "", "✓"]
    assert [c.text for c in t2.column("Gaussian")] == ["", "✓", "✓", "✓"]
    assert any("no ablation variants" in n for n in t2.notes)
    t3 = tb.table3(data)
    assert t3.row_labels() == ["w/ CNN (dgcnn-sphm)", "w/ Transformer (schellingformer)"]
    assert any("no CNN row" in n for n in t3.notes) and any("inconsistent" in n for n in t3.notes)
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
    data = tb.load_run(fake)
    assert data.multi_seed
    t2 = tb.table2(data)
    assert not any("no ablation variants" in n for n in t2.notes)
    rows = dict(zip(t2.row_labels(), t2.rows))
    assert rows["Coordinates"][5].text != tb.NA and rows["+Gaussian"][5].text == tb.NA
    assert rows["+Laplacian"][5].bold  # schellingformer beats the xyz variant on F1
    assert "F1 sd over seeds" in t2.columns
    t1 = tb.table1(data)
    assert "SchellingFormer (schellingformer)" in t1.row_labels()
    assert tb.ablation_variant_name("xyz", False) not in t1.row_labels()
    sd = dict(zip(t1.row_labels(), t1.column("F1 sd over seeds")))
    assert sd["random"].text == tb.DASH and float(sd["SchellingFormer (schellingformer)"].text) > 0
    pc = tb.per_category(data)
    assert "schellingformer sd over seeds" in pc.columns
    for t in (t1, t2, pc):
        assert not has_nan(all_text(t))


# ---------------------------------------------------------------- golden


def test_golden_round_trip_and_update(run_dir, workdir):
    path = workdir / "golden.json"
    assert parse(["check", str(run_dir), "--golden", str(path)]) == 2  # no file yet, none written
    assert not path.exists()
    assert parse(["check", str(run_dir), "--golden", str(path), "--update", "--tol", "random/f1=0.5"]) == 0
    golden = json.loads(path.read_text())
    assert golden["provenance"]["dataset"] == "synthetic" and golden["provenance"]["commit"] is not None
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
    assert bench_main(["run", "--methods", "random,curvature", "--n-shapes", "12", "--out", str(other),
                       "--cache-dir", str(workdir / "cache"), "--tolerance", "0.1"]) == 0
    assert parse(["check", str(other), "--golden", str(golden_path)]) == 1
    out = capsys.readouterr().out
    assert "CONFIG   config.eval.tolerance: golden 0.05 -> run 0.1" in out
    assert "CHANGED  curvature/f1" in out or "CHANGED  curvature/tpr" in out


def test_extra_entries_reported(run_dir):
    golden = gold.make_golden(run_dir, tolerances={})
    del golden["entries"]["curvature/mde"]
    golden["entries"]["msg/f1"] = {"value": 0.2, "tolerance": 1e-9}
    kinds = {(d.entry, d.kind) for d in gold.check_against_golden(run_dir, golden)}
    assert kinds == {("curvature/mde", "extra"), ("msg/f1", "missing")}


# ---------------------------------------------------------------- figures and report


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
    text = path.read_text()
    for needle in ("Table 1", "no ablation variants", "no CNN row", "Per-category F1", "f1_vs_tolerance.png",
                   "saliency_grid.png", "commit", "dirty", "curvature__seed0", "Package versions"):
        assert needle in text, needle
    assert not has_nan(text)
    # the CLI command writes the same folder
    assert parse(["report", str(run_dir)]) == 0
    assert "report.md" in capsys.readouterr().out


def test_loss_curves_from_train_logs(run_dir, workdir):
    from reports import figures

    fake = workdir / "fake_logs"
    for method, seed in (("pointnet2", 0), ("schellingformer", 0)):
        folder = fake / "models" / method / f"seed{seed}"
        folder.mkdir(parents=True)
        epochs = np.arange(1, 11)
        pd.DataFrame({"epoch": epochs, "train_loss": 1.0 / epochs, "val_loss": 1.2 / epochs,
                      "lr": 0.05, "seconds": 1.0}).to_csv(folder / "train_log.csv", index=False)
    png = figures.loss_curves(fake, workdir / "loss.png")
    assert png is not None and png.read_bytes()[:8] == PNG_MAGIC
    assert figures.loss_curves(run_dir, workdir / "none.png") is None


def test_mesh_choice_is_deterministic(run_dir):
    from reports.figures import choose_meshes

    data = tb.load_run(run_dir)
    chosen = choose_meshes(data, 3)
    assert chosen == choose_meshes(tb.load_run(run_dir), 3)
    cats = [c for _, c in chosen]
    assert cats == sorted(cats) and len(chosen) == min(3, data.results["mesh_id"].nunique())
