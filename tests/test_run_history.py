"""A reused run folder keeps the history of every command that wrote to it, and the provenance
a report shows describes the rows it shows (seeds per method, every command)."""
from __future__ import annotations

import json

import pandas as pd
import pytest

from bench.cli import main
from bench.store import APPEND_ONLY, RunStore
from tests.runs import TINY


@pytest.fixture(scope="module")
def reused(tmp_path_factory):
    """run seed 0, run two methods with seed 1, then two evaluate calls, into one folder."""
    tmp = tmp_path_factory.mktemp("history")
    out, cache = tmp / "run", str(tmp / "cache")
    common = [*TINY[:-2], "--out", str(out), "--cache-dir", cache]
    assert main(["run", "--methods", "random,curvature,centroid", "--seed", "0", *common]) == 0
    assert main(["run", "--methods", "random,curvature", "--seed", "1", *common]) == 0
    exported = tmp / "exported"
    assert main(["export", str(out), "--method", "curvature", "--to", str(exported)]) == 0
    for name in ("mine", "theirs"):
        assert main(["evaluate", "--predictions", str(exported), "--name", name, "--out", str(out),
                     "--cache-dir", cache]) == 0
    assert main(["report", str(out), "--cache-dir", cache]) == 0
    return out


def test_every_command_that_wrote_the_folder_is_in_run_json(reused):
    info = json.loads((reused / "run.json").read_text())
    kinds = [entry["kind"] for entry in info["history"]]
    assert kinds == ["run", "run", "evaluate", "evaluate"]
    first, second = info["history"][:2]
    assert first["seeds"] == [0] and second["seeds"] == [1]
    assert second["units_computed"] == ["random__seed1", "curvature__seed1"]
    assert [e["name"] for e in info["history"][2:]] == ["mine", "theirs"]
    assert all(e["git_commit"] is None or len(e["git_commit"]) == 40 for e in info["history"])


def test_report_lists_every_command_and_the_seeds_of_its_rows(reused):
    report = (reused / "report" / "report.md").read_text()
    history = report.split("### History", 1)[1].split("\n\n", 2)[2]
    rows = [line for line in history.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert len(rows) == 4 and "| evaluate |" in rows[3]
    results = pd.read_csv(reused / "results.csv")
    assert sorted(results[results["method"] == "random"]["seed"].unique()) == [0, 1]
    seeds_row = next(line for line in report.splitlines() if line.startswith("| method seeds"))
    assert "random 0, 1" in seeds_row and "centroid 0" in seeds_row and "mine 0" in seeds_row


def test_page_payload_names_every_command(reused):
    from reports.html_page import provenance_payload
    from reports.tables import report_data

    fields = dict(provenance_payload(report_data(reused))["fields"])
    commands = [k for k in fields if k.startswith("command ")]
    assert len(commands) == 4 and "evaluate" in commands[-1]
    assert "random 0, 1" in fields["method seeds (of the rows shown)"]


def test_a_later_command_keeps_the_sections_an_earlier_one_appended(tmp_path):
    store = RunStore(tmp_path)
    store.write_record({"status": "finished", "config": {}})
    store.update_record(lambda r: r.update({"rescores": [{"units": ["a"]}], "robustness": {"seed": 3}}))
    store.append_history({"kind": "rescore"})
    store.write_record({"status": "running", "config": {"seeds": [1]}})  # what bench run writes
    record = json.loads(store.record_path.read_text())
    assert set(APPEND_ONLY) <= set(record)
    assert record["rescores"] == [{"units": ["a"]}] and record["robustness"] == {"seed": 3}
    assert record["history"] == [{"kind": "rescore"}] and record["status"] == "running"


def test_a_folder_from_before_the_history_shows_its_one_known_command():
    from bench.run_record import RunRecord
    from reports.run_history import history

    info = {"provenance": {"command": "bench run --methods random", "started_utc": "2026-01-01T00:00:00+00:00",
                           "git": {"commit": "a" * 40, "dirty": True}}, "unit_order": ["random__seed0"]}
    (only,) = history(RunRecord.from_dict(info))
    assert only.recorded is False and only.commit == "aaaaaaaaaa+dirty" and only.wrote == "random__seed0"
