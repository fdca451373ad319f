"""Feedback a person can follow in a log (nohup, Slurm, CI): periodic one-line progress when
stderr is not a terminal, and Python warnings as one line each, each once."""
from __future__ import annotations

import io
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from bench import progress as progress_module
from bench.progress import LogProgress
from bench.warning_lines import show_one_line


class FakeClock:
    def __init__(self, step: float) -> None:
        self.now, self.step = 0.0, step

    def __call__(self) -> float:
        self.now += self.step
        return self.now


def test_log_progress_writes_a_line_per_interval_and_a_closing_line():
    out = io.StringIO()
    items = list(LogProgress(range(10), desc="shapes", total=None, interval=3.0, stream=out, clock=FakeClock(1.0)))
    assert items == list(range(10))
    lines = out.getvalue().splitlines()
    assert lines[0] == "shapes: 3/10 (30 %), 3 s, about 7 s left"
    assert lines[-1] == "shapes: done, 10 in 11 s"
    assert len(lines) == 4  # after items 3, 6 and 9 (3, 6, 9 s), then the closing line


def test_a_short_loop_stays_silent():
    out = io.StringIO()
    list(LogProgress(range(3), desc="x", total=3, interval=30.0, stream=out, clock=FakeClock(1.0)))
    assert out.getvalue() == ""


def test_driven_by_hand_like_tqdm():
    out = io.StringIO()
    bar = LogProgress(None, desc="ray", total=6, interval=2.0, stream=out, clock=FakeClock(1.0))
    for _ in range(3):
        bar.update(2)
    bar.close()
    assert bar.n == 6 and out.getvalue().splitlines()[-1].startswith("ray: done, 6 in")


def test_not_a_terminal_means_lines_and_zero_means_silence(monkeypatch):
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    monkeypatch.delenv("SCHELLING_PROGRESS", raising=False)
    assert isinstance(progress_module.progress(range(3), desc="a"), LogProgress)
    monkeypatch.setenv("SCHELLING_PROGRESS", "0")
    assert list(progress_module.progress(range(3), desc="a")) == [0, 1, 2]
    assert sys.stderr.getvalue() == ""


def test_a_warning_is_one_line_and_shown_once():
    out = io.StringIO()
    for _ in range(3):
        show_one_line(UserWarning("cup-0212: heat-method geodesics\n fall back"), UserWarning, "x.py", 3, file=out)
    assert out.getvalue() == "bench: warning: cup-0212: heat-method geodesics fall back (UserWarning)\n"


@pytest.mark.slow
def test_a_logged_command_reads_as_lines(tmp_path):
    """`bench predict` on a file that needs a repair, stderr to a file as under nohup: the warning
    is one line, no Python source line appears, progress lines are whole lines."""
    import trimesh

    mesh = trimesh.creation.icosphere(2)
    vertices = np.vstack([mesh.vertices, mesh.vertices[:1]])  # one duplicate vertex: merged on load
    faces = mesh.faces.copy()
    faces[0, 0] = len(vertices) - 1
    path = tmp_path / "dup.obj"
    trimesh.Trimesh(vertices, faces, process=False).export(path)
    log = tmp_path / "log"
    env = {**os.environ, "SCHELLING_PROGRESS_INTERVAL": "0"}
    env.pop("SCHELLING_PROGRESS", None)
    bench = Path(sys.executable).with_name("bench")
    with open(log, "w") as stderr:
        done = subprocess.run([str(bench), "predict", str(path), "--method", "curvature"], stdout=subprocess.PIPE,
                              stderr=stderr, env=env, text=True, timeout=300)
    assert done.returncode == 0
    text = log.read_text()
    warnings_shown = [line for line in text.splitlines() if line.startswith("bench: warning:")]
    assert len(warnings_shown) == 1 and "merged" in warnings_shown[0]
    assert "warnings.warn(" not in text and "\r" not in text


def _bench(args, tmp_path, **env_extra):
    env = {**os.environ, **env_extra}
    env.pop("SCHELLING_PROGRESS", None)
    bench = Path(sys.executable).with_name("bench")
    return subprocess.run([str(bench), *args], capture_output=True, text=True, env=env, timeout=300, cwd=tmp_path)


@pytest.mark.slow
def test_quiet_and_verbose(tmp_path):
    """-q: the results and warnings only; -v: warnings in Python's own form with their source;
    either before or after the subcommand."""
    common = ["--methods", "random", "--dataset", "synthetic-v1", "--n-shapes", "12",
              "--cache-dir", str(tmp_path / "c")]
    normal = _bench(["run", *common, "--out", "a"], tmp_path)
    quiet = _bench(["-q", "run", *common, "--out", "b"], tmp_path)
    quiet_after = _bench(["run", "-q", *common, "--out", "c"], tmp_path)
    verbose = _bench(["run", "-v", *common, "--out", "d"], tmp_path)
    assert normal.returncode == quiet.returncode == quiet_after.returncode == verbose.returncode == 0
    assert "train +" in normal.stderr and "train +" not in quiet.stderr and "train +" not in quiet_after.stderr
    assert all(line.startswith("bench: warning:") for line in quiet.stderr.splitlines())
    assert "| random |" in quiet.stdout and quiet.stdout.count("\n") == normal.stdout.count("\n")
    assert ".py:" in verbose.stderr and ": SmallSplitWarning: " in verbose.stderr  # Python's form, with the source
    assert "bench: warning:" not in verbose.stderr


def test_a_split_too_small_to_mean_anything_is_named(tmp_path):
    from bench.config import RunConfig
    from bench.runner import MIN_SPLIT_MESHES, SmallSplitWarning, prepare_data

    with pytest.warns(SmallSplitWarning, match=r"tuning split has 1 mesh and the test split has 6 meshes"):
        prepare_data(RunConfig(methods=("random",), dataset="synthetic-v1", n_shapes=12))
    with warnings.catch_warnings():
        warnings.simplefilter("error", SmallSplitWarning)
        data = prepare_data(RunConfig(methods=("random",), dataset="synthetic-v1", n_shapes=120))
    assert len(data.tune) >= MIN_SPLIT_MESHES and len(data.test) >= MIN_SPLIT_MESHES
