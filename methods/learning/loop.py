"""The training loop shared by every learned method.

Rounds of `eval_every` optimizer steps; after each round the model is validated, the loop
state and weights are checkpointed (`methods.learning.checkpoints`) and the schedule decides
the next learning rate or the stop (`methods.learning.schedule`).

- Validation metric: `val_score(maps)` when the caller gives one (the harness passes the
  validation F1 at the best extraction cell of the shared (t, d) grid, so the checkpoint is
  chosen on the metric the benchmark reports); otherwise minus the validation loss (the
  training loss without a validation set). The weights of the best round are kept.
- Determinism: the order of epoch e is a permutation seeded by (seed, e); step s draws its
  augmentation from (seed, s, 1) and reseeds torch (dropout) from (seed, s), so a resumed
  run repeats an uninterrupted one exactly.
- On an accelerator, every training mesh's plan, tokens and target are moved to it once;
  batches are then collated and augmented there, so a step does no host work beyond
  drawing its random rotation and scale.
- Before every validation, a copy of the weights gets "precise BN" statistics
  (`bn_recalibrate`): one forward pass over a fixed seeded subset of the unaugmented training
  meshes (`bn_recalibrate_meshes`) replaces the lagging EMA statistics. That copy is what is
  scored, kept as the best checkpoint and deployed, so the model that predicts is the model
  that was selected; training goes on with the EMA statistics.
- Compiled steps (`methods.learning.compiled`, opt in by `SCHELLING_COMPILE`): the training
  forward and backward of the networks it names run through torch.compile; everything else
  (the optimizer step, validation, the precise-BN pass) stays eager on the same weights. The
  fit's summary then says so (`compiled_step`).
- Data parallel (`methods.learning.distributed`, under torchrun): every rank trains on its
  share of each global batch and predicts (and, for a decomposable score, scores) its share
  of the validation meshes; rank 0 alone writes checkpoints and the log; every rank reads
  them to resume.
"""
from __future__ import annotations

import copy
import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from methods.learning import compiled, distributed
from methods.learning.capacity import capacity_record
from methods.learning.checkpoints import (
    STEP_LOG_FIELDS,
    append_log,
    append_step_log,
    atomic_save,
    data_digest,
    incompatible_fields,
    truncate_log,
)
from methods.learning.config import LearnConfig, pick_device, show_progress, torch_threads
from methods.learning.data import draw_augmentations, in_region_share, make_batch, prepare_samples, to_device
from methods.learning.network import build_model, compute_loss, saliency_from_output
from methods.learning.schedule import FIRST_LOSS_STEPS, LoopState, Schedule
from methods.learning.tensorboard_log import TensorBoardLog
from methods.learning.workdir import BEST_CHECKPOINT, LAST_CHECKPOINT, STEP_LOG, TENSORBOARD, TRAIN_LOG, TRAINER_FILES
from shapes.sample_record import take, unloaded

# (V_i,) saliency per validation mesh, in order -> higher is better; optionally decomposable
# (see `_validation_f1`)
ValidationScore = Callable[[list[np.ndarray]], float]


def split_validation(train: Sequence, seed: int, fraction: float) -> tuple[Sequence, Sequence]:
    """A seeded `fraction` of `train` as validation (when fit() is given no validation set); the
    parts of a `LazySamples` stay unloaded, those of any other sequence are lists."""
    everything = range(len(train))
    if fraction <= 0 or len(train) < 2:
        return take(train, everything), take(train, [])
    n_val = min(len(train) - 1, max(1, int(round(fraction * len(train)))))
    order = np.random.default_rng([seed, 7919]).permutation(len(train))
    val_idx = set(order[:n_val].tolist())
    return take(train, [i for i in everything if i not in val_idx]), take(train, sorted(val_idx))


@torch.no_grad()
def mean_loss(cfg: LearnConfig, model: torch.nn.Module, items: Sequence[dict], device) -> float:
    """Mean per-mesh loss over prepared items, in eval mode, unaugmented; under data-parallel
    training each rank scores its share and the sums are reduced over the ranks."""
    model.eval()
    mine = _my_share(items)
    total, count = 0.0, 0
    for start in range(0, len(mine), cfg.batch_size):
        chunk = mine[start:start + cfg.batch_size]
        batch = make_batch(cfg, chunk, device)
        total += float(compute_loss(cfg, model(batch), batch)) * len(chunk)
        count += len(chunk)
    loss_sum, mesh_count = distributed.all_reduce_sum([total, count])
    return loss_sum / max(mesh_count, 1)


def _my_share(items: Sequence) -> list:
    """This rank's contiguous share of `items` (all of them in a world of one; none when idle)."""
    share, idle = distributed.shard(items, distributed.current())
    return [] if idle else share


def _read_checkpoint(path: Path, device) -> dict | None:
    """A stored checkpoint, or None (with a warning naming it) when it is damaged."""
    try:
        return torch.load(path, map_location=device, weights_only=True)
    except Exception as exc:  # a truncated or overwritten file fails in many ways inside torch.load
        import warnings

        warnings.warn(f"{path}: damaged checkpoint ({type(exc).__name__}); training restarts from step 0",
                      stacklevel=3)
        return None


def train_model(cfg: LearnConfig, train: Sequence, validation: Sequence = (), workdir: Path | None = None,
                name: str = "", val_score: ValidationScore | None = None) -> tuple[torch.nn.Module, dict]:
    """Fit a model; returns (model with the best weights, summary dict)."""
    with torch_threads(cfg.num_threads):
        return _train_model(cfg, train, validation, workdir, name, val_score)


def _train_model(cfg: LearnConfig, train: Sequence, validation: Sequence, workdir: Path | None, name: str,
                 val_score: ValidationScore | None) -> tuple[torch.nn.Module, dict]:
    """The fit in named steps: set up (or resume), rounds of steps each followed by validation
    and the keep-and-schedule decision, then the best weights."""
    device = pick_device(cfg.device)
    train_set, val_set = _fit_sets(cfg, train, validation)
    digest = data_digest(itertools.chain(unloaded(train_set), unloaded(val_set)))
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed % (2 ** 32))
    net = build_model(cfg).to(device)
    optimizer = make_optimizer(cfg, net)
    workdir = Path(workdir) if workdir is not None else None
    resumed = _resume(cfg, workdir, net, optimizer, digest, device) if workdir is not None else _Resumed()
    state = resumed.state
    summary: dict = {"resumed_from_step": state.step, "n_train": len(train_set), "n_val": len(val_set)}
    n_batches = (len(train_set) + cfg.batch_size - 1) // cfg.batch_size
    schedule = Schedule.for_config(cfg, n_batches)
    _reconcile_budget(state, schedule)
    if state.stop_reason is not None and resumed.best_state is not None and resumed.finished:
        net.load_state_dict(resumed.best_state)
        return net, {**summary, **_budget(state, schedule), "capacity": capacity_record(cfg, net, [], device)}
    fit = _set_up_fit(cfg, net, optimizer, state, resumed.best_state, train_set, val_set, workdir, name, val_score,
                      digest, schedule, n_batches, device, summary)
    while state.stop_reason is None:
        summary.setdefault("rounds", []).append(_one_round(fit))
    fit.bar.close()
    if fit.curves is not None:
        fit.curves.close()
    assert fit.best_state is not None  # every round keeps weights when none are kept yet
    net.load_state_dict(fit.best_state)
    distributed.barrier()  # best.pt is complete before any rank goes on to use it
    summary.update(_budget(state, schedule))
    summary["gradients"] = gradient_record(summary.get("rounds", []))
    summary["validation"] = _validation_record(summary.get("rounds", []), fit.val_score)
    return net, summary


def _fit_sets(cfg: LearnConfig, train: Sequence, validation: Sequence) -> tuple[Sequence, Sequence]:
    """(training samples, validation samples): the given validation set, else a seeded share of
    `train`. Samples given as `LazySamples` stay so: each is loaded when the fit reads it."""
    if len(validation):
        train_set, val_set = (take(part, range(len(part))) for part in (train, validation))
    else:
        train_set, val_set = split_validation(train, cfg.seed, cfg.val_fraction)
    if not train_set:
        raise ValueError("no training samples")
    return train_set, val_set


@dataclass
class _Resumed:
    """What a workdir's checkpoints give back: the loop state, the best weights (None when
    none are kept) and whether those weights are final (precise-BN statistics included)."""

    state: LoopState = field(default_factory=LoopState)
    best_state: dict | None = None
    finished: bool = False


def _resume(cfg: LearnConfig, workdir: Path, net: torch.nn.Module, optimizer: torch.optim.Optimizer, digest: str,
            device) -> _Resumed:
    """Load last.pt and best.pt of `workdir` into `net` and `optimizer` when both are sound and
    were written for this config and data (ValueError naming the file when not); otherwise
    remove the trainer's files so that the fit starts over. The logs are cut back to the
    resumed step."""
    world = distributed.current()
    if world.is_main:
        workdir.mkdir(parents=True, exist_ok=True)
    distributed.barrier()
    last = workdir / LAST_CHECKPOINT
    ck = _read_checkpoint(last, device) if last.exists() else None
    best_ck = None
    if ck is not None and (workdir / BEST_CHECKPOINT).exists():
        best_ck = _read_checkpoint(workdir / BEST_CHECKPOINT, device)
        if best_ck is None:  # a damaged best.pt cannot be trusted to hold the best weights
            ck = None
    distributed.barrier()  # every rank has read the checkpoints before rank 0 removes any
    if ck is None:
        if world.is_main:
            for stale in TRAINER_FILES:
                (workdir / stale).unlink(missing_ok=True)
        return _Resumed()
    _check_checkpoint(cfg, last, ck, digest)
    net.load_state_dict(ck["model"])
    optimizer.load_state_dict(ck["optimizer"])
    resumed = _Resumed(state=LoopState(**ck["state"]))
    if best_ck is not None:
        resumed.best_state = best_ck["model"]
        resumed.finished = bool(best_ck.get("bn_recalibrated")) or not cfg.bn_recalibrate
    if world.is_main:
        truncate_log(workdir / TRAIN_LOG, resumed.state.step)
        truncate_log(workdir / STEP_LOG, resumed.state.step, fields=STEP_LOG_FIELDS)
    return resumed


def _check_checkpoint(cfg: LearnConfig, path: Path, ck: dict, digest: str) -> None:
    """ValueError naming `path` when its checkpoint was written for another config, other data
    or by an older trainer."""
    diff = incompatible_fields(ck["config"], cfg)
    if diff:
        raise ValueError(f"{path} was trained with another config (fields {diff}); use a fresh workdir")
    if ck.get("data") != digest:
        raise ValueError(f"{path} was trained on other data; use a fresh workdir")
    if "state" not in ck:
        raise ValueError(f"{path} is a checkpoint of an older trainer; use a fresh workdir")


def _reconcile_budget(state: LoopState, schedule: Schedule) -> None:
    """A resume with a larger budget continues; one with a smaller budget stops at it."""
    if state.stop_reason == "budget" and state.step < schedule.total_steps:
        state.stop_reason = None
    if state.step >= schedule.total_steps and state.stop_reason is None:
        state.stop_reason = "budget"


@dataclass
class _Fit:
    """One fit's working set, shared by its rounds. `val_score` is None unless the checkpoint is
    selected on it (a score given and validation meshes to score)."""

    cfg: LearnConfig
    net: torch.nn.Module
    model: torch.nn.Module  # `net`, wrapped for data-parallel training when under torchrun, or compiled
    optimizer: torch.optim.Optimizer
    state: LoopState
    best_state: dict | None
    train_items: list[dict]
    val_set: Sequence
    val_items: list[dict]
    recal_items: list[dict]
    workdir: Path | None
    name: str
    val_score: ValidationScore | None
    digest: str
    schedule: Schedule
    n_batches: int
    device: torch.device
    bar: Any
    curves: TensorBoardLog | None


def _set_up_fit(cfg: LearnConfig, net: torch.nn.Module, optimizer: torch.optim.Optimizer, state: LoopState,
                best_state: dict | None, train_set: Sequence, val_set: Sequence, workdir: Path | None, name: str,
                val_score: ValidationScore | None, digest: str, schedule: Schedule, n_batches: int, device,
                summary: dict) -> _Fit:
    """Prepare the meshes (on the accelerator when there is one), record the preparation time,
    in-region share and capacity in `summary`, and open the progress bar and TensorBoard log."""
    from tqdm import tqdm

    world = distributed.current()
    t0 = time.perf_counter()
    train_items = prepare_samples(cfg, train_set, f"{name} prepare train", interpolation=False)
    val_items = prepare_samples(cfg, val_set, f"{name} prepare val")
    if device.type != "cpu":  # plans and tokens live on the accelerator for the whole fit
        train_items = [to_device(it, device) for it in train_items]
    summary["prepare_seconds"] = time.perf_counter() - t0
    share = in_region_share(train_items)
    if share is not None:
        summary["in_region_share"] = share
    summary["capacity"] = capacity_record(cfg, net, train_items, device)
    if world.distributed:
        summary["world_size"] = world.size
    model = distributed.wrap(net, device)
    if compiled.compiles(cfg):
        model = compiled.compile_network(model)
        summary["compiled_step"] = compiled.BACKEND
    bar = tqdm(total=schedule.total_steps, initial=state.step, desc=f"{name} train",
               disable=not show_progress(cfg) or not world.is_main, leave=False)
    curves = (TensorBoardLog(workdir / TENSORBOARD, name=name, resume_step=state.step)
              if cfg.tensorboard and workdir is not None and world.is_main and state.stop_reason is None else None)
    return _Fit(cfg=cfg, net=net, model=model, optimizer=optimizer, state=state,
                best_state=best_state, train_items=train_items, val_set=val_set, val_items=val_items,
                recal_items=recalibration_items(cfg, train_items), workdir=workdir, name=name,
                val_score=val_score if val_score is not None and bool(val_items) else None, digest=digest,
                schedule=schedule, n_batches=n_batches, device=device, bar=bar, curves=curves)


def _one_round(fit: _Fit) -> dict:
    """Up to `eval_every` steps, then validation, the keep-and-schedule decision, the logs and
    last.pt; returns the round's train_log row."""
    t_round = time.perf_counter()
    end = min(fit.state.step + fit.schedule.eval_every, fit.schedule.total_steps)
    train_loss, norms, lr = _train_steps(fit, end)
    cfg = fit.cfg
    if not np.isfinite(train_loss):
        raise FloatingPointError(
            f"{fit.name}: training loss diverged before step {end} (lr {lr:g}, loss_reduction {cfg.loss_reduction}, "
            f"loss_scale {cfg.loss_scale:g}, grad_clip {cfg.grad_clip}); lower the lr (--option {fit.name}.lr=...) "
            f"or the gradient clip (--option {fit.name}.grad_clip=...)")
    fit.state.step = end
    val_loss, val_f1, validation_seconds = _validate_and_keep(fit, train_loss)
    row = {"step": fit.state.step, "epoch": fit.state.step / fit.n_batches, "train_loss": train_loss,
           "val_loss": val_loss, "val_f1": val_f1, "lr": lr, "seconds": time.perf_counter() - t_round,
           "val_seconds": validation_seconds, "round_steps": len(norms),
           **gradient_columns(cfg, norms)}
    if fit.workdir is not None and distributed.current().is_main:
        append_log(fit.workdir / TRAIN_LOG, row)
        append_step_log(fit.workdir / STEP_LOG, end - len(norms), norms, cfg.grad_clip)
        if fit.curves is not None:
            fit.curves.round(row)
        atomic_save({"config": cfg.to_dict(), "model": fit.net.state_dict(),
                     "optimizer": fit.optimizer.state_dict(), "state": fit.state.to_dict(), "data": fit.digest},
                    fit.workdir / LAST_CHECKPOINT)
    return row


def _train_steps(fit: _Fit, end: int) -> tuple[float, np.ndarray, float]:
    """The optimizer steps from `fit.state.step` to `end`: (mean training loss over the ranks,
    (n_steps,) pre-clip gradient norms, the last step's lr)."""
    cfg, state, world = fit.cfg, fit.state, distributed.current()
    fit.model.train()
    running, seen, lr = 0.0, 0, float("nan")
    step_norms: list[torch.Tensor] = []
    for step in range(state.step, end):
        lr = fit.schedule.lr(cfg, state, step)
        for group in fit.optimizer.param_groups:
            group["lr"] = lr
        epoch, position = divmod(step, fit.n_batches)
        order = np.random.default_rng([cfg.seed, epoch, 2]).permutation(len(fit.train_items))
        chunk = [fit.train_items[i] for i in order[position * cfg.batch_size:(position + 1) * cfg.batch_size]]
        augmentations = draw_augmentations(cfg, chunk, np.random.default_rng([cfg.seed, step, 1]))
        mine, idle = distributed.shard(range(len(chunk)), world)
        torch.manual_seed(cfg.seed * 1_000_003 + step + 7_919 * world.rank)
        with distributed.idle_rank(idle):
            batch = make_batch(cfg, [chunk[i] for i in mine], fit.device,
                               augmentations=[augmentations[i] for i in mine])
            loss = compute_loss(cfg, fit.model(batch), batch)
        weight = distributed.loss_weight(len(mine), len(chunk), world, idle)
        fit.optimizer.zero_grad(set_to_none=True)
        (loss * weight if world.distributed else loss).backward()
        grad_norm = clip_gradients(cfg, fit.net)
        step_norms.append(grad_norm)
        if step < FIRST_LOSS_STEPS and not world.distributed:
            state.first_losses.append(float(loss.detach()))
            state.first_grad_norms.append(float(grad_norm))
        fit.optimizer.step()
        if not idle:
            running += float(loss.detach()) * len(mine)
            seen += len(mine)
        fit.bar.update(1)
        fit.bar.set_postfix(loss=f"{running / max(seen, 1):.5f}", lr=f"{lr:g}")
    loss_sum, mesh_count = distributed.all_reduce_sum([running, seen])
    norms = torch.stack(step_norms).double().cpu().numpy() if step_norms else np.zeros(0)
    return loss_sum / max(mesh_count, 1), norms, lr


def _validate_and_keep(fit: _Fit, train_loss: float) -> tuple[float, float, float]:
    """Score a precise-BN copy of the weights (validation F1 when selecting on it, else the
    loss), let the schedule observe it, and keep (and save as best.pt) the copy when it is the
    best so far; returns (validation loss, validation F1, seconds of the scoring, BN pass included)."""
    cfg = fit.cfg
    t_validation = time.perf_counter()
    scored = fit.net
    if cfg.bn_recalibrate:
        scored = copy.deepcopy(fit.net)
        recalibrate_batchnorm(cfg, scored, fit.recal_items, fit.device)
    if fit.val_score is not None:
        val_loss, val_f1 = _validation_f1(cfg, scored, fit.val_set, fit.val_items, fit.device, fit.val_score)
        metric = val_f1
    else:
        val_loss = mean_loss(cfg, scored, fit.val_items, fit.device) if fit.val_items else float("nan")
        val_f1 = float("nan")
        metric = -(val_loss if fit.val_items else train_loss)
    validation_seconds = time.perf_counter() - t_validation
    if fit.schedule.observe(cfg, fit.state, metric, relative=fit.val_score is None) or fit.best_state is None:
        fit.best_state = copy.deepcopy(scored.state_dict())
        if fit.workdir is not None and distributed.current().is_main:
            atomic_save({"config": cfg.to_dict(), "step": fit.state.step, "model": fit.best_state,
                         "metric": fit.state.best_metric, "bn_recalibrated": cfg.bn_recalibrate},
                        fit.workdir / BEST_CHECKPOINT)
    return val_loss, val_f1, validation_seconds


def make_optimizer(cfg: LearnConfig, net: torch.nn.Module) -> torch.optim.Optimizer:
    """The recipe's SGD (momentum, L2 weight decay) or AdamW (decoupled weight decay): `cfg.optimizer`."""
    if cfg.optimizer == "adamw":
        return torch.optim.AdamW(net.parameters(), lr=cfg.lr, betas=(0.9, 0.999), weight_decay=cfg.weight_decay)
    return torch.optim.SGD(net.parameters(), lr=cfg.lr, momentum=cfg.momentum, weight_decay=cfg.weight_decay)


def clip_gradients(cfg: LearnConfig, net: torch.nn.Module) -> torch.Tensor:
    """The global gradient norm before clipping (a 0-d tensor), after clipping it to `grad_clip`."""
    if cfg.grad_clip:
        return torch.nn.utils.clip_grad_norm_(net.parameters(), cfg.grad_clip).detach()
    return torch.nn.utils.get_total_norm([p.grad for p in net.parameters() if p.grad is not None]).detach()


def gradient_columns(cfg: LearnConfig, norms: np.ndarray) -> dict:
    """A round's train_log columns of its steps' pre-clip gradient norms (n_steps,): their
    median and maximum, and how many steps the clip shortened."""
    if not len(norms):
        return {"grad_norm_median": None, "grad_norm_max": None, "clipped_steps": 0}
    clipped = int(np.sum(norms > cfg.grad_clip)) if cfg.grad_clip else 0
    return {"grad_norm_median": float(np.median(norms)), "grad_norm_max": float(norms.max()),
            "clipped_steps": clipped}


def gradient_record(rounds: list[dict]) -> dict:
    """This fit's steps whose gradient the clip shortened, and their share (run.json `training.gradients`)."""
    steps = sum(int(r["round_steps"]) for r in rounds)
    clipped = sum(int(r.get("clipped_steps") or 0) for r in rounds)
    medians = [r["grad_norm_median"] for r in rounds if r.get("grad_norm_median") is not None]
    return {"steps": steps, "clipped_steps": clipped, "clipped_share": clipped / steps if steps else None,
            "first_round_grad_norm_median": medians[0] if medians else None,
            "last_round_grad_norm_median": medians[-1] if medians else None}


def _validation_record(rounds: list[dict], val_score) -> dict:
    """The rounds' validation seconds and their share of the rounds' time (this fit's rounds
    only, a resumed fit's earlier ones aside), with the score's own counts when it keeps any."""
    seconds = float(sum(r["val_seconds"] for r in rounds))
    total = float(sum(r["seconds"] for r in rounds))
    record = {"rounds": len(rounds), "seconds": seconds, "share": seconds / total if total > 0 else None}
    counts = getattr(val_score, "counts", None)
    return {**record, **counts()} if callable(counts) else record


@torch.no_grad()
def _validation_f1(cfg: LearnConfig, net: torch.nn.Module, val_set: Sequence, val_items: Sequence[dict], device,
                   val_score: ValidationScore) -> tuple[float, float]:
    """(validation loss, `val_score` of the validation maps), both from one eval forward per
    validation mesh: its output gives the mesh's loss and its map (`saliency_from_output`,
    the very numbers `predict_prepared` gives). The loss is the mean per-mesh loss, as
    `mean_loss`'s. Under data-parallel training each rank predicts its share; a decomposable
    score (`per_mesh(index, map)` and `combine(parts)`, as the harness's tuned F1) is also
    scored per mesh on each rank, else rank 0 scores all maps. Every rank gets the numbers."""
    net.eval()
    indices = _my_share(range(len(val_items)))
    total, maps = 0.0, []
    for i in indices:
        batch = make_batch(cfg, [val_items[i]], device)
        output = net(batch)
        total += float(compute_loss(cfg, output, batch))
        maps.append(saliency_from_output(cfg, val_set[i].mesh, val_items[i], output))
    total, count = distributed.all_reduce_sum([total, len(indices)])
    if hasattr(val_score, "per_mesh") and hasattr(val_score, "combine"):
        parts = distributed.gather_to_main([val_score.per_mesh(i, m) for i, m in zip(indices, maps, strict=True)])
        score = float(val_score.combine(parts)) if parts is not None else None
    else:
        everything = distributed.gather_to_main(maps)
        score = float(val_score(everything)) if everything is not None else None
    return total / max(count, 1), distributed.broadcast(score)


def _budget(state: LoopState, schedule: Schedule) -> dict:
    """What the run spent and why it stopped (recorded per unit in run.json)."""
    return {"steps": state.step, "max_steps": schedule.total_steps, "best_step": state.best_step,
            "first_losses": list(state.first_losses), "first_grad_norms": list(state.first_grad_norms),
            "best_metric": state.best_metric if math.isfinite(state.best_metric) else None,
            "stop_reason": state.stop_reason, "lr_drops": state.lr_drops}


def recalibration_items(cfg: LearnConfig, items: Sequence[dict]) -> list[dict]:
    """The training meshes of every "precise BN" pass: `bn_recalibrate_meshes` of them in a
    permutation seeded by the config seed (all when None or more), in their original order."""
    n = cfg.bn_recalibrate_meshes
    if n is None or n >= len(items):
        return list(items)
    chosen = np.sort(np.random.default_rng([cfg.seed, 4099]).permutation(len(items))[:int(n)])
    return [items[i] for i in chosen]


@torch.no_grad()
def recalibrate_batchnorm(cfg: LearnConfig, model: torch.nn.Module, items: Sequence[dict], device) -> None:
    """"Precise BN": replace every BatchNorm's running mean / variance by their average over
    one pass of the (unaugmented) training meshes `items` with the current weights.

    The EMA statistics (momentum 0.1) lag behind weights that still move at lr 0.05 and are
    noisy at the coarsest U-Net levels (a few points per mesh); eval-mode predictions then
    drift from what training optimised. [suite choice, ``bn_recalibrate``]
    """
    bns = [m for m in model.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
    if not bns or not items:
        return
    momenta = [bn.momentum for bn in bns]
    for bn in bns:
        bn.reset_running_stats()
        bn.momentum = None  # cumulative average
    model.train()
    world = distributed.current()
    for start in range(0, len(items), cfg.batch_size):
        mine, idle = distributed.shard(items[start:start + cfg.batch_size], world)
        with distributed.idle_rank(idle):  # statistics summed over the ranks: those of the whole batch
            model(make_batch(cfg, mine, device))
    for bn, momentum in zip(bns, momenta, strict=True):
        bn.momentum = momentum
    model.eval()
