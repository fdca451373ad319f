"""Data-parallel training (methods.learning.distributed): two gloo processes on this CPU.

Each world runs the `tiny` profile on small bumpy icospheres; the two-process runs are
spawned with torch.multiprocessing, the one-process reference runs in the test process.
"""
from __future__ import annotations

import csv
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from methods.registry import create_method  # noqa: E402
from tests.meshes import bumpy_sphere  # noqa: E402

pytestmark = pytest.mark.slow  # child processes or a full tiny run: make test-fast leaves them out

# [suite choice] How closely W gloo processes reproduce one process with the same global batch
# (dropout off, the only part drawn per rank). One step: the gradients agree to 2.5e-5 of the
# largest gradient (SchellingFormer) and 2.3e-6 (DGCNN), the float32 rounding of sums taken in
# another order, under torch's AVX-512, AVX2 and default kernels alike. Training then amplifies
# such differences at a rate that depends on the kernels and the inputs, so curves are compared
# only where that amplification was measured small (docs/reproducibility.md):
# - DGCNN-SPHM, first round: at most 1.2e-5 relative (train loss), 0 (validation) here under the
#   three kernels; later rounds up to 3.7e-4 here and 4.4e-3 on an AVX2-only AMD EPYC, so they
#   get LATER_RTOL.
# - SchellingFormer's tiny training is chaotic from the second step on: its first-round
#   training loss moved 1.2% between one and two processes under the default kernels (0.8%
#   for a 1e-6 relative nudge of the initial weights); it is checked by the one-step test only.
ONE_STEP_ATOL = 2e-5  # parameters after one SGD step (lr 0.05)
CURVE_RTOL = 1e-3  # training and validation loss, first round
SCORE_RTOL = 5e-3  # the validation score (a correlation of the min-max-scaled maps), first round
LATER_RTOL = 2e-2  # any of them, later rounds


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _validation_score(maps) -> float:
    """A deterministic validation number of the maps (any function of them would do)."""
    return float(np.mean([m.mean() for m in maps]))


class _DecomposableScore:
    """The same number as `_validation_score`, scored mesh by mesh on each rank."""

    def per_mesh(self, index, saliency):
        return float(saliency.mean())

    def combine(self, parts):
        return float(np.mean(parts))

    def __call__(self, maps):
        return self.combine([self.per_mesh(i, m) for i, m in enumerate(maps)])


def _fit(job: dict):
    samples = [bumpy_sphere(i) for i in range(job["n_train"])]
    validation = [bumpy_sphere(100 + i) for i in range(job["n_val"])]
    method = create_method(job["method"], profile="tiny", **job["overrides"])
    score = _DecomposableScore() if job.get("decomposable") else _validation_score
    method.fit(samples, seed=0, workdir=Path(job["workdir"]), validation=validation,
               val_score=score if validation else None)
    return method


def _worker(rank: int, world: int, port: int, job: dict) -> None:
    import torch.distributed as dist

    from methods.learning import loop

    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port))
    dist.init_process_group("gloo", rank=rank, world_size=world)
    torch.set_num_threads(1)
    out = Path(job["out"])
    real_save = loop.atomic_save

    def recorded_save(obj, path):
        with (out / f"saves_rank{rank}.txt").open("a") as fh:
            fh.write(f"{Path(path).name}\n")
        real_save(obj, path)

    loop.atomic_save = recorded_save
    try:
        method = _fit(job)
        torch.save(method._model.state_dict(), out / f"params_rank{rank}.pt")
        summary = {k: v for k, v in method.training_summary.items() if k != "rounds"}
        (out / f"summary_rank{rank}.json").write_text(json.dumps(summary))
    finally:
        loop.atomic_save = real_save
        dist.destroy_process_group()


def run_world(tmp: Path, label: str, world: int, **job) -> Path:
    """Train `job` on `world` processes; returns the folder with its workdir and outputs."""
    out = tmp / label
    out.mkdir(parents=True, exist_ok=True)
    job = {"method": "schellingformer", "n_train": 4, "n_val": 0, "overrides": {}, "workdir": str(out / "work"),
           "out": str(out), **job}
    if world == 1:
        previous = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            method = _fit(job)
        finally:
            torch.set_num_threads(previous)
        torch.save(method._model.state_dict(), out / "params_rank0.pt")
        summary = {k: v for k, v in method.training_summary.items() if k != "rounds"}
        (out / "summary_rank0.json").write_text(json.dumps(summary))
        return out
    torch.multiprocessing.spawn(_worker, args=(world, _free_port(), job), nprocs=world, join=True)
    return out


def _params(out: Path, rank: int = 0) -> dict:
    return torch.load(out / f"params_rank{rank}.pt", weights_only=True)


def _log(out: Path) -> list[dict]:
    with (out / "work" / "train_log.csv").open() as fh:
        return list(csv.DictReader(fh))


def _summary(out: Path, rank: int = 0) -> dict:
    return json.loads((out / f"summary_rank{rank}.json").read_text())


def test_two_ranks_end_identical_and_only_rank0_writes(tmp_path):
    out = run_world(tmp_path, "ddp", 2, n_val=3, overrides={"epochs": 2})
    first, second = _params(out, 0), _params(out, 1)
    assert first.keys() == second.keys()
    for key in first:  # gradients all-reduced, BatchNorm statistics summed: the same model on both ranks
        assert torch.equal(first[key], second[key]), key
    saves0 = (out / "saves_rank0.txt").read_text().split()
    assert "last.pt" in saves0 and "best.pt" in saves0
    assert not (out / "saves_rank1.txt").exists()  # rank 1 wrote no checkpoint
    assert [int(r["step"]) for r in _log(out)] == [2, 4]  # one log, one row per round
    assert _summary(out, 0)["world_size"] == 2 and _summary(out, 1)["best_metric"] == _summary(out, 0)["best_metric"]


@pytest.mark.parametrize("method", ["schellingformer", "dgcnn-sphm"])
def test_one_step_on_two_processes_equals_one_process(tmp_path, method):
    # SGD, whose step is proportional to the all-reduced gradient: AdamW's first step is the sign of
    # each gradient entry, so float noise in an entry near zero would move that parameter by 2 lr
    job = {"method": method, "n_train": 2, "overrides": {"epochs": 1, "dropout": 0.0, "bn_recalibrate": False,
                                                         "optimizer": "sgd", "lr": 0.05}}
    single, double = run_world(tmp_path, "single", 1, **job), run_world(tmp_path, "double", 2, **job)
    a, b = _params(single), _params(double)
    moved = max(float((a[k] - b[k]).abs().max()) for k in a if a[k].is_floating_point())
    assert moved <= ONE_STEP_ATOL
    assert any(not torch.equal(a[k], b[k]) for k in a)  # two genuinely different computations


FIRST_ROUND = (("train_loss", CURVE_RTOL), ("val_loss", CURVE_RTOL), ("val_f1", SCORE_RTOL))


@pytest.mark.parametrize("n_train,decomposable", [(5, True), (4, False)])
def test_two_processes_follow_the_one_process_curves(tmp_path, n_train, decomposable):
    """Same global batch (2 meshes): 2 ranks of one mesh each against one process of two.
    Five training meshes leave a last batch of one mesh per epoch, where rank 1 is idle; three
    validation meshes are shared 2 + 1 (scored per rank when the score is decomposable)."""
    job = {"method": "dgcnn-sphm", "n_train": n_train, "n_val": 3, "overrides": {"epochs": 3, "dropout": 0.0}}
    one = _log(run_world(tmp_path, "single", 1, **job))
    two = _log(run_world(tmp_path, "double", 2, decomposable=decomposable, **job))
    assert [r["step"] for r in one] == [r["step"] for r in two] and len(one) == 3
    for key, rtol in FIRST_ROUND:
        for round_, tolerance in ((0, rtol), (1, LATER_RTOL), (2, LATER_RTOL)):
            np.testing.assert_allclose(float(two[round_][key]), float(one[round_][key]), rtol=tolerance,
                                       err_msg=f"{key}, round {round_ + 1}")


def test_resume_with_more_epochs_and_with_another_world_size(tmp_path):
    straight = run_world(tmp_path, "straight", 2, overrides={"epochs": 4, "lr_gamma": 1.0})
    resumed = run_world(tmp_path, "resumed", 2, overrides={"epochs": 2, "lr_gamma": 1.0})
    resumed = run_world(tmp_path, "resumed", 2, overrides={"epochs": 4, "lr_gamma": 1.0})
    assert _summary(resumed)["resumed_from_step"] == 4
    assert [int(r["step"]) for r in _log(resumed)] == [2, 4, 6, 8]
    for key, value in _params(straight).items():
        assert torch.equal(value, _params(resumed)[key]), key
    # the two-process checkpoint resumes on one process (and the other way round)
    mixed = run_world(tmp_path, "mixed", 2, overrides={"epochs": 2, "lr_gamma": 1.0})
    mixed = run_world(tmp_path, "mixed", 1, overrides={"epochs": 4, "lr_gamma": 1.0})
    assert _summary(mixed)["resumed_from_step"] == 4 and _summary(mixed)["steps"] == 8
    assert [int(r["step"]) for r in _log(mixed)] == [2, 4, 6, 8]


def test_bench_train_under_torchrun_then_bench_run_evaluates(tmp_path):
    """The documented path: torchrun trains the unit, bench run with the same flags predicts
    and evaluates it without training again."""
    flags = ["--methods", "schellingformer", "--dataset", "synthetic-v1", "--n-shapes", "24", "--profile", "tiny",
             "--device", "cpu", "--out", str(tmp_path / "run"), "--cache-dir", str(tmp_path / "cache"), "--jobs", "1"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    trained = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2",
                              "-m", "bench", "train", *flags], capture_output=True, text=True, env=env, timeout=600)
    assert trained.returncode == 0, trained.stderr[-3000:]
    assert "on 2 process(es)" in trained.stderr
    best = tmp_path / "run" / "models" / "schellingformer" / "seed0" / "best.pt"
    assert torch.load(best, weights_only=True)["bn_recalibrated"]
    record = json.loads((tmp_path / "run" / "run.json").read_text())
    assert record["status"] == "training"
    ran = subprocess.run([sys.executable, "-m", "bench", "run", *flags], capture_output=True, text=True, env=env,
                         timeout=600)
    assert ran.returncode == 0, ran.stderr[-3000:]
    record = json.loads((tmp_path / "run" / "run.json").read_text())
    assert record["status"] == "finished"
    unit = record["units"]["schellingformer__seed0"]
    assert unit["times"]["fit_s"] < 30 and unit["training"]["steps"] > 0  # loaded, not trained again
    # a different configuration is refused by bench train, naming the folder
    other = subprocess.run([sys.executable, "-m", "bench", "train", *flags, "--tolerance", "0.1"],
                           capture_output=True, text=True, env=env, timeout=600)
    assert other.returncode == 2 and "different configuration" in other.stderr


def test_bench_train_refuses_a_classical_method(tmp_path, capsys):
    from bench.cli import main

    assert main(["train", "--methods", "curvature", "--out", str(tmp_path / "run")]) == 2
    assert "'curvature' is not a learned method" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()
