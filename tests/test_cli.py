"""`bench` end to end on a tiny synthetic set, including resume after a kill."""
from __future__ import annotations

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from bench.cli import main
from bench.store import RESULT_COLUMNS
from tests.meshes import REPO
from tests.runs import TINY


def run_cli(args, tmp_path):
    return main(["run", *args, "--cache-dir", str(tmp_path / "cache")])


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("demo")
    out = tmp / "run"
    assert run_cli(["--methods", "random,curvature", *TINY, "--out", str(out)], tmp) == 0
    return out


def test_run_writes_long_results_and_record(demo_run, capsys):
    rows = list(csv.DictReader((demo_run / "results.csv").open()))
    assert tuple(rows[0]) == RESULT_COLUMNS
    assert {r["method"] for r in rows} == {"random", "curvature"}
    metrics = {r["metric"] for r in rows}
    assert {"f1", "tpr", "fdr", "n_pred", "n_gt", "f1@r=0.05"} <= metrics
    per_mesh = {(r["method"], r["mesh_id"]) for r in rows if r["metric"] == "f1"}
    record = json.loads((demo_run / "run.json").read_text())
    assert len(per_mesh) == 2 * record["split"]["n_test"]
    assert record["status"] == "finished"
    commit = record["provenance"]["git"]["commit"]
    if (REPO / ".git").exists():  # a checkout records its commit; only an exported tree has none
        assert re.fullmatch(r"[0-9a-f]{40}", commit), commit
    else:
        assert commit is None
    assert set(record["provenance"]["packages"]) >= {"numpy", "trimesh", "libigl"}
    for unit in ("random__seed0", "curvature__seed0"):
        ext = record["units"][unit]["extraction"]
        assert ext["top_percent"] in ext["top_percents"] and ext["min_separation"] in ext["separations"]
        assert set(record["config"]["eval"]["top_percents"]) <= set(ext["top_percents"])  # grown, never shrunk
        assert set(record["config"]["eval"]["separations"]) <= set(ext["separations"])
        times = record["units"][unit]["times"]
        assert 0 < times["predict_s"] < 600 and 0 < times["score_s"] < 600


def test_run_prints_markdown_summary(tmp_path, capsys):
    out = tmp_path / "run"
    assert run_cli(["--methods", "random", *TINY, "--out", str(out)], tmp_path) == 0
    text = capsys.readouterr().out
    assert "| method | F1 ↑ | TPR ↑ | FDR ↓ | MDE ↓ |" in text
    assert "| random | " in text


def test_rerun_keeps_finished_units(demo_run, tmp_path, capsys):
    before = (demo_run / "results.csv").read_text()
    assert run_cli(["--methods", "random,curvature", *TINY, "--out", str(demo_run)], tmp_path) == 0
    assert "already finished" in capsys.readouterr().err
    assert (demo_run / "results.csv").read_text() == before


def test_changed_config_refuses_to_mix(demo_run, tmp_path, capsys):
    code = run_cli(["--methods", "random", *TINY, "--tolerance", "0.1", "--out", str(demo_run)], tmp_path)
    assert code == 2
    assert "different configuration" in capsys.readouterr().err


def _children(pid: int) -> set[int]:
    """Pids whose parent is `pid` (Linux /proc)."""
    out = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.add(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_kill_and_resume_gives_same_table(demo_run, tmp_path):
    """SIGKILL while worker processes are busy: finished units survive, no worker outlives the
    run, and the resumed run gives the uninterrupted run's table."""
    out = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    base = [sys.executable, "-m", "bench", "run", *TINY, "--out", str(out), "--cache-dir", str(tmp_path / "cache"),
            "--jobs", "2"]
    subprocess.run([*base, "--methods", "random"], cwd=REPO, env=env, check=True, capture_output=True)
    cmd = [*base, "--methods", "random,curvature"]
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    workers: set[int] = set()
    while time.time() < deadline and proc.poll() is None:
        if (out / "saliency" / "curvature").exists():
            workers = _children(proc.pid)
            if workers:
                break
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert workers, "the run had no worker processes when it was killed"
    assert (out / "units" / "random__seed0.json").exists()
    assert not (out / "units" / "curvature__seed0.sha256").exists(), "the kill landed after the run finished"
    deadline = time.time() + 10
    while any(_alive(w) for w in workers) and time.time() < deadline:
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers), "worker processes outlived the killed run"
    subprocess.run(cmd, cwd=REPO, env=env, check=True, capture_output=True)
    assert (out / "results.csv").read_text() == (demo_run / "results.csv").read_text()


def test_ls_lists_methods_and_datasets(capsys):
    assert main(["ls"]) == 0
    text = capsys.readouterr().out
    assert "random" in text and "curvature" in text and "schelling2012" in text and "shrec07-bim" in text


def test_predict_json_and_text(tmp_path, capsys):
    import trimesh

    path = tmp_path / "ball.ply"
    trimesh.creation.icosphere(3).export(path)
    assert main(["predict", str(path), "--method", "curvature", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["n_vertices"] == 642 and result["points"]
    assert {"vertex", "xyz", "saliency"} <= set(result["points"][0])
    assert main(["predict", str(path), "--method", "random"]) == 0
    assert "Schelling points by random" in capsys.readouterr().out


def test_predict_bad_file_is_a_clear_error(tmp_path, capsys):
    path = tmp_path / "broken.off"
    path.write_text("")
    assert main(["predict", str(path)]) == 2
    assert "broken.off: file is empty" in capsys.readouterr().err


def test_unknown_method_is_a_clear_error(tmp_path, capsys):
    assert run_cli(["--methods", "curvture", *TINY, "--out", str(tmp_path / "x")], tmp_path) == 2
    assert "did you mean curvature" in capsys.readouterr().err


def test_predict_uses_a_runs_tuned_extraction(demo_run, tmp_path, capsys):
    import trimesh

    path = tmp_path / "ball.obj"
    trimesh.creation.icosphere(3).export(path)
    ext = json.loads((demo_run / "run.json").read_text())["units"]["curvature__seed0"]["extraction"]
    assert main(["predict", str(path), "--method", "curvature", "--run", str(demo_run), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert (result["top_percent"], result["min_separation"]) == (ext["top_percent"], ext["min_separation"])


@pytest.mark.slow
def test_one_tuning_split_for_every_method_and_seed(tmp_path):
    """Learned methods are fitted without the tuning split, validated on it, and every unit
    tunes (t, d) on the same meshes; the split is recorded."""
    out = tmp_path / "run"
    assert run_cli(["--methods", "curvature,pointnet2", "--dataset", "synthetic-v1", "--n-shapes", "18",
                    "--seed", "0,1", "--profile", "tiny", "--out", str(out)], tmp_path) == 0
    record = json.loads((out / "run.json").read_text())
    split = record["split"]
    tune, test = set(split["tune_ids"]), set(split["test_ids"])
    assert tune and not tune & test and split["n_fit"] + split["n_tune"] == split["n_train"]
    for unit in ("pointnet2__seed0", "pointnet2__seed1"):
        training = record["units"][unit]["training"]
        assert (training["n_train"], training["n_val"]) == (split["n_fit"], split["n_tune"])
        assert training["stop_reason"] == "budget" and training["steps"] >= 1
        assert 0.0 <= training["best_val_f1"] <= 1.0
    saliency = {p.stem for p in (out / "saliency" / "curvature" / "seed0").glob("*.npy")}
    assert saliency == tune | test  # only the meshes that are tuned on or scored are predicted
    with open(out / "models" / "pointnet2" / "seed0" / "train_log.csv") as fh:
        assert all(r["val_f1"] != "" for r in csv.DictReader(fh))  # validated on the tuning F1


def test_tuning_fraction_is_validated(tmp_path, capsys):
    assert run_cli(["--methods", "random", *TINY, "--tuning-fraction", "1.5", "--out", str(tmp_path / "r")],
                   tmp_path) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("bench: error: --tuning-fraction") and len(err.splitlines()) == 1
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("argv, names", [
    (["run", "--option", "msg.scales"], "--option"),
    (["run", "--tuning-fraction", "0"], "--tuning-fraction"),
    (["train", "--methods", "curvature"], "--methods"),
    (["calibrate", "--calibration", "x.json"], "--calibration"),
    (["run", "--tolerance", "-1"], "--tolerance"),
    (["run", "--methods", "nosuch"], "nosuch"),
    (["run", "--profile", "tin"], "--profile"),
    (["run", "--methods", "msg[foo=1]"], "foo"),
])
def test_one_error_form_and_exit_code_for_bad_input(argv, names, tmp_path, capsys):
    """Every bad value or option: one line starting "bench: error:" (argparse's own say "bench
    <command>: error:"), exit code 2, nothing written."""
    try:
        code = main([*argv, "--out", str(tmp_path / "r")])
    except SystemExit as exc:  # argparse exits by itself
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert err.startswith(("bench: error:", f"bench {argv[0]}: error:")) and names in err
    assert not (tmp_path / "r").exists()


@pytest.mark.slow
def test_diverged_training_is_one_line_and_keeps_finished_units(tmp_path, capsys):
    out = tmp_path / "run"
    code = run_cli(["--methods", "random,pointnet2", *TINY, "--profile", "tiny", "--option", "pointnet2.lr=1e30",
                    "--out", str(out)], tmp_path)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and err[-1].startswith("bench: error: pointnet2: training loss diverged"), err
    assert "grad_clip" in err[-1] and not any("Traceback" in line for line in err)
    assert (out / "units" / "random__seed0.json").exists()


@pytest.mark.slow
def test_default_dataset_is_v3_and_recorded_by_version(tmp_path, capsys):
    out = tmp_path / "v3"
    assert run_cli(["--methods", "random", "--n-shapes", "32", "--out", str(out)], tmp_path) == 0
    record = json.loads((out / "run.json").read_text())
    assert record["config"]["dataset"] == "synthetic-v3"
    # 32 shapes in 20 classes: 12 classes have two shapes, one of which goes to test
    assert record["split"]["n_test"] == 12 and all("-" in m for m in record["split"]["test_ids"])


def test_a_record_from_before_v2_is_v1_and_refuses_v2(demo_run, tmp_path, capsys):
    import shutil

    old = tmp_path / "old"
    shutil.copytree(demo_run, old)
    info = json.loads((old / "run.json").read_text())
    info["config"]["dataset"] = "synthetic"  # as written before synthetic-v2 existed
    (old / "run.json").write_text(json.dumps(info))
    assert run_cli(["--methods", "random", *TINY, "--out", str(old)], tmp_path) == 0  # it was v1
    capsys.readouterr()
    assert run_cli(["--methods", "random", "--dataset", "synthetic", "--n-shapes", "12", "--out", str(old)],
                   tmp_path) == 2
    assert "dataset" in capsys.readouterr().err


def test_datasets_describe_prints_the_real_collection_beside(tmp_path, capsys):
    out_json = tmp_path / "stats.json"
    assert main(["datasets", "describe", "synthetic-v1", "--n-shapes", "6", "--cache-dir", str(tmp_path / "cache"),
                 "--json", str(out_json)]) == 0
    table = capsys.readouterr().out
    assert "| statistic | synthetic-v1 | real collection |" in table
    assert "| GT per mesh, median |" in table and "| 16 |" in table.split("GT per mesh, median")[1].split("\n")[0] + "|"
    assert "| interior GT share (AGD rule) |" in table and "| 0.784 |" in table
    per_class = table.split("| class |")[1]
    hand = per_class.split("| Hand | ")[1].split("\n")[0]  # v1's hand stands for the real Hand
    assert hand.endswith("| 17 / 0.77 / 15179 |") and "| star | " in per_class
    stats = json.loads(out_json.read_text())
    assert len(stats["meshes"]["synthetic-v1"]) == 6 and stats["summaries"]["synthetic-v1"]["meshes"] == 6
    assert sum(c["meshes"] for c in stats["per_category"]["synthetic-v1"].values()) == 6
    assert stats["real_per_class"]["Armadillo"] == {"meshes": 20, "gt_per_mesh": 28, "interior_share": 0.87,
                                                    "median_faces": 46243}
    assert main(["datasets", "describe", "synthetic-v2[pose=upside]"]) == 2
    assert "pose='upside'" in capsys.readouterr().err


@pytest.mark.parametrize("args, option", [
    (["--tolerance", "nan"], "--tolerance"), (["--tolerance", "0"], "--tolerance"),
    (["--tolerance", "-1"], "--tolerance"),
    (["--t-grid", ","], "--t-grid"), (["--t-grid", "0,2"], "--t-grid"), (["--t-grid", "150"], "--t-grid"),
    (["--d-grid", "-0.1"], "--d-grid"), (["--limit", "0"], "--limit"), (["--seed", "abc"], "--seed"),
    (["--seed", "-1"], "--seed"), (["--n-shapes", "0"], "--n-shapes"), (["--jobs", "-2"], "--jobs"),
    (["--option", "msg.nosuch=1"], "msg.nosuch"), (["--option", "schellingformer.lr=fast"], "schellingformer.lr"),
    (["--option", "curvature"], "--option"),
])
def test_bad_option_values_are_one_line_naming_the_option(args, option, tmp_path, capsys):
    out = tmp_path / "never"
    with pytest.raises(SystemExit) as err:
        code = main(["run", "--methods", "random,msg,schellingformer", *TINY, *args, "--out", str(out)])
        raise SystemExit(code)
    captured = capsys.readouterr()
    message = (captured.err + str(err.value.code if not isinstance(err.value.code, int) else "")).strip()
    assert err.value.code not in (0, None) and option in message, message
    assert len(message.splitlines()) == 1 and "Traceback" not in message
    assert not out.exists()


def test_unknown_method_option_lists_its_parameters(tmp_path, capsys):
    assert main(["run", "--methods", "msg", *TINY, "--option", "msg.scale_factor=[1,2]",
                 "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "did you mean scale_factors" in err and "suppression" in err


def test_unwritable_out_and_bad_checkpoints_are_one_line(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    assert run_cli(["--methods", "random", *TINY, "--out", str(blocker / "run")], tmp_path) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"bench: error: {blocker / 'run'}: Not a directory" or "Not a directory" in err, err
    mesh = tmp_path / "m.obj"
    import trimesh

    trimesh.creation.icosphere(2).export(mesh)
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"\x80\x04not a checkpoint at all" * 20)
    for checkpoint, message in ((tmp_path / "none.pt", "no such file"), (garbage, "not a readable schellingformer")):
        assert main(["predict", str(mesh), "--method", "schellingformer", "--checkpoint", str(checkpoint)]) == 2
        text = capsys.readouterr().err.strip()
        assert text.startswith("bench: error: ") and message in text and str(checkpoint) in text, text
        assert len(text.splitlines()) == 1


@pytest.mark.slow
@pytest.mark.parametrize("extra", [["--normalize", "diameter"], ["--geodesic", "exact"]])
def test_predict_with_a_run_reproduces_its_points(extra, tmp_path, capsys):
    import numpy as np
    import trimesh

    from shapes.catalog import load_samples

    out = tmp_path / "run"
    assert run_cli(["--methods", "curvature", "--dataset", "synthetic-v1", "--n-shapes", "12", *extra,
                    "--out", str(out)], tmp_path) == 0
    unit = json.loads((out / "units" / "curvature__seed0.json").read_text())
    mesh_id, expected = next(iter(unit["predicted_points"].items()))
    sample = next(s for s in load_samples("synthetic-v1", n_shapes=12) if s.mesh_id == mesh_id)
    path = tmp_path / f"{mesh_id}.obj"
    trimesh.Trimesh(sample.mesh.vertices, sample.mesh.faces, process=False).export(path)
    capsys.readouterr()
    assert main(["predict", str(path), "--method", "curvature", "--run", str(out), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert [p["vertex"] for p in result["points"]] == expected and expected
    assert result["normalize"] == (extra[1] if extra[0] == "--normalize" else "sqrt_area")
    assert np.isfinite([p["saliency"] for p in result["points"]]).all()


def _copy(run, tmp_path, name):
    import shutil

    target = tmp_path / name
    shutil.copytree(run, target)
    return target


@pytest.mark.slow
def test_damaged_unit_files_are_named_and_recomputed(demo_run, tmp_path, capsys):
    from bench.store import DamagedFileWarning

    expected = (demo_run / "results.csv").read_text()
    for damage in ("truncate_csv", "edit_json", "legacy_truncated_csv"):
        run = _copy(demo_run, tmp_path, damage)
        unit_csv, unit_json = run / "units" / "curvature__seed0.csv", run / "units" / "curvature__seed0.json"
        if damage == "truncate_csv":
            unit_csv.write_text(unit_csv.read_text()[:-40])
        elif damage == "edit_json":
            unit_json.write_text(unit_json.read_text().replace('"seed": 0', '"seed": 7'))
        else:  # a folder written before checksums
            (run / "units" / "curvature__seed0.sha256").unlink()
            unit_csv.write_text(unit_csv.read_text()[:-40])
        with pytest.warns(DamagedFileWarning, match="curvature__seed0"):
            assert run_cli(["--methods", "random,curvature", *TINY, "--out", str(run)], tmp_path) == 0
        assert (run / "results.csv").read_text() == expected, damage


def test_damaged_run_record_and_results_are_one_line(demo_run, tmp_path, capsys):
    run = _copy(demo_run, tmp_path, "record")
    (run / "run.json").write_text((run / "run.json").read_text()[:200])
    assert run_cli(["--methods", "random,curvature", *TINY, "--out", str(run)], tmp_path) == 2
    err = capsys.readouterr().err.strip()
    assert f"{run / 'run.json'}: damaged" in err and "move it away" in err and len(err.splitlines()) == 1
    run = _copy(demo_run, tmp_path, "results")
    (run / "results.csv").write_text((run / "results.csv").read_text()[:-30])
    assert main(["report", str(run)]) == 2
    err = capsys.readouterr().err.strip()
    assert f"{run / 'results.csv'}: damaged" in err and "rebuilds results.csv" in err


def test_damaged_saliency_map_is_named_and_recomputed(demo_run, tmp_path):
    from bench.store import DamagedFileWarning, RunStore

    run = _copy(demo_run, tmp_path, "saliency")
    path = next((run / "saliency" / "curvature" / "seed0").glob("*.npy"))
    path.write_bytes(path.read_bytes()[:60])
    with pytest.warns(DamagedFileWarning, match=path.name):
        assert RunStore(run).load_saliency("curvature", 0, path.stem, 10) is None


@pytest.mark.slow
def test_jobs_do_not_change_results(demo_run, tmp_path):
    out = tmp_path / "serial"
    assert run_cli(["--methods", "random,curvature", *TINY, "--jobs", "1", "--out", str(out)], tmp_path) == 0
    assert (out / "results.csv").read_text() == (demo_run / "results.csv").read_text()  # demo: --jobs default (2)


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_kill_during_learned_training_resumes_to_the_same_table(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    args = ["--methods", "pointnet2", *TINY, "--profile", "tiny", "--option", "pointnet2.epochs=8",
            "--cache-dir", str(tmp_path / "cache")]
    reference = tmp_path / "reference"
    assert run_cli([*args[:-2], "--out", str(reference)], tmp_path) == 0
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "bench", "run", *args, "--out", str(out)]
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    last = out / "models" / "pointnet2" / "seed0" / "last.pt"
    deadline = time.time() + 120
    while not last.exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert last.exists() and not (out / "units" / "pointnet2__seed0.json").exists(), "kill missed the training"
    subprocess.run(cmd, cwd=REPO, env=env, check=True, capture_output=True)
    assert (out / "results.csv").read_text() == (reference / "results.csv").read_text()


def test_profile_reports_the_geodesic_backend_per_mesh(tmp_path, capsys):
    out = tmp_path / "profile"
    assert main(["profile", "--methods", "random", "--sizes", "2", "--meshes", "uv-capsule", "--repeats", "1",
                 "--out", str(out)]) == 0
    table = (out / "profile.md").read_text()
    rows = {line.split("|")[1].strip(): line for line in table.splitlines() if line.startswith("| ")}
    assert "| heat |" in rows["bumpy-sphere-320"] and "| steiner |" in rows["uv-capsule-32"]
    evaluation = json.loads((out / "profile.json").read_text())["evaluation"]
    assert {r["mesh"]: r["geodesic"] for r in evaluation} == {"bumpy-sphere-320": "heat", "uv-capsule-32": "steiner"}
    assert all(r["grid_noise_s"] > 0 and r["peak_rss_mib"] > 0 for r in evaluation)
    with pytest.raises(SystemExit):
        main(["profile", "--meshes", "teapot", "--out", str(out)])


def test_a_worker_killed_by_the_kernel_is_one_line(tmp_path, capsys, monkeypatch):
    from concurrent.futures.process import BrokenProcessPool

    import bench.runner

    def killed(*args, **kwargs):
        raise BrokenProcessPool("A process in the process pool was terminated abruptly")

    monkeypatch.setattr(bench.runner, "run", killed)
    assert run_cli(["--methods", "random", *TINY, "--out", str(tmp_path / "run")], tmp_path) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "a worker process died (killed, or out of memory" in err


@pytest.mark.parametrize("argv, says", [
    (["--methods", "msg[foo=1]"], "method variant 'msg[foo=1]': foo: msg has no option 'foo'"),
    (["--methods", "random", "--profile", "tin"], "argument --profile: invalid choice: 'tin'"),
])
def test_a_bad_variant_option_or_profile_is_one_line_before_any_work(argv, says, tmp_path, capsys):
    out = tmp_path / "never"
    with pytest.raises(SystemExit) as err:
        raise SystemExit(main(["run", *argv, *TINY, "--out", str(out)]))
    message = (capsys.readouterr().err + (err.value.code if isinstance(err.value.code, str) else "")).strip()
    assert err.value.code not in (0, None) and says in message, message
    assert len(message.splitlines()) == 1 and "Traceback" not in message
    assert not out.exists()


def test_the_torch_free_profile_names_are_the_trainers_profiles():
    from methods.learning.config import PROFILES
    from methods.registry import LEARNING_PROFILES

    assert set(LEARNING_PROFILES) == set(PROFILES)


def test_predict_reports_the_files_vertex_ids_of_a_repaired_mesh(tmp_path, capsys):
    """A triangle soup (every face with its own three vertices) is merged on load; the reported ids
    must still be the file's: each one's position in the file is the point's position."""
    import numpy as np
    import trimesh

    ball = trimesh.creation.icosphere(3)
    soup = np.asarray(ball.vertices)[np.asarray(ball.faces).reshape(-1)]  # (3F, 3), duplicates everywhere
    path = tmp_path / "soup.obj"
    path.write_text("".join(f"v {float(x)!r} {float(y)!r} {float(z)!r}\n" for x, y, z in soup)
                    + "".join(f"f {3 * i + 1} {3 * i + 2} {3 * i + 3}\n" for i in range(len(ball.faces))))
    with pytest.warns(Warning, match="repaired on load"):
        assert main(["predict", str(path), "--method", "curvature", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["n_vertices"] == len(soup) and result["n_vertices_after_repair"] == 642
    assert result["repairs"] and result["points"]
    for point in result["points"]:
        np.testing.assert_allclose(soup[point["vertex"]], point["xyz"], atol=1e-12)  # the file's id


def test_a_folder_without_ground_truth_is_named_in_one_line(tmp_path, capsys):
    import trimesh

    folder = tmp_path / "meshes"
    folder.mkdir()
    for i in range(3):
        trimesh.creation.icosphere(1).export(folder / f"m{i}.obj")
    assert main(["run", "--methods", "random", "--dataset", "folder", "--data-root", str(folder),
                 "--out", str(tmp_path / "run")]) != 0
    err = capsys.readouterr().err.strip()
    assert str(folder) in err and "none of the 3 meshes" in err and ".pid" in err
    assert len(err.splitlines()) == 1 and "Traceback" not in err


def test_version_names_the_installed_package(capsys):
    from importlib import metadata

    with pytest.raises(SystemExit) as err:
        main(["--version"])
    assert err.value.code == 0
    assert capsys.readouterr().out.strip() == f"bench (schelling-bench) {metadata.version('schelling-bench')}"


def test_ls_and_run_print_json_for_programs(tmp_path, capsys):
    assert main(["ls", "--format", "json"]) == 0
    listing = json.loads(capsys.readouterr().out)
    from methods.registry import method_names

    assert [m["name"] for m in listing["methods"] if m["in_all"]] == method_names()
    assert "synthetic-v2" in [d["name"] for d in listing["datasets"]]
    assert main(["run", "--methods", "random,curvature", *TINY, "--out", str(tmp_path / "run"),
                 "--format", "json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert [m["method"] for m in summary["methods"]] == ["random", "curvature"]
    rows = pd.read_csv(tmp_path / "run" / "results.csv")
    f1 = rows[(rows["method"] == "curvature") & (rows["metric"] == "f1")]["value"].mean()
    curvature = summary["methods"][1]["metrics"]["f1"]
    assert curvature["mean"] == pytest.approx(f1, abs=1e-12) and curvature["ci_low"] <= f1 <= curvature["ci_high"]
