"""run.json as types (`bench.run_record`): a folder written by `bench run` (random and curvature on
the TINY dataset, kept in tests/fixtures/run_folder as that command wrote it) loads through the
one reader, `bench.api.load_run`, into the reports; so does the same folder as written before
the schema version was recorded; fields this code does not know survive a read and a rewrite."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from bench.api import load_run
from bench.run_record import SCHEMA_VERSION, RunRecord, UnitRecord
from bench.store import RunStore

FIXTURE = Path(__file__).parent / "fixtures" / "run_folder"


def _copy(tmp_path: Path, edit=None) -> Path:
    folder = tmp_path / "run"
    shutil.copytree(FIXTURE, folder)
    if edit is not None:
        record = json.loads((folder / "run.json").read_text())
        edit(record)
        (folder / "run.json").write_text(json.dumps(record))
    return folder


def test_the_kept_folder_reads_as_typed_records():
    run = load_run(FIXTURE)
    assert run.record.schema_version == SCHEMA_VERSION and run.record.status == "finished"
    assert run.methods == ["random", "curvature"]
    unit = run.unit("curvature")
    assert isinstance(unit, UnitRecord) and unit.method == "curvature" and unit.training is None
    assert run.extraction("curvature") == (unit.top_percent, unit.min_separation)
    assert [name for name, _ in run.record.ordered_units()] == run.record.unit_order


def test_the_kept_folder_round_trips_exactly():
    raw = json.loads((FIXTURE / "run.json").read_text())
    assert RunRecord.from_dict(raw).to_dict() == raw


def test_a_folder_from_before_the_schema_version_reads_the_same(tmp_path):
    from reports.tables import report_data, table1

    old = _copy(tmp_path, lambda record: record.pop("schema_version"))
    current, before = load_run(FIXTURE), load_run(old)
    assert before.record.schema_version == 0
    assert before.record.units == current.record.units and before.config == current.config
    assert table1(report_data(before)).rows == table1(report_data(current)).rows


def test_unknown_fields_survive_a_read_and_a_rewrite(tmp_path):
    def add_future(record):
        record["schema_version"] = SCHEMA_VERSION + 1
        record["future_section"] = {"kept": True}
        record["units"]["random__seed0"]["future_unit_field"] = [1, 2]

    folder = _copy(tmp_path, add_future)
    record = RunStore(folder).read_run()
    assert record.extra == {"future_section": {"kept": True}}
    assert record.units["random__seed0"].extra == {"future_unit_field": [1, 2]}
    RunStore(folder).append_history({"kind": "test"})  # a command of this code rewrites run.json
    rewritten = json.loads((folder / "run.json").read_text())
    assert rewritten["future_section"] == {"kept": True} and rewritten["schema_version"] == SCHEMA_VERSION + 1
    assert rewritten["units"]["random__seed0"]["future_unit_field"] == [1, 2]


def test_every_write_stamps_the_schema_version(tmp_path):
    store = RunStore(tmp_path)
    store.write_record({"status": "running", "config": {}})
    assert json.loads(store.record_path.read_text())["schema_version"] == SCHEMA_VERSION


def test_a_record_that_is_not_an_object_is_named(tmp_path):
    from bench.store import RunFolderError

    (tmp_path / "run.json").write_text("[1, 2]")
    with pytest.raises(RunFolderError, match=r"run\.json: not a run record"):
        RunStore(tmp_path).read_run()


def test_a_hand_edited_record_with_gaps_still_reads(tmp_path):
    def gaps(record):
        record["schema_version"] = None
        record["units"]["broken__seed0"] = None
        del record["units"]["random__seed0"]["seed"]

    record = RunStore(_copy(tmp_path, gaps)).read_run()
    assert record.schema_version == 0 and "broken__seed0" not in record.units
    assert record.units["random__seed0"].seed is None
