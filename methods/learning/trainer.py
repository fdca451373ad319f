"""One trainer for every learned method, plus the shared method wrapper.

Recipe (PROTOCOL section 6, the Point Transformer recipe SchellingFormer follows): SGD with
momentum 0.9, weight decay 1e-4, lr 0.05, lr x0.1 at 60% and 80% of the epochs (milestones
int(0.6 E) and int(0.8 E), as Point Transformer's MultiStepLR). Profiles are named overrides of
one base config (`LearnConfig`, the `paper` profile): `quick` (minutes on 2 CPU cores) and
`tiny` (seconds, for tests); any field can be overridden on top.

[suite choices, all fields of `LearnConfig`]
- Network input capped at `max_points` faces / vertices per mesh by farthest point sampling
  (`subsample="fps"`, seeded start; or "random"); predictions go back to every face / vertex
  by nearest neighbour. Targets on the subset: heat-map values at the kept points; binary
  targets max-pooled over each kept point's nearest-neighbour cell (so a GT vertex dropped by
  the subsampling still marks its nearest kept point).
- FPS starts at `fps_start` (index 0) at train and predict time alike: the plan is cached per
  mesh, so a random start would add no variety across epochs, only a train / test mismatch
  of the sampling hierarchy.
- The subset and its level plan (FPS, kNN, L~, interpolation indices) are computed once per
  training mesh and cached for the whole fit; augmentation (random rotation `aug_rotation`,
  uniform scaling `aug_scale`, clipped Gaussian jitter `aug_jitter`) moves the coordinates
  only, so it leaves the plan valid (kNN and L~ are rotation and scale invariant; the jitter
  is small compared to the point spacing).
- Batches concatenate meshes (Point Transformer's offset format); losses are per-mesh means
  averaged over the batch.
- Validation: `validation` when given, else a seeded `val_fraction` of train; the checkpoint
  with the best validation loss (train loss when there is no validation set) is kept and used.
- Determinism: every epoch reseeds numpy (order, augmentation) and torch (dropout) from
  (seed, epoch), so a resumed run repeats an uninterrupted one exactly.
- After training, the kept (best) weights get "precise BN" statistics (`bn_recalibrate`):
  one forward pass over the unaugmented training meshes replaces the lagging EMA statistics.
- The mean-reduced region loss is scaled by `loss_scale` = 10 (`REGION_LOSS_SCALE`).
- Checkpoints: `workdir/last.pt` after every epoch (model, optimizer, epoch, best loss, config,
  digest of the training data), `workdir/best.pt` (model, epoch, loss, config); `fit` on a
  workdir holding last.pt resumes after its epoch (same config but `epochs`, same data, else
  ValueError), `workdir/train_log.csv` gets one row per epoch.
- Threads: `num_threads` (quick and tiny: 1) is set for fit / predict and restored after.
"""
from __future__ import annotations

import copy
import csv
import hashlib
import os
import time
from collections import OrderedDict
from contextlib import contextmanager
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any, ClassVar, Sequence

import numpy as np
import torch
from scipy.spatial import cKDTree

from geometry.affinity import AffinityParams
from geometry.mesh import Mesh
from methods.learning import features as feats
from methods.learning.losses import per_point_bce, region_aware_loss
from methods.learning.ops import build_level_plan, collate_plans, farthest_point_sample

MODELS = ("schellingformer", "pointnet2", "dgcnn")
LOSSES = ("region", "bce")


@dataclass(frozen=True)
class LearnConfig:
    """Every parameter of a learned method: data, model, loss, optimisation, augmentation."""

    model: str = "schellingformer"  # schellingformer | pointnet2 | dgcnn
    loss: str = "region"  # region (region-aware on the GT heat map) | bce (per-point, binary GT)
    profile: str = "paper"
    seed: int = 0
    device: str = "auto"  # auto: CUDA when available, else CPU
    # --- data
    features: str = "xyz+gauss+gaussdiff"  # SchellingFormer tokens: xyz | xyz+gauss | xyz+gauss+gaussdiff
    curv_squash: str = "log1p"  # log1p | clip | none (see methods.learning.features)
    use_normals: bool = True  # PointNet++ / DGCNN: xyz + unit vertex normals
    max_points: int = 16384  # network input cap (faces for SchellingFormer, vertices otherwise)
    subsample: str = "fps"  # fps | random
    fps_start: int = 0  # FPS start index (input subset and every level), same at train and predict time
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
    dgcnn_emb: int = 1024
    width: float = 1.0  # channel multiplier of PointNet++ / DGCNN
    dropout: float = 0.5  # before the last layer of PointNet++ / DGCNN (reference value)
    # --- loss
    tau: float = 0.015
    lam: float = 0.1
    loss_reduction: str = "mean"  # mean (sum / n per mesh) | sum
    loss_scale: float = 1.0  # constant factor on the training loss (logged losses include it);
    # resolve_config makes it REGION_LOSS_SCALE for the region loss unless given
    pos_weight: float = 10.0  # bce
    bce_dilate: int = 1  # bce: GT vertices dilated by this many edge rings
    # --- optimisation
    epochs: int = 80
    batch_size: int = 8
    lr: float = 0.05
    momentum: float = 0.9
    weight_decay: float = 1e-4
    lr_milestones: tuple = (0.6, 0.8)
    lr_gamma: float = 0.1
    grad_clip: float | None = None  # max global grad norm, None: off
    bn_recalibrate: bool = True  # recompute BatchNorm statistics of the kept weights ("precise BN")
    val_fraction: float = 0.1
    # --- augmentation (training only)
    augment: bool = True
    aug_rotation: str = "so3"  # so3 | z | none
    aug_scale: tuple = (0.8, 1.2)
    aug_jitter: float = 0.005
    aug_jitter_clip: float = 0.02
    # --- runtime (not part of the result)
    progress: bool = True
    num_threads: int | None = None  # torch intra-op threads during fit / predict (None: torch's default)

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


# [suite choice] The region-aware loss is reduced per mesh by a mean (sum / n), which makes it
# about 100x smaller than the per-point BCE; x10 brought SchellingFormer (quick profile, 306
# synthetic training meshes) from validation loss 0.0074 to 0.0062 and heat-map CC on held-out
# meshes from 0.47 to 0.54. Applied to every region-loss method unless loss_scale is overridden.
REGION_LOSS_SCALE = 10.0

_RUNTIME_FIELDS = {"epochs", "progress", "device", "num_threads"}

PROFILES: dict[str, dict[str, dict[str, Any]]] = {
    # the base config is the paper scale
    # DGCNN: clip the global gradient norm at 2 (dgcnn-sphm diverged in its first epoch at
    # lr 0.05 with the x10 region loss; clipped, it trains and reaches a better fit)
    "paper": {"common": {}, "dgcnn": {"grad_clip": 2.0}},
    "quick": {
        # ~340 meshes of 1k-8k faces in about 4 minutes per method on 2 CPU cores; one torch
        # thread, because two threads on two shared cores were up to 10x slower (oversubscription)
        "common": {"epochs": 6, "max_points": 2048, "batch_size": 4, "num_threads": 1},
        "schellingformer": {"planes": (16, 32, 64, 128, 256), "blocks": (1, 2, 2, 2, 1),
                            "dec_blocks": (1, 1, 1, 1, 1)},
        "pointnet2": {"width": 0.5, "epochs": 10},  # ~11 s per epoch: more epochs fit the budget
        "dgcnn": {"width": 0.5, "dgcnn_emb": 256, "max_points": 1024, "epochs": 5,  # ~30-40 s per epoch
                  "grad_clip": 2.0},
    },
    "tiny": {
        "common": {"num_threads": 1, "epochs": 2, "max_points": 192, "batch_size": 2, "progress": False, "val_fraction": 0.0},
        "schellingformer": {"planes": (8, 16, 16, 32, 32), "nsample": (8, 8, 8, 8, 8), "blocks": (1, 2, 1, 1, 2),
                            "dec_blocks": (1, 1, 0, 0, 1), "share_planes": 4},
        "pointnet2": {"width": 0.25, "pn2_nsample": 8},
        "dgcnn": {"width": 0.25, "dgcnn_emb": 64, "dgcnn_k": 8},
    },
}


def resolve_config(model: str, loss: str, profile: str = "quick", **overrides) -> LearnConfig:
    """Base config <- profile overrides (common, then per model) <- user overrides."""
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
    values = {**PROFILES[profile]["common"], **PROFILES[profile].get(model, {}), **overrides}
    if loss == "region" and "loss_scale" not in values:
        values["loss_scale"] = REGION_LOSS_SCALE
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
    cfg = LearnConfig(model=model, loss=loss, profile=profile, **{k: v for k, v in values.items()
                                                                   if k not in ("model", "loss", "profile")})
    feats.n_curvature_channels(cfg.features)
    if cfg.curv_squash not in feats.SQUASH:
        raise ValueError(f"unknown curv_squash {cfg.curv_squash!r}")
    if cfg.subsample not in ("fps", "random"):
        raise ValueError(f"unknown subsample {cfg.subsample!r}; choose 'fps' or 'random'")
    if cfg.aug_rotation not in ("so3", "z", "none"):
        raise ValueError(f"unknown aug_rotation {cfg.aug_rotation!r}")
    return cfg


def config_from_dict(values: dict[str, Any]) -> LearnConfig:
    known = {f.name for f in fields(LearnConfig)}
    return LearnConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items() if k in known})


def show_progress(cfg: LearnConfig) -> bool:
    """Bars when asked for and stderr is a terminal (SCHELLING_PROGRESS=1/0 forces on/off),
    the same rule as the harness, so logs of CI or nohup runs stay readable."""
    import os
    import sys

    forced = os.environ.get("SCHELLING_PROGRESS")
    if not cfg.progress or forced == "0":
        return False
    return forced == "1" or sys.stderr.isatty()


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


# ----------------------------------------------------------------------------- data


def domain(cfg: LearnConfig) -> str:
    return "face" if cfg.model == "schellingformer" else "vertex"


def in_channels(cfg: LearnConfig) -> int:
    if cfg.model == "schellingformer":
        return 3 + feats.n_curvature_channels(cfg.features)
    return 3 + (3 if cfg.use_normals else 0)


def _plan(cfg: LearnConfig, points: np.ndarray, fps_start: int) -> list[dict]:
    if cfg.model == "schellingformer":
        return build_level_plan(points, strides=cfg.strides, nsample=cfg.nsample, laplacian=cfg.laplacian,
                                affinity=AffinityParams(sigma=cfg.affinity_sigma, eps=cfg.affinity_eps,
                                                        delta=cfg.affinity_delta), fps_start=fps_start)
    if cfg.model == "pointnet2":
        n = cfg.pn2_n_sa + 1
        return build_level_plan(points, strides=(1,) + (cfg.pn2_stride,) * cfg.pn2_n_sa,
                                nsample=(1,) + (cfg.pn2_nsample,) * cfg.pn2_n_sa, self_neighbours=False,
                                radii=(0.0,) + tuple(cfg.pn2_radii[:n - 1]), fps_start=fps_start)
    return build_level_plan(points, strides=(1,), nsample=(cfg.dgcnn_k,), fps_start=fps_start)


def vertex_target(cfg: LearnConfig, mesh: Mesh, gt_points: np.ndarray, gt_heatmap: np.ndarray | None) -> np.ndarray:
    if cfg.loss == "bce":
        return feats.binary_vertex_targets(mesh, gt_points, cfg.bce_dilate)
    if gt_heatmap is not None:
        return np.asarray(gt_heatmap, np.float64)
    from shapes.heatmap import HeatmapParams, heatmap_from_points

    points = np.asarray(gt_points, np.int64)
    key = (mesh.content_hash, points.tobytes(), cfg.heat_style, float(cfg.heat_sigma_factor))
    hit = _HEAT_CACHE.get(key)
    if hit is None:
        hit = heatmap_from_points(mesh, points, params=HeatmapParams(cfg.heat_style, cfg.heat_sigma_factor))
        hit.setflags(write=False)
        _HEAT_CACHE[key] = hit
        while len(_HEAT_CACHE) > _HEAT_CACHE_SIZE:
            _HEAT_CACHE.popitem(last=False)
    return hit


# Built heat maps by (geometry, points, params): several methods fitted in one process on the
# same split (schellingformer, pointnet2-sphm, dgcnn-sphm) compute each geodesic map once.
_HEAT_CACHE: "OrderedDict[tuple, np.ndarray]" = OrderedDict()
_HEAT_CACHE_SIZE = 4096


@contextmanager
def _threads(n: int | None):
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


def prepare(cfg: LearnConfig, mesh: Mesh, *, target_vertex: np.ndarray | None = None, fps_start: int = 0,
            rng: np.random.Generator | None = None) -> dict:
    """Tokens, subset, level plan and (optionally) targets of one mesh.

    Returns a dict: pos (n, 3) float32, extra (n, c) float32, extra_is_vector, plan,
    nn_full (M,) index of the kept point nearest to every face / vertex, target (n,) float32
    when `target_vertex` is given.
    """
    if domain(cfg) == "face":
        positions, extra = feats.face_tokens(mesh, cfg.features, cfg.curv_squash)
        vector = False
    else:
        positions, extra = feats.vertex_tokens(mesh, cfg.use_normals)
        vector = cfg.use_normals
    m = len(positions)
    if m > cfg.max_points:
        if cfg.subsample == "fps":
            keep = np.sort(farthest_point_sample(positions, cfg.max_points, start=fps_start % m).numpy())
        else:  # seeded by the config seed and the geometry: identical at train and predict time
            seed = int(mesh.content_hash[:8], 16) ^ cfg.seed
            keep = np.sort((rng or np.random.default_rng(seed)).choice(m, cfg.max_points, replace=False))
        nn_full = cKDTree(positions[keep]).query(positions, k=1, workers=-1)[1].astype(np.int64)
    else:
        keep = np.arange(m)
        nn_full = keep.copy()
    pos = positions[keep]
    out = {"pos": pos.astype(np.float32), "extra": extra[keep].astype(np.float32), "extra_is_vector": vector,
           "plan": _plan(cfg, pos, fps_start), "nn_full": nn_full}
    if target_vertex is not None:
        full = feats.face_targets(mesh, target_vertex) if domain(cfg) == "face" else np.asarray(target_vertex)
        if cfg.loss == "bce":
            pooled = np.zeros(len(keep))
            np.maximum.at(pooled, nn_full, full)
            target = np.maximum(pooled, full[keep])
        else:
            target = full[keep]
        out["target"] = target.astype(np.float32)
    return out


def _rotation(rng: np.random.Generator, mode: str) -> np.ndarray:
    if mode == "none":
        return np.eye(3)
    if mode == "z":
        a = rng.uniform(0, 2 * np.pi)
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def make_batch(cfg: LearnConfig, items: Sequence[dict], device: torch.device,
               rng: np.random.Generator | None = None) -> dict:
    """Collate prepared meshes; augment coordinates when `rng` is given."""
    levels, offsets = collate_plans([it["plan"] for it in items])
    pos_parts, extra_parts = [], []
    for it in items:
        pos, extra = it["pos"].astype(np.float64), it["extra"].astype(np.float64)
        if rng is not None and cfg.augment:
            rot = _rotation(rng, cfg.aug_rotation)
            scale = rng.uniform(*cfg.aug_scale)
            jitter = np.clip(rng.normal(scale=cfg.aug_jitter, size=pos.shape), -cfg.aug_jitter_clip,
                             cfg.aug_jitter_clip) if cfg.aug_jitter > 0 else 0.0
            pos = pos @ rot.T * scale + jitter
            if it["extra_is_vector"]:
                extra = extra @ rot.T
        pos_parts.append(pos)
        extra_parts.append(extra)
    p0 = torch.from_numpy(np.concatenate(pos_parts).astype(np.float32)).to(device)
    extra = torch.from_numpy(np.concatenate(extra_parts).astype(np.float32)).to(device)
    for lv in levels:
        for key in list(lv):
            lv[key] = lv[key].to(device)
        lv["p"] = p0.index_select(0, lv["orig"])
    batch = {"levels": levels, "offsets": offsets, "x": torch.cat([p0, extra], 1), "extra": extra}
    if all("target" in it for it in items):
        batch["target"] = torch.from_numpy(np.concatenate([it["target"] for it in items])).to(device)
    return batch


# ----------------------------------------------------------------------------- model and loss


def build_model(cfg: LearnConfig) -> torch.nn.Module:
    if cfg.model == "schellingformer":
        from methods.learning.schellingformer import SchellingFormerNet

        return SchellingFormerNet(in_channels(cfg), planes=cfg.planes, strides=cfg.strides, blocks=cfg.blocks,
                                  dec_blocks=cfg.dec_blocks, share_planes=cfg.share_planes,
                                  laplacian=cfg.laplacian)
    if cfg.model == "pointnet2":
        from methods.learning.pointnet2 import PointNet2Net

        return PointNet2Net(in_channels(cfg) - 3, n_sa=cfg.pn2_n_sa, width=cfg.width, dropout=cfg.dropout)
    from methods.learning.dgcnn import DGCNNNet

    return DGCNNNet(in_channels(cfg), k=cfg.dgcnn_k, emb=cfg.dgcnn_emb, width=cfg.width, dropout=cfg.dropout)


def compute_loss(cfg: LearnConfig, output: torch.Tensor, batch: dict) -> torch.Tensor:
    offsets = batch["offsets"][0]
    if cfg.loss == "region":
        loss = region_aware_loss(output, batch["target"], tau=cfg.tau, lam=cfg.lam,
                                 reduction=cfg.loss_reduction, offsets=offsets)
    else:
        loss = per_point_bce(output, batch["target"], pos_weight=cfg.pos_weight, offsets=offsets)
    return loss * cfg.loss_scale if cfg.loss_scale != 1.0 else loss


def lr_at(cfg: LearnConfig, epoch: int) -> float:
    """Learning rate of a 0-based epoch: x lr_gamma at every milestone int(f * epochs) passed."""
    passed = sum(epoch >= int(f * cfg.epochs) for f in cfg.lr_milestones)
    return cfg.lr * cfg.lr_gamma ** passed


@torch.no_grad()
def predict_mesh(cfg: LearnConfig, model: torch.nn.Module, mesh: Mesh, device: torch.device | None = None) -> np.ndarray:
    """(V,) float64 saliency in [0, 1]: network on the subset, nearest neighbour to every face /
    vertex, (faces: min-max, one-ring mean to vertices), min-max over the mesh."""
    device = device or next(model.parameters()).device
    item = prepare(cfg, mesh, fps_start=cfg.fps_start)
    model.eval()
    out = model(make_batch(cfg, [item], device))
    if cfg.loss == "bce":
        out = torch.sigmoid(out)
    values = out.double().cpu().numpy()[item["nn_full"]]
    if domain(cfg) == "face":
        values = mesh.faces_to_vertices(_minmax(values))
    return _minmax(np.nan_to_num(values, nan=0.0, posinf=0.0, neginf=0.0))


def _minmax(values: np.ndarray) -> np.ndarray:
    lo, hi = float(values.min()), float(values.max())
    return (values - lo) / (hi - lo) if hi > lo else np.zeros_like(values)


# ----------------------------------------------------------------------------- training


def _compatible(saved: dict, cfg: LearnConfig) -> list[str]:
    now = cfg.to_dict()
    return sorted(k for k in now if k not in _RUNTIME_FIELDS and saved.get(k) != now[k])


def _data_digest(samples) -> str:
    h = hashlib.sha256()
    for s in samples:
        h.update(s.mesh.content_hash.encode())
        h.update(np.asarray(s.gt_points, np.int64).tobytes())
    return h.hexdigest()


def _atomic_save(obj, path: Path) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def split_validation(train: Sequence, seed: int, fraction: float) -> tuple[list, list]:
    train = list(train)
    if fraction <= 0 or len(train) < 2:
        return train, []
    n_val = min(len(train) - 1, max(1, int(round(fraction * len(train)))))
    order = np.random.default_rng([seed, 7919]).permutation(len(train))
    val_idx = set(order[:n_val].tolist())
    return [s for i, s in enumerate(train) if i not in val_idx], [train[i] for i in sorted(val_idx)]


def prepare_samples(cfg: LearnConfig, samples: Sequence, seed: int, desc: str = "prepare") -> list[dict]:
    from tqdm import tqdm

    out = []
    for i, s in enumerate(tqdm(samples, desc=desc, disable=not show_progress(cfg), leave=False)):
        target = vertex_target(cfg, s.mesh, s.gt_points, s.gt_heatmap)
        out.append(prepare(cfg, s.mesh, target_vertex=target, fps_start=cfg.fps_start))
    return out


@torch.no_grad()
def evaluate(cfg: LearnConfig, model: torch.nn.Module, items: Sequence[dict], device) -> float:
    model.eval()
    total, count = 0.0, 0
    for start in range(0, len(items), cfg.batch_size):
        chunk = items[start:start + cfg.batch_size]
        batch = make_batch(cfg, chunk, device)
        total += float(compute_loss(cfg, model(batch), batch)) * len(chunk)
        count += len(chunk)
    return total / max(count, 1)


LOG_FIELDS = ("epoch", "train_loss", "val_loss", "lr", "seconds")


def train_model(cfg: LearnConfig, train: Sequence, validation: Sequence = (), workdir: Path | None = None,
                name: str = "") -> tuple[torch.nn.Module, dict]:
    """Fit a model; returns (model with the best weights, summary dict)."""
    with _threads(cfg.num_threads):
        return _train_model(cfg, train, validation, workdir, name)


def _train_model(cfg, train, validation, workdir, name):
    from tqdm import tqdm

    device = pick_device(cfg.device)
    seed = cfg.seed
    if len(validation):
        train_set, val_set = list(train), list(validation)
    else:
        train_set, val_set = split_validation(train, seed, cfg.val_fraction)
    if not train_set:
        raise ValueError("no training samples")
    digest = _data_digest(train_set + val_set)
    torch.manual_seed(seed)
    np.random.seed(seed % (2 ** 32))
    model = build_model(cfg).to(device)
    optimizer = torch.optim.SGD(model.parameters(), lr=cfg.lr, momentum=cfg.momentum, weight_decay=cfg.weight_decay)
    start_epoch, best_loss, best_epoch, best_state, finished = 0, float("inf"), -1, None, False
    workdir = Path(workdir) if workdir is not None else None
    if workdir is not None:
        workdir.mkdir(parents=True, exist_ok=True)
        last = workdir / "last.pt"
        if last.exists():
            ck = torch.load(last, map_location=device, weights_only=True)
            diff = _compatible(ck["config"], cfg)
            if diff:
                raise ValueError(f"{last} was trained with another config (fields {diff}); use a fresh workdir")
            if ck.get("data") != digest:
                raise ValueError(f"{last} was trained on other data; use a fresh workdir")
            model.load_state_dict(ck["model"])
            optimizer.load_state_dict(ck["optimizer"])
            start_epoch, best_loss, best_epoch = int(ck["epoch"]), float(ck["best_loss"]), int(ck["best_epoch"])
            best_path = workdir / "best.pt"
            if best_path.exists():
                best_ck = torch.load(best_path, map_location=device, weights_only=True)
                best_state = best_ck["model"]
                finished = bool(best_ck.get("bn_recalibrated")) or not cfg.bn_recalibrate
            _truncate_log(workdir / "train_log.csv", start_epoch)
    summary = {"resumed_from_epoch": start_epoch, "n_train": len(train_set), "n_val": len(val_set)}
    if start_epoch >= cfg.epochs and best_state is not None and finished:
        model.load_state_dict(best_state)
        return model, {**summary, "best_epoch": best_epoch, "best_loss": best_loss}
    t0 = time.perf_counter()
    train_items = prepare_samples(cfg, train_set, seed, f"{name} prepare train")
    val_items = prepare_samples(cfg, val_set, seed + 1, f"{name} prepare val")
    summary["prepare_seconds"] = time.perf_counter() - t0
    n_batches = (len(train_items) + cfg.batch_size - 1) // cfg.batch_size
    for epoch in range(start_epoch, cfg.epochs):
        t_epoch = time.perf_counter()
        lr = lr_at(cfg, epoch)
        for group in optimizer.param_groups:
            group["lr"] = lr
        rng = np.random.default_rng([seed, epoch, 1])
        torch.manual_seed(seed * 1_000_003 + epoch)
        order = rng.permutation(len(train_items))
        model.train()
        running, seen = 0.0, 0
        bar = tqdm(range(n_batches), desc=f"{name} epoch {epoch + 1}/{cfg.epochs}", disable=not show_progress(cfg),
                   leave=False)
        for b in bar:
            chunk = [train_items[i] for i in order[b * cfg.batch_size:(b + 1) * cfg.batch_size]]
            batch = make_batch(cfg, chunk, device, rng)
            loss = compute_loss(cfg, model(batch), batch)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.grad_clip:
                torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
            optimizer.step()
            running += float(loss.detach()) * len(chunk)
            seen += len(chunk)
            bar.set_postfix(loss=f"{running / seen:.5f}")
        bar.close()
        train_loss = running / max(seen, 1)
        val_loss = evaluate(cfg, model, val_items, device) if val_items else float("nan")
        if not np.isfinite(train_loss):
            raise FloatingPointError(f"{name}: training loss diverged at epoch {epoch + 1} (lr {lr})")
        select = val_loss if val_items else train_loss
        if select < best_loss or best_state is None:
            best_loss, best_epoch = float(select), epoch + 1
            best_state = copy.deepcopy(model.state_dict())
            if workdir is not None:
                _atomic_save({"config": cfg.to_dict(), "epoch": epoch + 1, "model": best_state,
                              "loss": best_loss}, workdir / "best.pt")
        seconds = time.perf_counter() - t_epoch
        if workdir is not None:
            _append_log(workdir / "train_log.csv", [epoch + 1, train_loss, val_loss, lr, seconds])
            _atomic_save({"config": cfg.to_dict(), "epoch": epoch + 1, "model": model.state_dict(),
                          "optimizer": optimizer.state_dict(), "best_loss": best_loss, "best_epoch": best_epoch,
                          "data": digest}, workdir / "last.pt")
        summary.setdefault("epochs", []).append({"epoch": epoch + 1, "train_loss": train_loss,
                                                 "val_loss": val_loss, "lr": lr, "seconds": seconds})
    model.load_state_dict(best_state)
    if cfg.bn_recalibrate:
        t_bn = time.perf_counter()
        recalibrate_batchnorm(cfg, model, train_items, device)
        summary["bn_recalibrate_seconds"] = time.perf_counter() - t_bn
        if workdir is not None:
            _atomic_save({"config": cfg.to_dict(), "epoch": best_epoch, "model": model.state_dict(),
                          "loss": best_loss, "bn_recalibrated": True}, workdir / "best.pt")
    summary.update(best_epoch=best_epoch, best_loss=best_loss)
    return model, summary


@torch.no_grad()
def recalibrate_batchnorm(cfg: LearnConfig, model: torch.nn.Module, items: Sequence[dict], device) -> None:
    """"Precise BN": replace every BatchNorm's running mean / variance by their average over
    one pass of the (unaugmented) training meshes with the final weights.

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
    for start in range(0, len(items), cfg.batch_size):
        model(make_batch(cfg, items[start:start + cfg.batch_size], device))
    for bn, momentum in zip(bns, momenta):
        bn.momentum = momentum
    model.eval()


def _append_log(path: Path, row: list) -> None:
    new = not path.exists()
    with path.open("a", newline="") as fh:
        writer = csv.writer(fh)
        if new:
            writer.writerow(LOG_FIELDS)
        writer.writerow([row[0], *(f"{v:.6g}" for v in row[1:])])


def _truncate_log(path: Path, last_epoch: int) -> None:
    """Drop rows of epochs after the last checkpointed one (a kill between log and checkpoint)."""
    if not path.exists():
        return
    with path.open() as fh:
        rows = list(csv.reader(fh))
    kept = [rows[0]] + [r for r in rows[1:] if r and int(r[0]) <= last_epoch]
    if len(kept) != len(rows):
        with path.open("w", newline="") as fh:
            csv.writer(fh).writerows(kept)


# ----------------------------------------------------------------------------- method wrapper


class LearnedMethod:
    """Shared implementation of the registry's learned methods (see `methods.base.Method`)."""

    name: ClassVar[str] = ""
    needs_training: ClassVar[bool] = True
    model_kind: ClassVar[str] = ""
    loss_kind: ClassVar[str] = ""

    def __init__(self, *, profile: str = "quick", device: str = "auto", seed: int = 0, **overrides) -> None:
        self._cfg = resolve_config(self.model_kind, self.loss_kind, profile, device=device, seed=seed, **overrides)
        self._model: torch.nn.Module | None = None
        self.training_summary: dict | None = None

    def config(self) -> dict[str, Any]:
        return {"method": self.name, **self._cfg.to_dict()}

    def fit(self, train: Sequence, *, seed: int, workdir: Path | None = None, validation: Sequence = ()) -> None:
        self._cfg = replace(self._cfg, seed=int(seed))
        self._model, self.training_summary = train_model(self._cfg, train, validation, workdir, name=self.name)

    def predict(self, mesh: Mesh) -> np.ndarray:
        if self._model is None:
            raise RuntimeError(f"{self.name}: call fit() or load() before predict()")
        with _threads(self._cfg.num_threads):
            return predict_mesh(self._cfg, self._model, mesh)

    def save(self, path) -> None:
        if self._model is None:
            raise RuntimeError(f"{self.name}: nothing to save, call fit() first")
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        _atomic_save({"method": self.name, "config": self._cfg.to_dict(),
                      "model": {k: v.detach().cpu() for k, v in self._model.state_dict().items()}}, path)

    @classmethod
    def load(cls, path, *, device: str = "auto") -> "LearnedMethod":
        """A ready-to-predict method from `save()`'s file or a trainer checkpoint (best.pt / last.pt)."""
        ck = torch.load(Path(path), map_location="cpu", weights_only=True)
        cfg = replace(config_from_dict(ck["config"]), device=device)
        if (cfg.model, cfg.loss) != (cls.model_kind, cls.loss_kind):
            raise ValueError(f"{path} holds a {cfg.model}/{cfg.loss} model, not {cls.name}")
        method = cls.__new__(cls)
        method._cfg = cfg
        method.training_summary = None
        model = build_model(cfg)
        model.load_state_dict(ck["model"])
        method._model = model.to(pick_device(device)).eval()
        return method

    def __repr__(self) -> str:
        return f"{type(self).__name__}(profile={self._cfg.profile!r})"
