"""The results store of a run folder.

Layout of RUN_DIR:
- ``run.json``: config, provenance, and one entry per finished unit (chosen t and d, times);
  its ``history`` lists every command that wrote to the folder (``RunStore.append_history``),
  and its append-only sections (``APPEND_ONLY``) survive a later command's rewrite;
- ``results.csv``: long format, one row per mesh per metric (columns `RESULT_COLUMNS`);
- ``units/<unit>.csv`` and ``units/<unit>.json``: the rows and record of each finished unit
  (method x seed), written atomically when the unit ends: they are the source of truth,
  and results.csv and run.json are rebuilt from them, so a killed run loses no finished
  unit and a rerun skips them; ``units/<unit>.sha256`` (written last) holds both files'
  SHA-256: a unit whose files do not match it (or, in folders written before checksums, do
  not parse) is reported by name and recomputed;
- ``saliency/<method>/seed<k>/<mesh_id>.npy``: each predicted saliency map (float32),
  reused on resume and by the reports;
- ``models/<method>/seed<k>/``: checkpoints and training logs of learned methods.
- ``display/<mesh_id>.f<faces>.npz``: the report's display meshes (`reports.display`), a cache
  of simplified test meshes keyed by each mesh's content hash; removing it costs only time.
- ``summary.json``: per method mean, CI, n, seeds and chosen (t, d), and the paired differences,
  rebuilt from results.csv by each `bench run`, `bench evaluate` and `bench rescore` (`reports.run_summary`).
"""
from __future__ import annotations

import csv
import glob
import hashlib
import io
import json
import os
import tempfile
import warnings
from pathlib import Path

import numpy as np

from bench.run_record import SCHEMA_VERSION, RunRecord

RESULT_COLUMNS = ("method", "dataset", "split", "mesh_id", "category", "seed", "perturbation",
                  "top_percent", "min_separation", "metric", "value")


def _file_mode() -> int:
    """The mode a plain `open()` would give a new file under the current umask (mkstemp's own is
    0600, which would hide a shared run folder's files from collaborators)."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write `data` to `path` through a temporary file and a rename, so a reader never sees half a
    file; the file gets the umask's mode, like any other file the user writes."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, _file_mode())
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def atomic_write_json(path: Path, data) -> None:
    atomic_write_text(path, json.dumps(data, indent=2, sort_keys=False, default=str) + "\n")


class RunFolderError(ValueError):
    """A file of a run folder that cannot be used, named with the reason and the fix."""


class DamagedFileWarning(UserWarning):
    """A damaged file in a run folder was found and will be recomputed."""


def read_json(path: Path, *, fix: str = "") -> dict:
    """A JSON file of a run folder; RunFolderError naming it when it is damaged."""
    try:
        return json.loads(Path(path).read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RunFolderError(f"{path}: damaged, not valid JSON ({exc})" + (f"; {fix}" if fix else "")) from None


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _csv_is_whole(path: Path) -> bool:
    """Header and every row have the result columns (a truncated file ends mid-row)."""
    text = path.read_text()
    if not text.endswith("\n"):
        return False
    rows = list(csv.reader(io.StringIO(text)))
    return bool(rows) and tuple(rows[0]) == RESULT_COLUMNS and all(len(r) == len(RESULT_COLUMNS) for r in rows)


def rows_to_csv(rows: list[dict]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=RESULT_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    return buffer.getvalue()


# run.json sections that one command adds and a later command must not drop
APPEND_ONLY = ("history", "rescores", "robustness")
RERUN_FIX = "rerun the bench run command that made this folder"


def load_results(path: str | Path):
    """The long results table (a pandas DataFrame, `RESULT_COLUMNS`); RunFolderError naming the
    file when it is missing columns or damaged."""
    import pandas as pd

    fix = "rerun the same bench run command: it rebuilds results.csv from units/"
    if not Path(path).exists():
        raise RunFolderError(f"{path}: missing; {fix}")
    try:
        table = pd.read_csv(path, dtype={"mesh_id": str, "category": str})
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise RunFolderError(f"{path}: damaged ({str(exc).strip().splitlines()[0]}); {fix}") from None
    missing = [c for c in RESULT_COLUMNS if c not in table.columns]
    if missing or pd.to_numeric(table["value"], errors="coerce").isna().any():
        what = "missing columns " + ", ".join(missing) if missing else "non-numeric values"
        raise RunFolderError(f"{path}: damaged ({what}); {fix}")
    return table



def _stamped(record: dict) -> dict:
    """`record` with ``schema_version`` first: this code's `SCHEMA_VERSION`, or a newer record's own."""
    version = max(int(record.get("schema_version", 0)), SCHEMA_VERSION)
    return {"schema_version": version, **{k: v for k, v in record.items() if k != "schema_version"}}


class RunStore:
    """The one owner of a run folder's paths and of its record, run.json (module docstring)."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)

    @property
    def record_path(self) -> Path:
        return self.root / "run.json"

    def has_record(self) -> bool:
        return self.record_path.exists()

    def read_record(self, *, fix: str = RERUN_FIX) -> dict:
        """run.json as its dict, for a command that rewrites it; RunFolderError naming it when it is
        missing or damaged. Readers use `read_run`."""
        if not self.record_path.exists():
            raise RunFolderError(f"{self.record_path}: missing; {fix}")
        record = read_json(self.record_path, fix=fix)
        if not isinstance(record, dict):
            raise RunFolderError(f"{self.record_path}: not a run record (a JSON object); {fix}")
        return record

    def read_run(self, *, fix: str = RERUN_FIX) -> RunRecord:
        """run.json as a typed `bench.run_record.RunRecord` (any schema version, unknown fields kept)."""
        return RunRecord.from_dict(self.read_record(fix=fix))

    def write_record(self, record: dict) -> None:
        """Replace run.json by `record`, keeping the folder's append-only sections (``APPEND_ONLY``)
        that `record` does not carry, so no later command erases what an earlier one recorded."""
        previous = {}
        if self.record_path.exists():
            try:
                previous = json.loads(self.record_path.read_text())
            except (json.JSONDecodeError, UnicodeDecodeError):
                previous = {}
        kept = {k: previous[k] for k in APPEND_ONLY if k in previous and k not in record}
        atomic_write_json(self.record_path, _stamped({**record, **kept}))

    def update_record(self, change) -> dict:
        """Apply `change` (a function that edits the record dict in place) to run.json; returns it."""
        record = self.read_record()
        change(record)
        record = _stamped(record)
        atomic_write_json(self.record_path, record)
        return record

    def append_history(self, entry: dict) -> None:
        """Add one command's entry (``bench.provenance.command_entry``) to run.json's history (each
        command appends once its record is written)."""
        self.update_record(lambda record: record.setdefault("history", []).append(entry))

    @staticmethod
    def unit_name(method: str, seed: int) -> str:
        return f"{method}__seed{seed}"

    def unit_csv(self, unit: str) -> Path:
        return self.root / "units" / f"{unit}.csv"

    def unit_json(self, unit: str) -> Path:
        return self.root / "units" / f"{unit}.json"

    def unit_checksum(self, unit: str) -> Path:
        return self.root / "units" / f"{unit}.sha256"

    def _unit_is_intact(self, unit: str) -> bool:
        rows, record, sums = self.unit_csv(unit), self.unit_json(unit), self.unit_checksum(unit)
        if sums.exists():
            try:
                expected = json.loads(sums.read_text())
                return expected == {"csv": _sha256(rows), "json": _sha256(record)}
            except (json.JSONDecodeError, UnicodeDecodeError):
                return False
        try:  # a folder written before checksums: the files must at least parse whole
            json.loads(record.read_text())
            return _csv_is_whole(rows)
        except (json.JSONDecodeError, UnicodeDecodeError):
            return False

    def is_done(self, unit: str) -> bool:
        """Both files of the unit exist and are intact; a damaged unit is named, removed and
        so recomputed by the run."""
        if not (self.unit_csv(unit).exists() and self.unit_json(unit).exists()):
            return False
        if self._unit_is_intact(unit):
            return True
        warnings.warn(f"{self.root / 'units' / unit}.{{csv,json}}: damaged (checksum or format mismatch); "
                      f"the unit is recomputed", DamagedFileWarning, stacklevel=2)
        for path in (self.unit_checksum(unit), self.unit_json(unit), self.unit_csv(unit)):
            path.unlink(missing_ok=True)
        return False

    def finish_unit(self, unit: str, rows: list[dict], record: dict) -> None:
        """Write a unit's rows, record, then their checksums (which mark completion)."""
        atomic_write_text(self.unit_csv(unit), rows_to_csv(rows))
        atomic_write_json(self.unit_json(unit), record)
        atomic_write_json(self.unit_checksum(unit), {"csv": _sha256(self.unit_csv(unit)),
                                                     "json": _sha256(self.unit_json(unit))})

    def discard_unit(self, method: str, seed: int) -> None:
        """Remove a unit's rows, record and checksum, those of its perturbed copies
        (``<unit>~<kind>@<level>``, `bench robustness`), its stored maps and its model folder, so
        that the next run computes it afresh (a plugin whose code changed: `methods.plugins`)."""
        import shutil

        unit = self.unit_name(method, seed)
        for path in (self.unit_csv(unit), self.unit_json(unit), self.unit_checksum(unit),
                     *(self.root / "units").glob(f"{glob.escape(unit)}~*")):
            path.unlink(missing_ok=True)
        for folder in (self.root / "saliency" / method / f"seed{seed}", self.model_dir(method, seed)):
            shutil.rmtree(folder, ignore_errors=True)

    def unit_records(self) -> dict[str, dict]:
        out = {}
        for path in sorted((self.root / "units").glob("*.json")):
            if self.is_done(path.stem):
                out[path.stem] = json.loads(path.read_text())
        return out

    def perturbed_units(self, unit: str) -> list[str]:
        """Names of the finished robustness units of a unit ("<unit>~<kind>@<level>"), sorted."""
        return sorted(p.stem for p in (self.root / "units").glob(f"{glob.escape(unit)}~*.json") if self.is_done(p.stem))

    def rebuild_results(self, unit_order: list[str]) -> Path:
        """Concatenate finished units' rows into results.csv, in the run's unit order, each
        clean unit followed by its robustness units."""
        parts = []
        clean = [u for u in unit_order if "~" not in u and self.is_done(u)]
        for i, unit in enumerate(name for u in clean for name in [u, *self.perturbed_units(u)]):
            lines = self.unit_csv(unit).read_text().splitlines(keepends=True)
            parts.extend(lines if i == 0 else lines[1:])
        target = self.results_path
        atomic_write_text(target, "".join(parts) if parts else ",".join(RESULT_COLUMNS) + "\n")
        return target

    @property
    def results_path(self) -> Path:
        return self.root / "results.csv"

    @property
    def summary_path(self) -> Path:
        return self.root / "summary.json"

    def saliency_path(self, method: str, seed: int, mesh_id: str) -> Path:
        return self.root / "saliency" / method / f"seed{seed}" / f"{mesh_id}.npy"

    def load_saliency(self, method: str, seed: int, mesh_id: str, n_vertices: int | None, *,
                      normalised: bool = False, warn: bool = True) -> np.ndarray | None:
        """(V,) float64 the stored map of a unit on a mesh, min-max normalised as the extraction
        does (`metrics.extraction.normalise_saliency`) when `normalised`; None when it is absent
        or damaged (unreadable, not `n_vertices` long (None: any length), not finite), a damaged
        one named in a DamagedFileWarning unless `warn` is off (a figure that just leaves it out)."""
        from metrics.extraction import normalise_saliency

        path = self.saliency_path(method, seed, mesh_id)
        if not path.exists():
            return None
        try:
            values = np.load(path)
            intact = values.ndim == 1 and n_vertices in (None, len(values)) and bool(np.isfinite(values).all())
        except (ValueError, OSError, EOFError):
            intact = False
        if not intact:
            if warn:
                warnings.warn(f"{path}: damaged saliency map (unreadable, wrong length or not finite); recomputed",
                              DamagedFileWarning, stacklevel=2)
            return None
        values = values.astype(np.float64)
        return normalise_saliency(values) if normalised else values

    def save_saliency(self, method: str, seed: int, mesh_id: str, saliency: np.ndarray) -> None:
        buffer = io.BytesIO()
        np.save(buffer, np.asarray(saliency, dtype=np.float32))
        atomic_write_bytes(self.saliency_path(method, seed, mesh_id), buffer.getvalue())

    @property
    def display_dir(self) -> Path:
        """The report's cache of display meshes (`reports.display`)."""
        return self.root / "display"

    def model_dir(self, method: str, seed: int) -> Path:
        """The work folder of a learned unit (its files: `methods.learning.workdir`)."""
        return self.root / "models" / method / f"seed{seed}"

    def checkpoint(self, method: str, seed: int) -> Path:
        """The best checkpoint of a learned unit (it may not exist)."""
        from methods.learning.workdir import BEST_CHECKPOINT

        return self.model_dir(method, seed) / BEST_CHECKPOINT

    def has_models(self, method: str) -> bool:
        """Whether the folder holds work folders of learned units of `method`."""
        return (self.root / "models" / method).is_dir()

    def has_maps(self, method: str) -> bool:
        """Whether the folder holds stored saliency maps of `method`."""
        return (self.root / "saliency" / method).is_dir()

    def read_unit(self, unit: str) -> dict | None:
        """A unit's record as stored, or None when it is missing or unreadable (for the reports,
        which show what is there; the run itself checks units with `is_done`)."""
        try:
            return json.loads(self.unit_json(unit).read_text())
        except (OSError, ValueError):
            return None
