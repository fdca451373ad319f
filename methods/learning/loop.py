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
- Data parallel (`methods.learning.distributed`, under torchrun): every rank trains on its
  share of each global batch and predicts (and, for a decomposable score, scores) its share
  of the validation meshes; rank 0 alone writes checkpoints and the log; every rank reads
  them to resume.
"""
from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import torch

from methods.learning import distributed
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

# (V_i,) saliency per validation mesh, in order -> higher is better; optionally decomposable
# (see `_validation_f1`)
ValidationScore = Callable[[list[np.ndarray]], float]


def split_validation(train: Sequence, seed: int, fraction: float) -> tuple[list, list]:
    """A seeded `fraction` of `train` as validation (when fit() is given no validation set)."""
    train = list(train)
    if fraction <= 0 or len(train) < 2:
        return train, []
    n_val = min(len(train) - 1, max(1, int(round(fraction * len(train)))))
    order = np.random.default_rng([seed, 7919]).permutation(len(train))
    val_idx = set(order[:n_val].tolist())
    return [s for i, s in enumerate(train) if i not in val_idx], [train[i] for i in sorted(val_idx)]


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
    total, count = distributed.all_reduce_sum([total, count])
    return total / max(count, 1)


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


def _train_model(cfg, train, validation, workdir, name, val_score):
    from tqdm import tqdm

    device = pick_device(cfg.device)
    world = distributed.current()
    seed = cfg.seed
    if len(validation):
        train_set, val_set = list(train), list(validation)
    else:
        train_set, val_set = split_validation(train, seed, cfg.val_fraction)
    if not train_set:
        raise ValueError("no training samples")
    digest = data_digest(train_set + val_set)
    torch.manual_seed(seed)
    np.random.seed(seed % (2 ** 32))
    net = build_model(cfg).to(device)
    optimizer = make_optimizer(cfg, net)
    state, best_state, finished = LoopState(), None, False
    workdir = Path(workdir) if workdir is not None else None
    if workdir is not None:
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
        if ck is None and world.is_main:  # start over
            for stale in TRAINER_FILES:
                (workdir / stale).unlink(missing_ok=True)
        if ck is not None:
            diff = incompatible_fields(ck["config"], cfg)
            if diff:
                raise ValueError(f"{last} was trained with another config (fields {diff}); use a fresh workdir")
            if ck.get("data") != digest:
                raise ValueError(f"{last} was trained on other data; use a fresh workdir")
            if "state" not in ck:
                raise ValueError(f"{last} is a checkpoint of an older trainer; use a fresh workdir")
            net.load_state_dict(ck["model"])
            optimizer.load_state_dict(ck["optimizer"])
            state = LoopState(**ck["state"])
            if best_ck is not None:
                best_state = best_ck["model"]
                finished = bool(best_ck.get("bn_recalibrated")) or not cfg.bn_recalibrate
            if world.is_main:
                truncate_log(workdir / TRAIN_LOG, state.step)
                truncate_log(workdir / STEP_LOG, state.step, fields=STEP_LOG_FIELDS)
    summary = {"resumed_from_step": state.step, "n_train": len(train_set), "n_val": len(val_set)}
    n_batches = (len(train_set) + cfg.batch_size - 1) // cfg.batch_size
    schedule = Schedule.for_config(cfg, n_batches)
    if state.stop_reason == "budget" and state.step < schedule.total_steps:
        state.stop_reason = None  # a resume with a larger budget continues
    if state.step >= schedule.total_steps and state.stop_reason is None:
        state.stop_reason = "budget"  # a resume with a smaller budget
    if state.stop_reason is not None and best_state is not None and finished:
        net.load_state_dict(best_state)
        return net, {**summary, **_budget(state, schedule), "capacity": capacity_record(cfg, net, [], device)}
    t0 = time.perf_counter()
    train_items = prepare_samples(cfg, train_set, f"{name} prepare train")
    val_items = prepare_samples(cfg, val_set, f"{name} prepare val")
    if device.type != "cpu":  # plans and tokens live on the accelerator for the whole fit
        train_items = [to_device(it, device) for it in train_items]
    summary["prepare_seconds"] = time.perf_counter() - t0
    share = in_region_share(train_items)
    if share is not None:
        summary["in_region_share"] = share
    recal_items = recalibration_items(cfg, train_items)
    summary["capacity"] = capacity_record(cfg, net, train_items, device)
    if world.distributed:
        summary["world_size"] = world.size
    model = distributed.wrap(net, device)
    selecting_on_f1 = val_score is not None and bool(val_items)
    bar = tqdm(total=schedule.total_steps, initial=state.step, desc=f"{name} train",
               disable=not show_progress(cfg) or not world.is_main, leave=False)
    curves = (TensorBoardLog(workdir / TENSORBOARD, name=name, resume_step=state.step)
              if cfg.tensorboard and workdir is not None and world.is_main and state.stop_reason is None else None)
    while state.stop_reason is None:
        t_round = time.perf_counter()
        end = min(state.step + schedule.eval_every, schedule.total_steps)
        model.train()
        running, seen = 0.0, 0
        step_norms: list[torch.Tensor] = []  # pre-clip global gradient norm of each step of the round
        for step in range(state.step, end):
            lr = schedule.lr(cfg, state, step)
            for group in optimizer.param_groups:
                group["lr"] = lr
            epoch, position = divmod(step, n_batches)
            order = np.random.default_rng([seed, epoch, 2]).permutation(len(train_items))
            chunk = [train_items[i] for i in order[position * cfg.batch_size:(position + 1) * cfg.batch_size]]
            augmentations = draw_augmentations(cfg, chunk, np.random.default_rng([seed, step, 1]))
            mine, idle = distributed.shard(range(len(chunk)), world)
            torch.manual_seed(seed * 1_000_003 + step + 7_919 * world.rank)
            with distributed.idle_rank(idle):
                batch = make_batch(cfg, [chunk[i] for i in mine], device,
                                   augmentations=[augmentations[i] for i in mine])
                loss = compute_loss(cfg, model(batch), batch)
            weight = distributed.loss_weight(len(mine), len(chunk), world, idle)
            optimizer.zero_grad(set_to_none=True)
            (loss * weight if world.distributed else loss).backward()
            grad_norm = clip_gradients(cfg, net)
            step_norms.append(grad_norm)
            if step < FIRST_LOSS_STEPS and not world.distributed:
                state.first_losses.append(float(loss.detach()))
                state.first_grad_norms.append(float(grad_norm))
            optimizer.step()
            if not idle:
                running += float(loss.detach()) * len(mine)
                seen += len(mine)
            bar.update(1)
            bar.set_postfix(loss=f"{running / max(seen, 1):.5f}", lr=f"{lr:g}")
        running, seen = distributed.all_reduce_sum([running, seen])
        train_loss = running / max(seen, 1)
        norms = torch.stack(step_norms).double().cpu().numpy() if step_norms else np.zeros(0)
        if not np.isfinite(train_loss):
            raise FloatingPointError(
                f"{name}: training loss diverged before step {end} (lr {lr:g}, loss_reduction {cfg.loss_reduction}, "
                f"loss_scale {cfg.loss_scale:g}, grad_clip {cfg.grad_clip}); lower the lr (--option {name}.lr=...) "
                f"or the gradient clip (--option {name}.grad_clip=...)")
        state.step = end
        t_validation = time.perf_counter()
        scored = net
        if cfg.bn_recalibrate:
            scored = copy.deepcopy(net)
            recalibrate_batchnorm(cfg, scored, recal_items, device)
        if selecting_on_f1:
            val_loss, val_f1 = _validation_f1(cfg, scored, val_set, val_items, device, val_score)
        else:
            val_loss, val_f1 = mean_loss(cfg, scored, val_items, device) if val_items else float("nan"), float("nan")
        validation_seconds = time.perf_counter() - t_validation
        metric = val_f1 if selecting_on_f1 else -(val_loss if val_items else train_loss)
        if schedule.observe(cfg, state, metric, relative=not selecting_on_f1) or best_state is None:
            best_state = copy.deepcopy(scored.state_dict())
            if workdir is not None and world.is_main:
                atomic_save({"config": cfg.to_dict(), "step": state.step, "model": best_state,
                             "metric": state.best_metric, "bn_recalibrated": cfg.bn_recalibrate},
                            workdir / BEST_CHECKPOINT)
        del scored
        row = {"step": state.step, "epoch": state.step / n_batches, "train_loss": train_loss, "val_loss": val_loss,
               "val_f1": val_f1, "lr": lr, "seconds": time.perf_counter() - t_round,
               "val_seconds": validation_seconds, "round_steps": len(norms), **gradient_columns(cfg, norms)}
        if workdir is not None and world.is_main:
            append_log(workdir / TRAIN_LOG, row)
            append_step_log(workdir / STEP_LOG, end - len(norms), norms, cfg.grad_clip)
            if curves is not None:
                curves.round(row)
            atomic_save({"config": cfg.to_dict(), "model": net.state_dict(), "optimizer": optimizer.state_dict(),
                         "state": state.to_dict(), "data": digest}, workdir / LAST_CHECKPOINT)
        summary.setdefault("rounds", []).append(row)
    bar.close()
    if curves is not None:
        curves.close()
    net.load_state_dict(best_state)
    distributed.barrier()  # best.pt is complete before any rank goes on to use it
    summary.update(_budget(state, schedule))
    summary["gradients"] = gradient_record(summary.get("rounds", []))
    summary["validation"] = _validation_record(summary.get("rounds", []), val_score if selecting_on_f1 else None)
    return net, summary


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
