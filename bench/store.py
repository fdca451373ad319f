"""The results store of a run folder.

Layout of RUN_DIR:
- ``run.json``: config, provenance, and one entry per finished unit (chosen t and d, times);
- ``results.csv``: long format, one row per mesh per metric (columns `RESULT_COLUMNS`);
- ``units/<unit>.csv`` and ``units/<unit>.json``: the rows and record of each finished unit
  (method x seed), written atomically when the unit ends: they are the source of truth,
  and results.csv and run.json are rebuilt from them, so a killed run loses no finished
  unit and a rerun skips them;
- ``saliency/<method>/seed<k>/<mesh_id>.npy``: each predicted saliency map (float32),
  reused on resume and by the reports;
- ``models/<method>/seed<k>/``: checkpoints and training logs of learned methods.
"""
from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from pathlib import Path

import numpy as np

RESULT_COLUMNS = ("method", "dataset", "split", "mesh_id", "category", "seed", "perturbation",
                  "top_percent", "min_separation", "metric", "value")


def atomic_write_bytes(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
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


def rows_to_csv(rows: list[dict]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=RESULT_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    return buffer.getvalue()


class RunStore:
    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)

    @staticmethod
    def unit_name(method: str, seed: int) -> str:
        return f"{method}__seed{seed}"

    def unit_csv(self, unit: str) -> Path:
        return self.root / "units" / f"{unit}.csv"

    def unit_json(self, unit: str) -> Path:
        return self.root / "units" / f"{unit}.json"

    def is_done(self, unit: str) -> bool:
        return self.unit_csv(unit).exists() and self.unit_json(unit).exists()

    def finish_unit(self, unit: str, rows: list[dict], record: dict) -> None:
        """Write a unit's rows and record (rows first: the record marks completion)."""
        atomic_write_text(self.unit_csv(unit), rows_to_csv(rows))
        atomic_write_json(self.unit_json(unit), record)

    def unit_records(self) -> dict[str, dict]:
        out = {}
        for path in sorted((self.root / "units").glob("*.json")):
            if self.unit_csv(path.stem).exists():
                out[path.stem] = json.loads(path.read_text())
        return out

    def rebuild_results(self, unit_order: list[str]) -> Path:
        """Concatenate finished units' rows into results.csv, in the run's unit order."""
        parts = []
        for i, unit in enumerate(u for u in unit_order if self.is_done(u)):
            lines = self.unit_csv(unit).read_text().splitlines(keepends=True)
            parts.extend(lines if i == 0 else lines[1:])
        target = self.root / "results.csv"
        atomic_write_text(target, "".join(parts) if parts else ",".join(RESULT_COLUMNS) + "\n")
        return target

    def saliency_path(self, method: str, seed: int, mesh_id: str) -> Path:
        return self.root / "saliency" / method / f"seed{seed}" / f"{mesh_id}.npy"

    def load_saliency(self, method: str, seed: int, mesh_id: str, n_vertices: int) -> np.ndarray | None:
        path = self.saliency_path(method, seed, mesh_id)
        try:
            values = np.load(path)
        except (FileNotFoundError, ValueError, OSError):
            return None
        return values.astype(np.float64) if values.shape == (n_vertices,) and np.isfinite(values).all() else None

    def save_saliency(self, method: str, seed: int, mesh_id: str, saliency: np.ndarray) -> None:
        buffer = io.BytesIO()
        np.save(buffer, np.asarray(saliency, dtype=np.float32))
        atomic_write_bytes(self.saliency_path(method, seed, mesh_id), buffer.getvalue())

    def model_dir(self, method: str, seed: int) -> Path:
        return self.root / "models" / method / f"seed{seed}"
