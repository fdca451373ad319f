"""Training curves as TensorBoard scalars, beside the suite's own ``train_log.csv``, so that a
researcher sees them next to their own runs (``tensorboard --logdir RUN_DIR/models``).

Optional (``LearnConfig.tensorboard``): it needs the ``tensorboard`` package, which torch's
``SummaryWriter`` writes through. On a resume the writer purges the events after the step the
run resumes from, as ``train_log.csv`` is truncated there, so a curve never doubles back.
"""
from __future__ import annotations

from pathlib import Path

SCALARS = ("train_loss", "val_loss", "val_f1", "lr")


class TensorBoardLog:
    """Writes one validation round's `SCALARS` at its step under `folder`."""

    def __init__(self, folder: Path, *, name: str, resume_step: int) -> None:
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:  # torch's writer imports tensorboard
            raise ValueError(f"{name}: tensorboard=true needs the tensorboard package "
                             "(pip install tensorboard)") from None
        # events at steps after resume_step were written by a killed run past its last checkpoint
        self._writer = SummaryWriter(log_dir=str(folder), purge_step=resume_step + 1 if resume_step else None)
        self._name = name

    def round(self, row: dict) -> None:
        """row: a train_log.csv row (``step`` and the `SCALARS`; NaN values are skipped)."""
        for key in SCALARS:
            value = float(row[key])
            if value == value:
                self._writer.add_scalar(f"{self._name}/{key}", value, global_step=int(row["step"]))
        self._writer.flush()

    def close(self) -> None:
        self._writer.close()
