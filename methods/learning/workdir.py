"""The layout of a learned unit's work folder (``RUN_DIR/models/<method>/seed<k>/``, handed out by
the run folder's store): the file names the trainer writes, in one place. No torch here, so the
harness can name a checkpoint without importing it."""
from __future__ import annotations

LAST_CHECKPOINT = "last.pt"  # after every validation round: model, optimizer, loop state
BEST_CHECKPOINT = "best.pt"  # the weights with the best validation metric
TRAIN_LOG = "train_log.csv"  # one row per validation round
STEP_LOG = "step_log.csv"  # one row per optimizer step: loss-free gradient record (pre-clip norm, clipped)
TENSORBOARD = "tensorboard"  # optional TensorBoard events (LearnConfig.tensorboard)
TRAINER_FILES = (LAST_CHECKPOINT, BEST_CHECKPOINT, TRAIN_LOG, STEP_LOG)  # what a fresh start removes
