"""CI regression check: the tiny deterministic run must reproduce the committed golden numbers.

Tolerances (chosen in reports/golden.py): 1e-9 for deterministic classical methods, 0.02 for
learned ones, 0 for counts and the chosen t and d. To accept a deliberate change, rerun
`make golden` and commit the rewritten file with the reason.
"""
from __future__ import annotations

import json

import pytest

from tests.golden_run import GOLDEN_FILE, check, run_tiny


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("golden") / "run"
    assert run_tiny(out, cache_dir=out.parent / "cache") == 0
    return out


def test_tiny_run_matches_golden(tiny_run, capsys):
    assert GOLDEN_FILE.exists(), "no golden file: run `make golden` and commit it"
    code = check(tiny_run)
    assert code == 0, capsys.readouterr().out


def test_golden_covers_every_method_of_the_run(tiny_run):
    from methods.registry import method_names

    entries = json.loads(GOLDEN_FILE.read_text())["entries"]
    run = json.loads((tiny_run / "run.json").read_text())
    assert run["config"]["methods"] == method_names()  # the golden run is --methods all
    for method in method_names():
        for metric in ("f1", "tpr", "fdr", "n_meshes"):
            assert f"{method}/{metric}" in entries, f"{method}/{metric}"
            assert f"{method}/noise@0.3/{metric}" in entries, f"{method}/noise@0.3/{metric}"
