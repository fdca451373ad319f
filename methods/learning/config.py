"""The configuration of every learned method: one dataclass, named profiles as overrides.

Recipe (docs/protocol.md section 6, the Point Transformer recipe SchellingFormer follows): SGD with
momentum 0.9, weight decay 1e-4, lr 0.05, lr x0.1 at 60% and 80% of training
(`lr_schedule="multistep"`, milestones int(0.6 E) and int(0.8 E) epochs, as Point
Transformer's MultiStepLR), 80 epochs. The base config IS the `paper` profile; `quick`
(minutes per method on 2 CPU cores) and `tiny` (seconds, for tests) are named overrides, and
any field can be overridden on top (`--option METHOD.KEY=VALUE`).

The `paper` profile, as written in the paper and the recipe it cites:
- the region-aware loss (Eq. 11-12) is a per-mesh SUM (`loss_reduction="sum"`, no scale);
- augmentation of Point Transformer's segmentation recipe: random scaling in [0.9, 1.1],
  no rotation, no jitter (its colour augmentations have no counterpart on meshes).
- [suite choice, where the paper is silent] the global gradient norm clipped at
  `grad_clip` = 2, for every network: the summed loss at lr 0.05 diverges unclipped for
  SchellingFormer and PointNet++ (gradient norm 1.3e5 at the first step at 16,384 faces,
  non-finite loss by step 3); the paper states no clip, so it either clipped or read Eq. 11
  as a mean. Both readings are measured by `bench calibrate` (docs/calibration.md).

One training protocol for every network [suite choices, every profile]:
- the same gradient clip (`grad_clip` = 2, the value DGCNN needed and the others now share);
- the loss scale, `pos_weight` and BCE dilation per LOSS (not per network) chosen by
  `bench calibrate` on the tuning split, the same grid and budget for every network
  (`CALIBRATED` below holds the synthetic default's choice; `bench run --calibration FILE`
  applies another dataset's);
- the region threshold tau refers to the heat maps it was set on (`tau_reference_sigma`,
  `methods.learning.losses.region_tau`).

[suite choices] of the `quick` profile, each a field below, with what it was measured against:
- Budget: the same `max_steps` = 1,500 optimizer steps of `batch_size` = 4 meshes for every
  learned method (steps, not wall time: the budget then means the same on any machine and
  for any implementation, and every method sees the same number of training meshes, about
  21 epochs of the 288 synthetic training meshes), the paper's multistep schedule laid over
  that budget (lr x0.1 at steps 900 and 1,200), validation every `eval_every` = 100 steps,
  the checkpoint chosen on validation F1 (no early stop, see below). Measured against the alternative of a
  plateau-driven schedule (`lr_schedule="plateau"`, lr x0.1 after 3 flat validations):
  SchellingFormer's validation F1 on the synthetic tuning split was still rising at lr 0.05
  after 1,300 steps (0.510 at step 100, 0.575 at 800, 0.617 at 1,200), so under a cap it
  would never get the recipe's drops that faster-converging networks get: the shared
  schedule is the equal budget, the plateau schedule is not.
- Every network gets the same input: `max_points` = 1,024 FPS-sampled points (faces for
  SchellingFormer, vertices otherwise); at 1,024 points an optimizer step costs (batch 4,
  one thread, median of 5) 0.21 s for SchellingFormer, 0.08 s for PointNet++, 0.34 s for
  DGCNN with per-edge EdgeConv (about 1.3x less with the pointwise EdgeConv, now the default:
  tests/benchmarks/test_dgcnn_edgeconv_step.py); at 2,048 points 0.38 s, 0.16 s and 0.74 s.
- MeshCNN sees its own input instead, the mesh simplified to `meshcnn_edges` = 2,250 edges
  (about 750 vertices; docs/protocol.md section 7), at width 0.5 with one residual MeshConv per
  block (298,257 parameters): a step costs about 1.7 times DGCNN's (0.38 s against 0.22 s side by
  side, batch 4 of 10,240-face meshes, one thread), about half of it the per-mesh Python edge
  collapses of its pooling (bench.runner.STEP_SECONDS).
- One torch thread (`num_threads`): two threads on the two cores gave 0.19 s against 0.21 s
  per SchellingFormer step, 0.30 s against 0.34 s per DGCNN step (10-15%), while one
  thread leaves the other core to the run's per-mesh evaluation.
- SchellingFormer at half the paper's width (`width` 0.5: planes 16-32-64-128-256) with
  attention at EVERY stage (blocks 2-2-2-2-2: one attention block after each transition, as
  the paper's network has): 1,223,145 parameters against the paper's 7,766,277.
- The losses reduced per mesh and the optimizer as calibrated (`CALIBRATED`): the region loss
  as the paper's per-mesh sum, BCE as a mean x 100, both trained with AdamW at lr 3e-3.
- No early stop: every unit spends the whole budget (the checkpoint is still chosen on
  validation). With the last lr drop at step 1,200 and validations every 100 steps, a
  patience of 3 can never be reached before step 1,500, so the former `early_stop` flag of
  this profile never fired (`validate_config` now refuses such a combination).
- No rotation augmentation (`aug_rotation="none"`), as the paper's recipe: pose
  robustness is measured on the robustness axis, not trained in silently.
"""
from __future__ import annotations

import os
import sys
from contextlib import contextmanager
from dataclasses import asdict, dataclass, fields
from typing import Any

import torch

from geometry.curvature import BOUNDARY_RULES
from methods.learning import features as feats

MODELS = ("schellingformer", "pointnet2", "dgcnn", "meshcnn")
LOSSES = ("region", "bce")
HEAT_SOURCES = ("dataset", "points")
SCHEDULES = ("multistep", "plateau")
OPTIMIZERS = ("sgd", "adamw")


@dataclass(frozen=True)
class LearnConfig:
    """Every parameter of a learned method: data, model, loss, optimisation, augmentation."""

    model: str = "schellingformer"  # schellingformer | pointnet2 | dgcnn | meshcnn
    # a plugin's own network, "module:callable" (methods.learning.method); `model` then names its inputs
    network: str | None = None
    loss: str = "region"  # region (region-aware on the GT heat map) | bce (per-point, binary GT)
    profile: str = "paper"
    seed: int = 0
    device: str = "auto"  # auto: CUDA when available, else CPU
    # --- data
    features: str = "xyz+gauss+gaussdiff"  # SchellingFormer tokens: xyz | xyz+gauss | xyz+gauss+gaussdiff
    curv_squash: str = "log1p"  # log1p | clip | none (see methods.learning.features)
    # [suite choice] the angle deficit at boundary vertices: geodesic (pi minus the angle sum) | deficit
    # (libigl's 2 pi minus it, a rim reads as a cone); identical on closed meshes such as the paper's
    # data, measured in docs/robustness.md ("Boundaries")
    curv_boundary: str = "geodesic"
    use_normals: bool = True  # PointNet++ / DGCNN: xyz + unit vertex normals
    token_normals: bool = False  # SchellingFormer: unit face normals appended to the tokens (an ablation)
    max_points: int = 16384  # network input cap (faces for SchellingFormer, vertices otherwise)
    subsample: str = "fps"  # fps | random
    fps_start: int = 0  # FPS start index (input subset and every level), same at train and predict time
    # [suite choice] region-loss target: "dataset" trains on the heat map a dataset ships (Chen's
    # distributions, synthetic v3's click distributions) and builds one from the points otherwise;
    # "points" always builds it from the GT points (measured in docs/synthetic_v3.md)
    heat_source: str = "dataset"
    heat_style: str = "max"  # GT heat map when a sample ships none (shapes.heatmap)
    heat_sigma_factor: float = 0.03
    # --- SchellingFormer
    planes: tuple = (32, 64, 128, 256, 512)
    strides: tuple = (1, 4, 4, 4, 4)
    nsample: tuple = (8, 16, 16, 16, 16)
    blocks: tuple = (2, 3, 4, 6, 3)  # encoder, counting the transition layer
    dec_blocks: tuple = (1, 1, 1, 1, 1)  # attention blocks after each transition up
    share_planes: int = 8
    laplacian: bool = True
    affinity_sigma: float | None = None  # None: mean kNN distance of the level
    affinity_eps: float = 1e-12
    affinity_delta: float = 1e-8
    # --- PointNet++ (SSG) / DGCNN
    pn2_n_sa: int = 4
    pn2_stride: int = 4
    pn2_nsample: int = 32
    pn2_radii: tuple = (0.1, 0.2, 0.4, 0.8)  # in units of the unit-sphere normalisation
    dgcnn_k: int = 20
    dgcnn_emb: int = 1024  # embedding width as is (the width multiplier does not apply to it)
    # --- MeshCNN (methods.learning.meshcnn, meshcnn_data): the edge budget of the simplified input mesh
    # (about COSEG's 2,280 input edges), the U-Net widths, each pool level's edge count as a fraction of
    # the mesh's input edges (COSEG's 1,800 / 1,350 / 600 of 2,280) and the residual MeshConvs per block
    meshcnn_edges: int = 2250
    meshcnn_channels: tuple = (32, 64, 128, 256)
    meshcnn_pool: tuple = (0.79, 0.59, 0.26)
    meshcnn_blocks: int = 3
    width: float = 1.0  # channel multiplier: SchellingFormer planes, PointNet++ / DGCNN / MeshCNN (not dgcnn_emb)
    dropout: float = 0.5  # before the last layer of PointNet++ / DGCNN (reference value)
    # --- loss
    tau: float = 0.015
    tau_reference_sigma: float | None = 0.01  # sigma factor of the maps tau was set on (Chen's); None: tau as is
    lam: float = 0.1
    loss_reduction: str = "sum"  # sum (the paper's Eq. 11-12, per mesh) | mean (sum / n per mesh)
    loss_scale: float = 1.0  # constant factor on the training loss (logged losses include it)
    pos_weight: float = 10.0  # bce
    bce_dilate: int = 1  # bce: GT vertices dilated by this many edge rings
    # --- optimisation and budget
    epochs: int = 80  # the budget when max_steps is None: epochs x batches per epoch
    max_steps: int | None = None  # the budget in optimizer steps (overrides epochs)
    eval_every: int | None = None  # steps between validations; None: once per epoch
    batch_size: int = 8
    lr: float = 0.05
    # sgd (the recipe: momentum, L2 weight decay) | adamw (Loshchilov & Hutter 2019: betas 0.9 / 0.999,
    # decoupled weight decay `weight_decay`; its update does not scale with the loss, docs/calibration.md)
    optimizer: str = "sgd"
    momentum: float = 0.9
    weight_decay: float = 1e-4
    lr_schedule: str = "multistep"  # multistep (milestones as fractions of the budget) | plateau
    lr_milestones: tuple = (0.6, 0.8)
    lr_gamma: float = 0.1
    patience: int = 3  # validations without improvement: plateau lr drop / early stop
    plateau_delta: float = 0.005  # improvement that counts: absolute on val F1, relative on val loss
    early_stop: bool = False  # multistep: stop at a plateau after the last milestone
    grad_clip: float | None = 2.0  # max global grad norm (every network alike), None: off
    bn_recalibrate: bool = True  # BatchNorm statistics recomputed before every validation ("precise BN")
    bn_recalibrate_meshes: int | None = 96  # training meshes of that pass (None: all)
    val_fraction: float = 0.1  # only when fit() is given no validation set
    # --- augmentation (training only)
    augment: bool = True
    aug_rotation: str = "none"  # none | z | so3
    aug_scale: tuple = (0.9, 1.1)
    aug_jitter: float = 0.0
    aug_jitter_clip: float = 0.02
    # --- runtime (not part of the result)
    progress: bool = True
    tensorboard: bool = False  # also write each validation round as TensorBoard scalars (workdir/tensorboard/)
    num_threads: int | None = None  # torch intra-op threads during fit / predict (None: torch's default)

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


# [suite choice] The options per loss chosen by `bench calibrate` on the synthetic default's
# tuning split (quick profile, 300 steps per network and cell, seed 0; every cell, the cost and
# each network's own best cell in docs/calibration.md). Applied to every network of that loss
# where a profile reduces by the mean, under any option the user gives. Mean tuning F1 over the
# loss's three networks: region loss: the per-mesh sum (Eq. 11 as written) 0.539 against the
# mean x 1, x 10, x 100 (0.447, 0.523, 0.512); tau moved to the map width (0.539 against
# 0.517); the heat width 0.03 (against 0.530 at 0.02, 0.436 at 0.01); then AdamW at lr 3e-3
# 0.608 against SGD's best (lr 0.05, 0.539) and AdamW at 1e-3 and 1e-2 (0.567, 0.573). BCE: mean
# x 100 (0.583 against 0.574 and 0.583 at x 1 and x 10), pos_weight 10, no dilation (0.591
# against 0.583); then AdamW at lr 3e-3 0.613 against SGD's best (lr 0.05, 0.591) and AdamW at
# 1e-3 and 1e-2 (0.556, 0.593). With AdamW both losses train with an update that does not grow
# with the loss's scale (the summed region loss is clipped at every step under SGD).
CALIBRATED: dict[str, dict[str, Any]] = {
    "region": {"loss_reduction": "sum", "loss_scale": 1.0, "tau_reference_sigma": 0.01, "heat_sigma_factor": 0.03,
               "optimizer": "adamw", "lr": 0.003},
    "bce": {"loss_reduction": "mean", "loss_scale": 100.0, "pos_weight": 10.0, "bce_dilate": 0,
            "optimizer": "adamw", "lr": 0.003},
}

RUNTIME_FIELDS = {"epochs", "progress", "device", "num_threads", "tensorboard"}

PROFILES: dict[str, dict[str, dict[str, Any]]] = {
    "paper": {"common": {}},  # the base config
    "quick": {
        "common": {"max_points": 1024, "batch_size": 4, "num_threads": 1, "max_steps": 1500, "eval_every": 100,
                   "loss_reduction": "mean", "aug_scale": (0.8, 1.2), "aug_jitter": 0.005},
        "schellingformer": {"width": 0.5, "blocks": (2, 2, 2, 2, 2), "dec_blocks": (1, 1, 1, 1, 1)},
        "pointnet2": {"width": 0.5},
        "dgcnn": {"width": 0.5, "dgcnn_emb": 256},
        "meshcnn": {"width": 0.5, "meshcnn_blocks": 1},
    },
    "tiny": {
        "common": {"num_threads": 1, "epochs": 2, "max_points": 192, "batch_size": 2, "progress": False,
                   "val_fraction": 0.0, "loss_reduction": "mean"},
        "schellingformer": {"planes": (8, 16, 16, 32, 32), "nsample": (8, 8, 8, 8, 8), "blocks": (1, 2, 1, 1, 2),
                            "dec_blocks": (1, 1, 0, 0, 1), "share_planes": 4},
        "pointnet2": {"width": 0.25, "pn2_nsample": 8},
        "dgcnn": {"width": 0.25, "dgcnn_emb": 16, "dgcnn_k": 8},
        "meshcnn": {"width": 0.25, "meshcnn_edges": 300, "meshcnn_blocks": 1},
    },
}


def resolve_config(model: str, loss: str, profile: str = "quick", calibration: dict | None = None,
                   **overrides) -> LearnConfig:
    """Base config <- profile overrides (common, then per model) <- the calibrated options of
    the loss (`calibration`, default `CALIBRATED`; mean-reduced profiles only) <- user overrides."""
    if model not in MODELS:
        raise ValueError(f"unknown model {model!r}; choose from {MODELS}")
    if loss not in LOSSES:
        raise ValueError(f"unknown loss {loss!r}; choose from {LOSSES}")
    if profile not in PROFILES:
        raise ValueError(f"unknown profile {profile!r}; choose from {tuple(PROFILES)}")
    known = {f.name for f in fields(LearnConfig)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise TypeError(f"unknown config field(s) {unknown}; known: {sorted(known)}")
    values = {**PROFILES[profile]["common"], **PROFILES[profile].get(model, {})}
    if {**values, **overrides}.get("loss_reduction", "sum") == "mean":
        values.update((CALIBRATED if calibration is None else calibration).get(loss, {}))
    values.update(overrides)
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
    cfg = LearnConfig(model=model, loss=loss, profile=profile, **{k: v for k, v in values.items()
                                                                   if k not in ("model", "loss", "profile")})
    validate_config(cfg)
    return cfg


def validate_config(cfg: LearnConfig) -> None:
    """ValueError naming the field when a value is out of its domain."""
    feats.n_curvature_channels(cfg.features)
    choices = {"curv_squash": feats.SQUASH, "curv_boundary": BOUNDARY_RULES, "heat_source": HEAT_SOURCES,
               "subsample": ("fps", "random"), "aug_rotation": ("so3", "z", "none"), "lr_schedule": SCHEDULES,
               "loss_reduction": ("mean", "sum"), "optimizer": OPTIMIZERS}
    for name, allowed in choices.items():
        if getattr(cfg, name) not in allowed:
            raise ValueError(f"unknown {name} {getattr(cfg, name)!r}; choose from {tuple(allowed)}")
    positive = {"batch_size": cfg.batch_size, "max_points": cfg.max_points, "patience": cfg.patience,
                "epochs": cfg.epochs, "max_steps": cfg.max_steps or 1, "eval_every": cfg.eval_every or 1}
    for name, value in positive.items():
        if int(value) < 1:
            raise ValueError(f"{name} must be at least 1, got {value}")
    validate_meshcnn(cfg)
    if cfg.early_stop and cfg.lr_schedule == "multistep" and cfg.max_steps is not None:
        last_drop = int(max(cfg.lr_milestones, default=0.0) * cfg.max_steps)
        left = (cfg.max_steps - last_drop) // int(cfg.eval_every or cfg.max_steps)
        if left <= cfg.patience:
            raise ValueError(f"early_stop can never fire: {left} validation(s) follow the last lr drop at step "
                             f"{last_drop}, and the first of them only sets the reference for patience "
                             f"{cfg.patience}; lower patience or turn early_stop off")


def validate_meshcnn(cfg: LearnConfig) -> None:
    """ValueError naming the MeshCNN field that is out of its domain."""
    if int(cfg.meshcnn_edges) < 3:
        raise ValueError(f"meshcnn_edges must be at least 3 (one triangle), got {cfg.meshcnn_edges}")
    if int(cfg.meshcnn_blocks) < 0:
        raise ValueError(f"meshcnn_blocks must be at least 0, got {cfg.meshcnn_blocks}")
    if len(cfg.meshcnn_pool) != len(cfg.meshcnn_channels) - 1:
        raise ValueError(f"meshcnn_pool needs one fraction per pool level, {len(cfg.meshcnn_channels) - 1} for "
                         f"meshcnn_channels {tuple(cfg.meshcnn_channels)}, got {tuple(cfg.meshcnn_pool)}")
    fractions = [float(f) for f in cfg.meshcnn_pool]
    if any(not 0.0 < f <= 1.0 for f in fractions) or fractions != sorted(fractions, reverse=True):
        raise ValueError(f"meshcnn_pool fractions must decrease within (0, 1], got {tuple(cfg.meshcnn_pool)}")


# The value of each field for a config recorded before the field existed (a checkpoint loads as it was trained).
# MeshCNN's fields took their defaults in every config of another network recorded before them.
MESHCNN_FIELDS = {"meshcnn_edges": 2250, "meshcnn_channels": [32, 64, 128, 256], "meshcnn_pool": [0.79, 0.59, 0.26],
                  "meshcnn_blocks": 3}
LEGACY_FIELDS = {"curv_boundary": "deficit", "optimizer": "sgd", "network": None, **MESHCNN_FIELDS}


def config_from_dict(values: dict[str, Any]) -> LearnConfig:
    known = {f.name for f in fields(LearnConfig)}
    values = {**LEGACY_FIELDS, **values}
    given: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items() if k in known}
    return LearnConfig(**given)


def domain(cfg: LearnConfig) -> str:
    """What the network predicts on: "face" (SchellingFormer tokens) or "vertex"."""
    return "face" if cfg.model == "schellingformer" else "vertex"


def in_channels(cfg: LearnConfig) -> int:
    if cfg.model == "meshcnn":
        from methods.learning.meshcnn_mesh import N_EDGE_FEATURES

        return N_EDGE_FEATURES
    if cfg.model == "schellingformer":
        return 3 + feats.n_curvature_channels(cfg.features) + (3 if cfg.token_normals else 0)
    return 3 + (3 if cfg.use_normals else 0)


def show_progress(cfg: LearnConfig) -> bool:
    """Bars when asked for and stderr is a terminal (SCHELLING_PROGRESS=1/0 forces on/off),
    the same rule as the harness, so logs of CI or nohup runs stay readable."""
    forced = os.environ.get("SCHELLING_PROGRESS")
    if not cfg.progress or forced == "0":
        return False
    return forced == "1" or sys.stderr.isatty()


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


@contextmanager
def torch_threads(n: int | None):
    """Run with `n` torch intra-op threads (None: leave as is), restoring the previous value."""
    if not n:
        yield
        return
    previous = torch.get_num_threads()
    torch.set_num_threads(int(n))
    try:
        yield
    finally:
        torch.set_num_threads(previous)
