"""Learning-rate schedule, budget and stopping rule of the trainer (see `methods.learning.config`).

- "multistep" (the paper's recipe and the quick profile): lr x lr_gamma at each milestone, a
  fraction of the budget (int(f * epochs) epochs, or int(f * max_steps) steps when the budget
  is in steps); with `early_stop`, training stops after `patience` validations without
  improvement once the last milestone is passed (a plateau at the final learning rate), so
  every method gets the same schedule and the early stop never takes a drop away.
- "plateau" (an option, measured against the quick profile's multistep): lr x lr_gamma when
  the validation metric has not improved by `plateau_delta` for `patience` validations, at most
  len(lr_milestones) times; the next plateau after the last drop stops training.
The validation metric is "higher is better": validation F1, or minus the validation loss
(then `plateau_delta` is relative to the best loss).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from methods.learning.config import LearnConfig

# The loss and gradient norm of the first optimizer steps are recorded per unit. The first
# step's are what a learned method reproduces across CPUs, to the float32 rounding of the
# forward and backward passes (measured up to 4.1e-6 relative for the loss and 9.3e-5 for the
# gradient norm between torch's default, AVX2 and AVX-512 kernels). From the second step on,
# that rounding has moved the weights, can flip a discrete choice (a sampled point), and the
# trained weights differ (docs/reproducibility.md).
FIRST_LOSS_STEPS = 3


@dataclass
class LoopState:
    """Everything the loop needs to resume exactly: saved in last.pt after every round."""

    step: int = 0
    lr_drops: int = 0
    best_metric: float = -math.inf
    best_step: int = 0
    reference: float = -math.inf  # metric of the last improvement that counted for the plateau
    bad_rounds: int = 0
    stop_reason: str | None = None  # "plateau" | "budget" | None (still training)
    first_losses: list[float] = field(default_factory=list)  # loss of each of the first FIRST_LOSS_STEPS steps
    first_grad_norms: list[float] = field(default_factory=list)  # their gradient norms, before clipping

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Schedule:
    total_steps: int
    eval_every: int
    milestones: tuple[int, ...]  # multistep only: step indices where the lr drops

    @classmethod
    def for_config(cls, cfg: LearnConfig, batches_per_epoch: int) -> Schedule:
        if cfg.max_steps is not None:
            total = int(cfg.max_steps)
            milestones = tuple(int(f * total) for f in cfg.lr_milestones)
        else:
            total = int(cfg.epochs) * batches_per_epoch
            milestones = tuple(int(f * cfg.epochs) * batches_per_epoch for f in cfg.lr_milestones)
        return cls(total_steps=max(total, 1), eval_every=int(cfg.eval_every or batches_per_epoch),
                   milestones=milestones)

    def lr(self, cfg: LearnConfig, state: LoopState, step: int) -> float:
        """Learning rate of the 0-based optimizer step `step`."""
        drops = state.lr_drops if cfg.lr_schedule == "plateau" else sum(step >= m for m in self.milestones)
        return cfg.lr * cfg.lr_gamma ** drops

    def observe(self, cfg: LearnConfig, state: LoopState, metric: float, *, relative: bool) -> bool:
        """Record one validation; returns True when `metric` is the best so far (keep the weights)."""
        best = metric > state.best_metric or state.best_step == 0
        if best:
            state.best_metric, state.best_step = float(metric), state.step
        if cfg.lr_schedule == "multistep":
            drops = sum(state.step - 1 >= m for m in self.milestones)  # drops before the round's last step
            if drops != state.lr_drops:  # a new learning-rate phase: its plateau is counted afresh
                state.lr_drops, state.bad_rounds, state.reference = drops, 0, -math.inf
        margin = cfg.plateau_delta * (abs(state.reference) if relative and math.isfinite(state.reference) else 1.0)
        if metric > state.reference + margin or not math.isfinite(state.reference):
            state.reference, state.bad_rounds = float(metric), 0
        else:
            state.bad_rounds += 1
        if state.bad_rounds >= cfg.patience:
            if cfg.lr_schedule == "plateau" and state.lr_drops < len(cfg.lr_milestones):
                state.lr_drops += 1
                state.bad_rounds = 0
            elif cfg.lr_schedule == "plateau" or (cfg.early_stop and state.lr_drops == len(self.milestones)):
                state.stop_reason = "plateau"
        if state.stop_reason is None and state.step >= self.total_steps:
            state.stop_reason = "budget"
        return best
