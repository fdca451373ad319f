"""`bench calibrate`: per-loss options chosen on the tuning split, resumable, applied by `bench run`."""
from __future__ import annotations

import json

import pytest

pytest.importorskip("torch")

from bench.calibrate import calibrate, cell_score, load_calibration  # noqa: E402
from bench.cli import main  # noqa: E402
from bench.config import RunConfig  # noqa: E402
from bench.runner import method_options  # noqa: E402

GRID = {"region": (("loss_scale", (1.0, "sum")),), "bce": (("pos_weight", (3.0, 10.0)), ("bce_dilate", (0, 1)))}


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    out = tmp_path_factory.mktemp("calibrate")
    config = RunConfig(methods=("schellingformer", "pointnet2"), dataset="synthetic-v1", n_shapes=12, profile="tiny")
    record = calibrate(config, out, steps=2, grid=GRID, log=lambda m: None)
    return out, config, record


def test_each_loss_keeps_its_best_cell(calibrated):
    out, _, record = calibrated
    assert json.loads((out / "calibration.json").read_text())["chosen"] == record["chosen"]
    for loss, stages in GRID.items():
        chosen = {}
        for stage, (_, values) in enumerate(stages):
            cells = [c for c in record["cells"] if c["loss"] == loss and c["stage"] == stage]
            assert [c["value"] for c in cells] == list(values)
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


def test_a_rerun_trains_nothing_again(calibrated):
    out, config, record = calibrated
    again = calibrate(config, out, steps=2, grid=GRID, log=lambda m: None)
    assert [c["per_method"] for c in again["cells"]] == [c["per_method"] for c in record["cells"]]
    # the bce_dilate stage repeats the pos_weight stage's kept cell: one training, stored once
    assert len(list((out / "cells" / "pointnet2").glob("*.json"))) == 3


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
