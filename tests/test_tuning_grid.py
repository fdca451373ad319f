"""The grid-edge rule of the (t, d) tuning: an optimum on an open edge grows the axis outward."""
from __future__ import annotations

import json

import pytest

from bench.cli import main
from metrics.tuning import D_BOUNDS, T_BOUNDS, TunedExtraction, extended_axes, on_hard_bound
from tests.runs import TINY

T, D = (0.5, 1.0, 2.0, 3.0, 5.0, 10.0), (0.05, 0.08, 0.1, 0.15, 0.2)


def choice(t, d):
    return TunedExtraction(top_percent=t, min_separation=d, tuned_f1=0.5, grid_f1={})


def test_interior_choices_leave_the_grid_alone():
    assert extended_axes(T, D, choice(3.0, 0.1)) is None
    assert not on_hard_bound(choice(3.0, 0.1))


def test_edges_grow_by_one_geometric_step_outward():
    assert extended_axes(T, D, choice(10.0, 0.1)) == ((*T, 15.0), D)
    assert extended_axes(T, D, choice(3.0, 0.2)) == (T, (*D, 0.3))
    assert extended_axes(T, D, choice(0.5, 0.05)) == ((0.333, *T), (0.0333, *D))  # three significant digits
    assert extended_axes(T, D, choice(10.0, 0.2)) == ((*T, 15.0), (*D, 0.3))


def test_hard_bounds_stop_the_rule_and_are_flagged():
    top = (*T, 33.8, T_BOUNDS[1])
    assert extended_axes(top, D, choice(T_BOUNDS[1], 0.1)) is None
    assert on_hard_bound(choice(T_BOUNDS[1], 0.1))
    assert extended_axes(T, (*D, 0.3, 0.45), choice(3.0, 0.45)) == (T, (*D, 0.3, 0.45, D_BOUNDS[1]))
    assert on_hard_bound(choice(3.0, D_BOUNDS[0]))


@pytest.mark.slow
def test_a_run_whose_optimum_lies_past_the_grid_extends_it(tmp_path):
    args = ["--methods", "curvature", *TINY, "--d-grid", "0.01,0.02", "--cache-dir", str(tmp_path / "cache")]
    assert main(["run", *args, "--out", str(tmp_path / "grown")]) == 0
    assert main(["run", *args, "--out", str(tmp_path / "fixed"), "--no-grid-extension"]) == 0
    grown = json.loads((tmp_path / "grown" / "run.json").read_text())["units"]["curvature__seed0"]["extraction"]
    fixed = json.loads((tmp_path / "fixed" / "run.json").read_text())["units"]["curvature__seed0"]["extraction"]
    assert fixed["grid_extensions"] == 0 and fixed["separations"] == [0.01, 0.02] and fixed["min_separation"] == 0.02
    assert grown["grid_extensions"] >= 1 and len(grown["separations"]) > 2
    assert grown["min_separation"] > 0.02 and grown["tune_f1"] >= fixed["tune_f1"]
    interior = grown["separations"][0] < grown["min_separation"] < grown["separations"][-1]
    assert interior or grown["on_hard_bound"]
    assert len(grown["grid_f1"]) == len(grown["separations"]) * len(grown["top_percents"])
