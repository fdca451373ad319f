"""CI regression check: the tiny run must reproduce the committed golden numbers, on this
machine and under another SIMD code path.

What is compared where, and the tolerances, are chosen in reports/golden.py and measured in
docs/reproducibility.md: deterministic methods to 1e-9 everywhere, the learned units' first step
to 1e-4 relative everywhere, trained networks to 1e-9 only on the golden's float kernels. To
accept a deliberate change, rerun `make golden` and commit the rewritten file with the reason.
"""
from __future__ import annotations

import copy
import json
import os
import subprocess
import sys

import pytest

from reports import golden as gold
from tests.golden_run import GOLDEN_FILE, check, run_tiny
from tests.simd_paths import baseline_environment, dispatched_targets

pytestmark = pytest.mark.slow  # child processes or a full tiny run: make test-fast leaves them out


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("golden") / "run"
    assert run_tiny(out, cache_dir=out.parent / "cache") == 0
    return out


@pytest.fixture(scope="module")
def golden() -> dict:
    assert GOLDEN_FILE.exists(), "no golden file: run `make golden` and commit it"
    return gold.read_golden(GOLDEN_FILE)


def test_tiny_run_matches_golden(tiny_run, capsys):
    code = check(tiny_run)
    assert code == 0, capsys.readouterr().out


def test_golden_covers_every_method_of_the_run(tiny_run, golden):
    from methods.registry import get_spec, method_names

    entries = golden["entries"]
    run = json.loads((tiny_run / "run.json").read_text())
    assert run["config"]["methods"] == method_names()  # the golden run is --methods all
    for method in method_names():
        for metric in ("f1", "tpr", "fdr", "n_meshes"):
            assert f"{method}/{metric}" in entries, f"{method}/{metric}"
            assert f"{method}/noise@0.3/{metric}" in entries, f"{method}/noise@0.3/{metric}"
        if get_spec(method).learned:
            for key in ("first_loss", "first_grad_norm"):
                assert entries[f"{method}/seed0/{key}"]["compare"] == gold.ALWAYS
            assert entries[f"{method}/f1"]["compare"] == gold.SAME_KERNELS
        else:
            assert entries[f"{method}/f1"]["compare"] == gold.ALWAYS


def _edited(golden: dict, step) -> tuple[dict, set[str]]:
    """A copy of the golden with every numeric entry moved by step(entry), and their names."""
    edited, names = copy.deepcopy(golden), set()
    for name, entry in edited["entries"].items():
        if isinstance(entry["value"], (int, float)):
            entry["value"] = entry["value"] + step(entry)
            names.add(name)
    return edited, names


def test_every_golden_number_edited_beyond_its_tolerance_fails(tiny_run, golden):
    """Deterministic entries moved by 1e-6, the others by twice their tolerance (or 1 for a
    count): every compared entry is reported, and nothing else; within half the tolerance
    nothing is."""
    def beyond(entry):
        return 1e-6 if entry["tolerance"] <= 1e-9 else 2 * entry["tolerance"] if entry["tolerance"] else 1

    edited, names = _edited(golden, beyond)
    result = gold.compare_with_golden(tiny_run, edited)
    changed = {d.entry for d in result.differences if d.kind == "changed"}
    assert changed == names - set(result.not_compared)
    assert {d.kind for d in result.differences} == {"changed"}
    assert all(golden["entries"][n]["compare"] == gold.SAME_KERNELS for n in result.not_compared)
    within, _ = _edited(golden, lambda entry: 0.5 * entry["tolerance"])
    assert gold.compare_with_golden(tiny_run, within).differences == []


def test_golden_holds_under_another_simd_path(tmp_path):
    """The tiny run in a child process with numpy's dispatched kernels, OpenBLAS's AVX kernels
    and torch's vector kernels switched off reproduces every entry compared across machines."""
    if not dispatched_targets():
        pytest.skip("numpy uses no dispatched SIMD kernel here: there is no second path to try")
    out = tmp_path / "run"
    # a fresh cache: the child generates the meshes and computes every field itself
    result = subprocess.run([sys.executable, "-m", "tests.golden_run", "--out", str(out), "--cache-dir",
                             str(tmp_path / "cache")], env=baseline_environment(), capture_output=True, text=True,
                            timeout=1200)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-2000:]
    kernels = json.loads((out / "run.json").read_text())["provenance"]["float_kernels"]
    assert kernels["numpy_dispatch"] == [] and kernels["torch_cpu_capability"] == "DEFAULT"
    assert "not compared" in result.stdout and "golden check passed" in result.stdout


def test_golden_follows_compiled_training_steps(tiny_run, golden, tmp_path):
    """SchellingFormer and PointNet++ of the tiny run trained again with compiled steps
    (`SCHELLING_COMPILE`) in a child process: the run records them in its float kernels, the
    golden check leaves their trained entries out as it does on another SIMD path, and every
    entry of theirs that it compares (the first step's loss and gradient norm, the counts) holds."""
    from methods.learning.compiled import COMPILABLE, ENV, compile_unavailable
    from tests.golden_run import RUN_ARGS

    if reason := compile_unavailable():
        pytest.skip(reason)

    out = tmp_path / "run"
    args = list(RUN_ARGS)
    args[args.index("--methods") + 1] = ",".join(COMPILABLE)
    env = {**os.environ, ENV: ",".join(COMPILABLE)}
    result = subprocess.run([sys.executable, "-m", "bench", "run", *args, "--out", str(out), "--cache-dir",
                             str(tiny_run.parent / "cache")], env=env, capture_output=True, text=True, timeout=1800)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-2000:]
    run = json.loads((out / "run.json").read_text())
    assert run["provenance"]["float_kernels"]["compiled_step"]["networks"] == sorted(COMPILABLE)
    assert {u: r["training"].get("compiled_step") for u, r in run["units"].items()} == {
        f"{m}__seed0": "inductor" for m in COMPILABLE}
    checked = gold.compare_with_golden(out, golden)
    ours = {name for name in golden["entries"] if name.split("/")[0] in COMPILABLE}
    trained = {name for name in ours if golden["entries"][name]["compare"] == gold.SAME_KERNELS}
    assert trained and trained <= set(checked.not_compared)
    compared = ours - set(checked.not_compared)
    assert {f"{m}/seed0/{key}" for m in COMPILABLE for key in ("first_loss", "first_grad_norm")} <= compared
    assert [d for d in checked.differences if d.entry in ours] == []
