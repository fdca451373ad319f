"""Checkpoints and training logs of the trainer, written so that a kill loses at most one round.

- `workdir/last.pt` after every validation round: model, optimizer, loop state (step, lr drops,
  best metric, plateau counter), config, digest of the training data;
- `workdir/best.pt`: the weights with the best validation metric (model, step, metric, config);
- `workdir/train_log.csv`: one row per validation round, columns `LOG_FIELDS`;
- `workdir/step_log.csv`: one row per optimizer step, columns `STEP_LOG_FIELDS` (the global
  gradient norm before clipping and whether the clip shortened it).
"""
from __future__ import annotations

import csv
import hashlib
import os
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
import torch

from methods.learning.config import LEGACY_FIELDS, RUNTIME_FIELDS, LearnConfig

LOG_FIELDS = ("step", "epoch", "train_loss", "val_loss", "val_f1", "lr", "seconds", "val_seconds",
              "grad_norm_median", "grad_norm_max", "clipped_steps")
STEP_LOG_FIELDS = ("step", "grad_norm", "clipped")


def incompatible_fields(saved: dict, cfg: LearnConfig) -> list[str]:
    """Config fields (runtime ones aside) in which a checkpoint's config differs from `cfg`."""
    now = cfg.to_dict()
    saved = {**LEGACY_FIELDS, **saved}
    return sorted(k for k in now if k not in RUNTIME_FIELDS and saved.get(k) != now[k])


def data_digest(samples: Iterable) -> str:
    """SHA-256 over the geometry and GT points of the samples (or sample records), in order."""
    h = hashlib.sha256()
    for s in samples:
        h.update(s.content_hash.encode())
        h.update(np.asarray(s.gt_points, np.int64).tobytes())
    return h.hexdigest()


def atomic_save(obj, path: Path) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def append_log(path: Path, row: dict) -> None:
    new = not path.exists()
    with path.open("a", newline="") as fh:
        writer = csv.writer(fh)
        if new:
            writer.writerow(LOG_FIELDS)
        writer.writerow([row["step"], *(_fmt(row[k]) for k in LOG_FIELDS[1:])])


def append_step_log(path: Path, first_step: int, norms: np.ndarray, clip: float | None) -> None:
    """One row per step of a round: its 1-based step, pre-clip gradient norm and 0/1 clipped."""
    new = not path.exists()
    with path.open("a", newline="") as fh:
        writer = csv.writer(fh)
        if new:
            writer.writerow(STEP_LOG_FIELDS)
        for i, norm in enumerate(norms):
            writer.writerow([first_step + i + 1, f"{float(norm):.6g}", int(bool(clip and float(norm) > clip))])


def _fmt(value) -> str:
    return "" if value is None or (isinstance(value, float) and np.isnan(value)) else f"{value:.6g}"


def truncate_log(path: Path, last_step: int, fields: Sequence[str] = LOG_FIELDS) -> None:
    """Drop rows after the last checkpointed step (a kill between log and checkpoint); a log
    written before columns were added gets them, empty."""
    if not path.exists():
        return
    with path.open() as fh:
        rows = list(csv.reader(fh))
    if not rows or rows[0][:1] != ["step"]:  # a log of an older format: start it afresh
        path.unlink()
        return
    header = rows[0]
    fields = tuple(fields)
    kept = [r for r in rows[1:] if r and int(r[0]) <= last_step]
    if tuple(header) != fields and fields[:len(header)] == tuple(header):  # columns added since
        header, kept = list(fields), [r + [""] * (len(fields) - len(r)) for r in kept]
    kept = [header] + kept
    if kept != rows:
        with path.open("w", newline="") as fh:
            csv.writer(fh).writerows(kept)
