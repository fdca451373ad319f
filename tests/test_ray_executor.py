"""The Ray executor on a local instance: the same results as the local executor, and a killed
Ray worker process is retried to the same results. Skipped when Ray is not installed."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from bench.cli import main  # noqa: E402
from tests.meshes import REPO  # noqa: E402
from tests.runs import TINY  # noqa: E402

pytestmark = pytest.mark.slow  # child processes or a full tiny run: make test-fast leaves them out

GRID = ["--methods", "random,curvature,pointnet2", *TINY, "--profile", "tiny", "--option", "pointnet2.epochs=2",
        "--jobs", "2"]


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("local")
    assert main(["run", *GRID, "--out", str(tmp / "run"), "--cache-dir", str(tmp / "cache")]) == 0
    return tmp / "run"


def _ray_run(out, cache) -> list[str]:
    return [sys.executable, "-m", "bench", "run", *GRID, "--executor", "ray", "--out", str(out),
            "--cache-dir", str(cache)]


def test_ray_run_equals_the_local_run(local_run, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    done = subprocess.run(_ray_run(tmp_path / "run", tmp_path / "cache"), cwd=REPO, env=env, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert (tmp_path / "run" / "results.csv").read_text() == (local_run / "results.csv").read_text()


def _descendants(root: int) -> set[int]:
    """Every process below `root` in the process tree (from /proc)."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            parent = int(stat.read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        children.setdefault(parent, []).append(int(stat.parent.name))
    found, todo = set(), [root]
    while todo:
        for child in children.get(todo.pop(), []):
            if child not in found:
                found.add(child)
                todo.append(child)
    return found


def _ray_task_workers(root: int) -> list[int]:
    """Ray task workers started by the run `root` (its local Ray instance), none of another."""
    listed = subprocess.run(["pgrep", "-f", "ray::_run_chunk"], capture_output=True, text=True)
    ours = _descendants(root)
    return [int(p) for p in listed.stdout.split() if int(p) in ours]


def test_a_killed_ray_worker_is_retried_to_the_same_results(local_run, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(_ray_run(tmp_path / "run", tmp_path / "cache"), cwd=REPO, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    killed: list[int] = []

    def kill_one() -> None:
        deadline = time.time() + 300
        while time.time() < deadline and proc.poll() is None and not killed:
            for pid in _ray_task_workers(proc.pid):
                try:
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)
                    break
                except ProcessLookupError:
                    continue
            time.sleep(0.05)

    killer = threading.Thread(target=kill_one)
    killer.start()
    _, err = proc.communicate(timeout=600)
    killer.join()
    assert killed, "no Ray task worker was seen running"
    said = [line for line in err.splitlines() if line.startswith("bench:") or "Error" in line]
    assert proc.returncode == 0, "\n".join(said[-10:])
    assert (tmp_path / "run" / "results.csv").read_text() == (local_run / "results.csv").read_text()


def test_a_missing_cluster_is_one_line(tmp_path, capsys):
    code = main(["run", "--methods", "random", *TINY, "--executor", "ray", "--ray-address", "127.0.0.1:1",
                 "--out", str(tmp_path / "run"), "--cache-dir", str(tmp_path / "cache")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "--ray-address 127.0.0.1:1: cannot join the Ray cluster" in err
    assert len(err.splitlines()) == 1
