"""summary.json beside results.csv, and --format json of bench run, ls and report: JSON that parses,
with the numbers the Markdown shows."""
from __future__ import annotations

import contextlib
import io
import json

import pandas as pd
import pytest

from bench.cli import main
from tests.runs import TINY

METHODS = ["random", "curvature", "centroid"]


def _run(out, capsys, *extra):
    capsys.readouterr()
    code = main(["run", "--methods", ",".join(METHODS), *TINY, "--out", str(out),
                 "--cache-dir", str(out.parent / "cache"), *extra])
    assert code == 0
    return capsys.readouterr().out


@pytest.fixture(scope="module")
def markdown_run(tmp_path_factory):
    """(run folder, the Markdown bench run printed)."""
    out = tmp_path_factory.mktemp("summary") / "run"
    buffer = io.StringIO()  # a module fixture cannot use capsys
    with contextlib.redirect_stdout(buffer):
        assert main(["run", "--methods", ",".join(METHODS), *TINY, "--out", str(out),
                     "--cache-dir", str(out.parent / "cache")]) == 0
    return out, buffer.getvalue()


def _cell(metric: dict) -> str:
    return f"{metric['mean']:.3f} [{metric['ci_low']:.3f}, {metric['ci_high']:.3f}]"


def test_summary_json_holds_the_numbers_the_markdown_shows(markdown_run):
    out, markdown = markdown_run
    summary = json.loads((out / "summary.json").read_text())
    record = json.loads((out / "run.json").read_text())
    assert [m["method"] for m in summary["methods"]] == METHODS
    assert summary["dataset"] == "synthetic-v1" and summary["bootstrap"]["n_resamples"] == 2000
    lines = markdown.splitlines()
    for entry in summary["methods"]:
        method = entry["method"]
        cells = " | ".join(_cell(entry["metrics"][m]) for m in ("f1", "tpr", "fdr", "mde"))
        assert f"| {method} | {cells} |" in lines
        chosen = record["units"][f"{method}__seed0"]["extraction"]
        assert entry["extraction"] == [{"seed": 0, "top_percent": chosen["top_percent"],
                                        "min_separation": chosen["min_separation"]}]
        assert f"| {method} | 0 | t {chosen['top_percent']:g}%, d {chosen['min_separation']:g} |" in lines
        assert entry["seeds"] == [0] and entry["n_meshes"] == record["split"]["n_test"]
        assert entry["metrics"]["f1"]["n"] == record["split"]["n_test"]
    rows = pd.read_csv(out / "results.csv", dtype={"mesh_id": str})
    curvature = rows[(rows["method"] == "curvature") & (rows["metric"] == "f1")]["value"]
    assert summary["methods"][1]["metrics"]["f1"]["mean"] == pytest.approx(curvature.mean(), abs=1e-12)
    # the paired differences: curvature against the shape prior, as the Markdown prints it
    pairs = {(p["reference"], p["method"]): p for p in summary["paired_differences"]}
    pair = pairs[("curvature", "centroid")]
    assert pair["group"] == "against a shape prior" and pair["metric"] == "f1"
    signed = f"{pair['mean_diff']:+.3f} [{pair['ci_low']:+.3f}, {pair['ci_high']:+.3f}]".replace("-", "−")
    row = next(line for line in lines if line.startswith("| against a shape prior | curvature | centroid |"))
    assert signed in row and ("yes" if pair["excludes_zero"] else "no") in row
    assert f"summary: {out / 'summary.json'}" in markdown


def test_run_format_json_prints_summary_json(markdown_run, capsys):
    out, _ = markdown_run
    printed = json.loads(_run(out, capsys, "--format", "json"))  # the rerun keeps every unit
    assert printed == json.loads((out / "summary.json").read_text())
    assert printed["results"] == str(out / "results.csv") and printed["run_record"] == str(out / "run.json")


def test_summary_json_follows_the_rows_after_a_method_is_added(markdown_run, tmp_path, capsys):
    import shutil

    out = tmp_path / "run"
    shutil.copytree(markdown_run[0], out)
    printed = json.loads(_run(out, capsys, "--format", "json", "--methods", "random,curvature,centroid,agd"))
    assert [m["method"] for m in printed["methods"]] == [*METHODS, "agd"]
    assert ("curvature", "agd") in {(p["reference"], p["method"]) for p in printed["paired_differences"]}
    assert json.loads((out / "summary.json").read_text()) == printed


def test_evaluate_and_rescore_keep_summary_json_with_the_rows(markdown_run, tmp_path, capsys):
    import shutil

    out = tmp_path / "run"
    shutil.copytree(markdown_run[0], out)
    cache = str(markdown_run[0].parent / "cache")
    assert main(["export", str(out), "--method", "curvature", "--to", str(tmp_path / "preds")]) == 0
    assert main(["evaluate", "--predictions", str(tmp_path / "preds"), "--name", "mine", "--out", str(out),
                 "--cache-dir", cache]) == 0
    summary = json.loads((out / "summary.json").read_text())
    by_method = {m["method"]: m for m in summary["methods"]}
    assert by_method["mine"]["metrics"] == by_method["curvature"]["metrics"]  # an export scores as its unit
    (out / "summary.json").unlink()
    assert main(["rescore", str(out), "--cache-dir", cache, "--jobs", "1"]) == 0
    assert json.loads((out / "summary.json").read_text())["methods"] == summary["methods"]


def test_ls_format_json_and_markdown(capsys):
    from methods.registry import REGISTRY

    assert main(["ls", "--format", "json"]) == 0
    listing = json.loads(capsys.readouterr().out)
    assert [m["name"] for m in listing["methods"]] == list(REGISTRY)
    assert main(["ls"]) == 0
    text = capsys.readouterr().out
    for method in listing["methods"]:
        assert f"  {method['name']} " in text and method["description"] in text


def test_report_format_json_names_its_files_and_the_reports_numbers(markdown_run, capsys):
    out, _ = markdown_run
    capsys.readouterr()
    assert main(["report", str(out), "--no-html", "--format", "json", "--cache-dir", str(out.parent / "cache")]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["report"] == str(out / "report" / "report.md") and printed["page"] is None
    assert {"table1", "paired_differences"} <= set(printed["tables"])
    table1 = (out / "report" / "table1.md").read_text()
    for entry in printed["methods"]:
        f1 = entry["metrics"]["f1"]
        assert f"| {entry['method']} | {_cell(f1)}" in table1.replace("**", "")
    paired = pd.read_csv(printed["tables"]["paired_differences"])
    assert paired["mean_diff"].tolist() == [p["mean_diff"] for p in printed["paired_differences"]]
    assert {k: v for k, v in printed.items() if k not in ("report", "page", "tables")} \
        == json.loads((out / "summary.json").read_text())
