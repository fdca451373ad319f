"""`bench calibrate`: per-loss options chosen on the tuning split, resumable, applied by `bench run`."""
from __future__ import annotations

import json

import pytest

pytest.importorskip("torch")

from bench.calibrate import (  # noqa: E402
    CALIBRATION_GRID,
    SHIPPED_MAP_STAGE,
    STEP_GRID,
    calibrate,
    cell_score,
    load_calibration,
    loss_stages,
)
from bench.cli import main  # noqa: E402
from bench.config import RunConfig  # noqa: E402
from bench.runner import method_options  # noqa: E402

GRID = {"region": (("loss_scale", (1.0, "sum")),), "bce": (("pos_weight", (3.0, 10.0)), ("bce_dilate", (0, 1)))}
STEPS = (("sgd", 0.05), ("adamw", 1e-3))


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    out = tmp_path_factory.mktemp("calibrate")
    config = RunConfig(methods=("schellingformer", "pointnet2"), dataset="synthetic-v1", n_shapes=12, profile="tiny")
    record = calibrate(config, out, steps=2, grid=GRID, step_grid=STEPS, log=lambda m: None)
    return out, config, record


def test_each_loss_keeps_its_best_cell(calibrated):
    out, _, record = calibrated
    assert json.loads((out / "calibration.json").read_text())["chosen"] == record["chosen"]
    for loss, stages in GRID.items():
        chosen = {}
        for stage, (_, values) in enumerate((*stages, ("step", STEPS))):
            cells = [c for c in record["cells"] if c["loss"] == loss and c["stage"] == stage]
            assert [c["value"] for c in cells] == [list(v) if isinstance(v, tuple) else v for v in values]
            assert all(c["score"] == cell_score(c["per_method"]) for c in cells)
            best = max(cells, key=lambda c: c["score"])  # ties: the first
            assert [c["kept"] for c in cells] == [c is best for c in cells]
            chosen = best["options"]
        assert record["chosen"][loss] == chosen
    sum_cell = [c for c in record["cells"] if c["value"] == "sum"][0]
    assert sum_cell["options"] == {"loss_reduction": "sum", "loss_scale": 1.0}  # Eq. 11 read literally
    for cell in record["cells"]:
        for result in cell["per_method"]:
            assert result["steps"] == 2 and 0.0 <= result["best_val_f1"] <= 1.0


def test_a_dataset_shipping_heat_maps_also_tries_the_target_built_from_the_points():
    shipped = loss_stages("region", CALIBRATION_GRID, STEP_GRID, ships_maps=True)
    options = [option for option, _ in shipped]
    assert options == ["loss_scale", "tau_reference_sigma", "heat_source", "heat_sigma_factor", "step"]
    assert shipped[2] == SHIPPED_MAP_STAGE == ("heat_source", ("dataset", "points"))
    assert "heat_source" not in [o for o, _ in loss_stages("region", CALIBRATION_GRID, STEP_GRID, ships_maps=False)]
    assert "heat_source" not in [o for o, _ in loss_stages("bce", CALIBRATION_GRID, None, ships_maps=True)]


def test_a_rerun_trains_nothing_again(calibrated):
    out, config, record = calibrated
    again = calibrate(config, out, steps=2, grid=GRID, step_grid=STEPS, log=lambda m: None)
    assert [c["per_method"] for c in again["cells"]] == [c["per_method"] for c in record["cells"]]
    # the bce_dilate stage repeats the pos_weight stage's kept cell, and the step stage's sgd lr 0.05
    # the kept cell of bce_dilate: one training each, stored once
    assert len(list((out / "cells" / "pointnet2").glob("*.json"))) == 4


def test_run_applies_the_calibration_under_explicit_options(calibrated):
    out, _, record = calibrated
    calibration = load_calibration(out / "calibration.json", "tiny")
    config = RunConfig(methods=("schellingformer", "pointnet2", "random"), profile="tiny", calibration=calibration,
                       method_options={"pointnet2": {"pos_weight": 7.0}})
    run_fields = {"seed", "profile", "device"}
    unit = {name: {k: v for k, v in method_options(config, name, 0).items() if k not in run_fields}
            for name in config.methods}
    assert unit["schellingformer"] == record["chosen"]["region"]
    assert unit["pointnet2"] == {**record["chosen"]["bce"], "pos_weight": 7.0}
    assert unit["random"] == {}
    with pytest.raises(ValueError, match="made for profile 'tiny', this run uses 'quick'"):
        load_calibration(out / "calibration.json", "quick")


def test_bad_calibration_files_are_one_line_errors(tmp_path, capsys):
    bad = tmp_path / "c.json"
    bad.write_text('{"profile": "tiny"}')
    assert main(["run", "--methods", "random", "--calibration", str(bad), "--out", str(tmp_path / "r")]) == 2
    assert "not a calibration.json" in capsys.readouterr().err
    assert main(["run", "--methods", "random", "--calibration", str(tmp_path / "none.json"),
                 "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no such file" in err[0]


def test_cells_train_the_config_their_options_say(calibrated):
    """Cells resolve from the uncalibrated profile: the mean x 1 cell is the profile's own mean
    loss, not the built-in choice (the summed loss), and so a cell of its own."""
    from methods.learning.config import CALIBRATED, resolve_config

    out, _, record = calibrated
    region = {c["value"]: c for c in record["cells"] if c["loss"] == "region" and c["option"] == "loss_scale"}
    mean1 = region[1.0]["per_method"][0]["config"]
    summed = region["sum"]["per_method"][0]["config"]
    built_in = resolve_config("schellingformer", "region", "tiny").to_dict()  # what a calibrated resolve gives
    assert any(built_in[k] != mean1[k] for k in CALIBRATED["region"])
    assert (mean1["loss_reduction"], mean1["loss_scale"]) == ("mean", 1.0)
    assert (summed["loss_reduction"], summed["loss_scale"]) == ("sum", 1.0)
    assert {k: v for k, v in mean1.items() if k not in ("max_steps", "eval_every", "seed", "progress")} == {
        "method": "schellingformer",
        **{k: v for k, v in resolve_config("schellingformer", "region", "tiny", calibration={}).to_dict().items()
           if k not in ("max_steps", "eval_every", "seed", "progress")}}
    first = [c for c in record["cells"] if c["loss"] == "bce"][0]
    bce_first = first["per_method"][0]["config"]
    defaults = resolve_config("schellingformer", "bce", "tiny", calibration={}).to_dict()
    assert bce_first["pos_weight"] == 3.0 == first["options"]["pos_weight"]  # the cell's own value
    assert all(bce_first[k] == defaults[k] for k in CALIBRATED["bce"] if k not in first["options"])  # not CALIBRATED's
    stored = {p.stem for p in (out / "cells" / "schellingformer").glob("*.json")}
    assert len(stored) == 1 + 1 + len(STEPS) - 1  # mean x 1, sum, and adamw (sgd 0.05 is the sum cell)
    step = [c for c in record["cells"] if c["loss"] == "region" and c["option"] == "step"]
    assert [c["per_method"][0]["config"]["optimizer"] for c in step] == ["sgd", "adamw"]


def test_each_network_also_gets_its_own_best_cell(calibrated):
    _, _, record = calibrated
    for loss, methods in record["methods"].items():
        for method in methods:
            results = [(r["best_val_f1"] or 0.0, c["options"]) for c in record["cells"] if c["loss"] == loss
                       for r in c["per_method"] if r["method"] == method]
            top = max(score for score, _ in results)
            assert record["chosen_per_method"][method] == next(o for score, o in results if score == top)


def test_run_applies_the_per_network_choice(calibrated):
    out, _, record = calibrated
    calibration = load_calibration(out / "calibration.json", "tiny", "per-network")
    config = RunConfig(methods=("schellingformer", "pointnet2"), profile="tiny", calibration=calibration)
    for name in config.methods:
        options = {k: v for k, v in method_options(config, name, 0).items() if k not in {"seed", "profile", "device"}}
        assert options == record["chosen_per_method"][name]
    with pytest.raises(ValueError, match="choose from per-loss, per-network"):
        load_calibration(out / "calibration.json", "tiny", "per-mesh")


def test_the_tables_go_into_the_doc_block(calibrated, tmp_path):
    from reports.calibration_tables import BEGIN, END, calibration_markdown, write_doc_block

    _, _, record = calibrated
    doc = tmp_path / "calibration.md"
    doc.write_text(f"# Calibration\n\n{BEGIN}\nSTALE TABLE\n{END}\n\nafter\n")
    text = calibration_markdown(record)
    write_doc_block(doc, text)
    written = doc.read_text()
    assert "STALE TABLE" not in written and text in written and written.endswith("after\n")
    assert "sgd lr 0.05" in text and "adamw lr 0.001" in text and "CPU minutes" in text
    write_doc_block(doc, text)
    assert doc.read_text() == written  # regenerating is idempotent
    (tmp_path / "plain.md").write_text("no block\n")
    with pytest.raises(ValueError, match="no block between"):
        write_doc_block(tmp_path / "plain.md", text)


def test_each_networks_own_cell_is_named_by_the_stage_that_trained_it():
    from reports.calibration_tables import choice_table

    def cell(value, kept, a, b):
        return {"loss": "bce", "stage": 0, "option": "pos_weight", "value": value, "label": f"{value:g}",
                "options": {"pos_weight": value}, "score": (a + b) / 2, "kept": kept,
                "per_method": [{"method": "a", "best_val_f1": a}, {"method": "b", "best_val_f1": b}]}

    record = {"methods": {"bce": ["a", "b"]}, "cells": [cell(3.0, False, 0.6, 0.4), cell(10.0, True, 0.5, 0.7)],
              "chosen": {"bce": {"pos_weight": 10.0}},
              "chosen_per_method": {"a": {"pos_weight": 3.0}, "b": {"pos_weight": 10.0}}}
    rows = [line.split(" | ") for line in choice_table(record).splitlines()[2:]]
    assert rows[0] == ["| a", "bce", "0.500", "pos_weight = 3 (stage 1)", "0.600 |"]
    assert rows[1] == ["| b", "bce", "0.700", "the shared cell", "0.700 |"]
