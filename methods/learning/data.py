"""Data of the learned methods: per-mesh tokens, subset, level plan and targets, and batching.

[suite choices, fields of `LearnConfig`]
- Network input capped at `max_points` faces / vertices per mesh by farthest point sampling
  (`subsample="fps"`, seeded start; or "random"); predictions go back to every face / vertex
  by the networks' own upsampling, 3-NN inverse-distance interpolation from the kept points
  (power 2 for PointNet++, as its feature propagation; power 1 otherwise, as Point
  Transformer's). Targets on the subset: heat-map values at the kept points; binary
  targets max-pooled over each kept point's nearest-neighbour cell (so a GT vertex dropped by
  the subsampling still marks its nearest kept point).
- FPS starts at `fps_start` (index 0) at train and predict time alike: the plan is cached per
  mesh, so a random start would add no variety across epochs, only a train / test mismatch
  of the sampling hierarchy.
- The subset and its level plan (FPS, kNN, L~, interpolation indices) are computed once per
  training mesh and cached for the whole fit; augmentation (random rotation `aug_rotation`,
  uniform scaling `aug_scale`, clipped Gaussian jitter `aug_jitter`) moves the coordinates
  (and rotates normals) only, so it leaves the plan valid (kNN and L~ are rotation and scale
  invariant; the jitter is small compared to the point spacing).
- Batches concatenate meshes (Point Transformer's offset format).
"""
from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence

import numpy as np
import torch

from geometry.affinity import AffinityParams
from geometry.mesh import Mesh
from methods.learning import features as feats
from methods.learning.config import LearnConfig, domain, show_progress
from methods.learning.losses import region_tau
from methods.learning.meshcnn_data import meshcnn_batch, prepare_meshcnn
from methods.learning.ops import build_level_plan, collate_plans, farthest_point_sample, three_nn_weights
from shapes.sample_record import unloaded

# Built heat maps by (geometry, points, params): several methods fitted in one process on the
# same split (schellingformer, pointnet2-sphm, dgcnn-sphm) compute each geodesic map once.
_HEAT_CACHE: OrderedDict[tuple, np.ndarray] = OrderedDict()
_HEAT_CACHE_SIZE = 4096


def level_plan(cfg: LearnConfig, points: np.ndarray, fps_start: int) -> list[dict]:
    """The model's precomputed neighbourhoods over (n, 3) input points (`ops.build_level_plan`)."""
    if cfg.model == "schellingformer":
        return build_level_plan(points, strides=cfg.strides, nsample=cfg.nsample, laplacian=cfg.laplacian,
                                affinity=AffinityParams(sigma=cfg.affinity_sigma, eps=cfg.affinity_eps,
                                                        delta=cfg.affinity_delta), fps_start=fps_start,
                                interp_power=1.0)  # Point Transformer: 1/d
    if cfg.model == "pointnet2":
        n = cfg.pn2_n_sa + 1
        return build_level_plan(points, strides=(1,) + (cfg.pn2_stride,) * cfg.pn2_n_sa,
                                nsample=(1,) + (cfg.pn2_nsample,) * cfg.pn2_n_sa, self_neighbours=False,
                                radii=(0.0,) + tuple(cfg.pn2_radii[:n - 1]), fps_start=fps_start,
                                interp_power=2.0)  # PointNet++ feature propagation: 1/d^2
    return build_level_plan(points, strides=(1,), nsample=(cfg.dgcnn_k,), fps_start=fps_start)


def shipped_heatmap(cfg: LearnConfig, sample) -> np.ndarray | None:
    """The dataset's heat map (V,) of a sample when `cfg.heat_source` trains on it, else None."""
    return sample.gt_heatmap if cfg.heat_source == "dataset" else None


def vertex_target(cfg: LearnConfig, mesh: Mesh, gt_points: np.ndarray, gt_heatmap: np.ndarray | None) -> np.ndarray:
    """(V,) training target: binary GT (dilated) for the BCE loss, else the GT heat map
    (gt_heatmap, see `shipped_heatmap`, or one built from the points when it is None)."""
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


def tokens(cfg: LearnConfig, mesh: Mesh) -> tuple[np.ndarray, np.ndarray, int | None]:
    """positions (M, 3), extra channels (M, c), first column of a rotating 3-vector in extra (or None)."""
    if domain(cfg) == "face":
        positions, extra = feats.face_tokens(mesh, cfg.features, cfg.curv_squash, cfg.curv_boundary)
        if not cfg.token_normals:
            return positions, extra, None
        return positions, np.concatenate([extra, feats.face_normals(mesh)], 1), extra.shape[1]
    positions, extra = feats.vertex_tokens(mesh, cfg.use_normals)
    return positions, extra, (0 if cfg.use_normals else None)


def interpolation_power(cfg: LearnConfig) -> float:
    """Exponent of the inverse-distance weights from the kept points back to every point."""
    return 2.0 if cfg.model == "pointnet2" else 1.0


def prepare(cfg: LearnConfig, mesh: Mesh, *, target_vertex: np.ndarray | None = None, fps_start: int = 0,
            rng: np.random.Generator | None = None, region_threshold: float | None = None) -> dict:
    """Tokens, subset, level plan and (optionally) targets of one mesh.

    Returns a dict: pos (n, 3) float32, extra (n, c) float32, vector_col (first column of the
    normal in extra, or None), plan, nn_full (M,) index of the kept point nearest to every
    face / vertex, up_idx / up_w (M, 3) its 3-NN interpolation from the kept points, target
    (n,) float32 when `target_vertex` is given, and in_region (n,) bool (target above
    `region_threshold`) when that is given too. MeshCNN's items hold its edge mesh instead of a
    point subset and plan (`meshcnn_data.prepare_meshcnn`).
    """
    if cfg.model == "meshcnn":
        return prepare_meshcnn(cfg, mesh, target_vertex=target_vertex, region_threshold=region_threshold)
    positions, extra, vector_col = tokens(cfg, mesh)
    m = len(positions)
    if m > cfg.max_points:
        if cfg.subsample == "fps":
            keep = np.sort(farthest_point_sample(positions, cfg.max_points, start=fps_start % m).numpy())
        else:  # seeded by the config seed and the geometry: identical at train and predict time
            seed = int(mesh.content_hash[:8], 16) ^ cfg.seed
            keep = np.sort((rng or np.random.default_rng(seed)).choice(m, cfg.max_points, replace=False))
        up_idx, up_w = three_nn_weights(positions[keep], positions, power=interpolation_power(cfg))
        nn_full = up_idx[:, 0].copy()
    else:
        keep = np.arange(m)
        nn_full = keep.copy()
        up_idx = np.repeat(keep[:, None], 3, axis=1)
        up_w = np.tile(np.array([1.0, 0.0, 0.0], np.float32), (m, 1))
    pos = positions[keep]
    out = {"pos": pos.astype(np.float32), "extra": extra[keep].astype(np.float32), "vector_col": vector_col,
           "plan": level_plan(cfg, pos, fps_start), "nn_full": nn_full, "up_idx": up_idx, "up_w": up_w}
    if target_vertex is not None:
        full = feats.face_targets(mesh, target_vertex) if domain(cfg) == "face" else np.asarray(target_vertex)
        if cfg.loss == "bce":
            pooled = np.zeros(len(keep))
            np.maximum.at(pooled, nn_full, full)
            target = np.maximum(pooled, full[keep])
        else:
            target = full[keep]
        out["target"] = target.astype(np.float32)
        if region_threshold is not None:
            out["in_region"] = target > region_threshold
    return out


def sample_region_threshold(cfg: LearnConfig, sample) -> float:
    """The region loss's threshold for a sample's heat map: tau as is on a map the dataset
    ships, tau moved to the suite's map width on a map made here (`losses.region_tau`)."""
    made_here = shipped_heatmap(cfg, sample) is None
    return region_tau(cfg.tau, cfg.heat_sigma_factor if made_here else None, cfg.tau_reference_sigma)


# LearnConfig fields that `prepare_samples` never reads (the optimizer, its budget and the loss's
# weighting): trainings that differ only in them share their prepared meshes within a process
# (`bench calibrate`'s cells). The seed is read only by random subsampling.
NOT_PREPARED_FIELDS = frozenset({"lr", "optimizer", "momentum", "weight_decay", "loss_scale", "loss_reduction",
                                 "pos_weight", "lam", "max_steps", "epochs", "eval_every", "grad_clip",
                                 "progress", "device", "num_threads", "tensorboard"})
_PREPARED: OrderedDict[tuple, list[dict]] = OrderedDict()
PREPARED_LISTS_KEPT = 6  # prepared sample lists kept per process (a few hundred MB at quick on 288 meshes)


def prepared_key(cfg: LearnConfig, samples: Sequence) -> tuple:
    """What `prepare_samples(cfg, samples)` depends on: the config less `NOT_PREPARED_FIELDS`
    (and less the seed under FPS) and each sample's geometry, GT points and shipped heat map.
    The samples of a `LazySamples` are read from their records, and loaded only for a heat map
    they ship and the config trains on."""
    import hashlib

    fields = {k: v for k, v in cfg.to_dict().items() if k not in NOT_PREPARED_FIELDS
              and not (k == "seed" and cfg.subsample == "fps")}
    h = hashlib.sha256(repr(sorted(fields.items())).encode())
    for s in unloaded(samples):
        h.update(s.content_hash.encode())
        h.update(np.asarray(s.gt_points, np.int64).tobytes())
        heat = shipped_heatmap(cfg, s.load()) if s.has_heatmap and cfg.heat_source == "dataset" else None
        h.update(b"-" if heat is None else np.ascontiguousarray(heat, np.float64).tobytes())
    return (h.hexdigest(), len(samples))


# The keys of a prepared item that carry a network's output back to every face / vertex of the
# mesh: (M,) and (M, 3) arrays, M the mesh's faces or vertices. Only `network.saliency_from_output`
# reads them (validation and prediction); a training step never does.
INTERPOLATION_KEYS = ("nn_full", "up_idx", "up_w")


def prepare_samples(cfg: LearnConfig, samples: Sequence, desc: str = "prepare", *,
                    interpolation: bool = True) -> list[dict]:
    """`prepare` with training targets for every sample (a progress bar on a terminal), loading
    one sample at a time from a `LazySamples` and keeping only its prepared item; the same list
    again when this process prepared it before (`prepared_key`; items are read only by the
    trainer, never written). `interpolation=False` leaves `INTERPOLATION_KEYS` out of the items
    (the training set's: what an item keeps is then bounded by `max_points`, not by its mesh)."""
    from tqdm import tqdm

    key = (*prepared_key(cfg, samples), interpolation)
    if key in _PREPARED:
        _PREPARED.move_to_end(key)
        return list(_PREPARED[key])
    out = []
    for s in tqdm(samples, desc=desc, disable=not show_progress(cfg), leave=False):
        target = vertex_target(cfg, s.mesh, s.gt_points, shipped_heatmap(cfg, s))
        threshold = sample_region_threshold(cfg, s) if cfg.loss == "region" else None
        item = prepare(cfg, s.mesh, target_vertex=target, fps_start=cfg.fps_start, region_threshold=threshold)
        out.append(item if interpolation else {k: v for k, v in item.items() if k not in INTERPOLATION_KEYS})
    _PREPARED[key] = out
    while len(_PREPARED) > PREPARED_LISTS_KEPT:
        _PREPARED.popitem(last=False)
    return list(out)


def in_region_share(items: Sequence[dict]) -> dict | None:
    """How much of the sampled points the region loss's T > tau marks: mean, min and max
    over meshes of each mesh's share (None without region targets)."""
    shares = [float(np.mean(it["in_region"])) for it in items if "in_region" in it and len(it["in_region"])]
    if not shares:
        return None
    return {"mean": float(np.mean(shares)), "min": float(np.min(shares)), "max": float(np.max(shares)),
            "n_meshes": len(shares)}


def to_device(item: dict, device: torch.device) -> dict:
    """A prepared item with its plan, tokens and target as torch tensors on `device`, moved
    once per mesh for the whole fit (an accelerator then assembles every batch itself)."""
    moved = dict(item)
    moved["plan"] = [{k: torch.from_numpy(np.ascontiguousarray(v)).to(device) for k, v in lv.items()}
                     for lv in item["plan"]]
    for key in ("pos", "extra", "target"):
        if key in item:
            moved[key] = torch.from_numpy(np.ascontiguousarray(item[key], np.float32)).to(device)
    if "in_region" in item:
        moved["in_region"] = torch.from_numpy(np.ascontiguousarray(item["in_region"])).to(device)
    return moved


def random_rotation(rng: np.random.Generator, mode: str) -> np.ndarray:
    """(3, 3) rotation: identity ("none"), about z ("z") or Haar-uniform on SO(3) ("so3")."""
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


Augmentation = tuple  # (rotation (3, 3), scale, jitter (n, 3) or 0.0) of one mesh


def draw_augmentations(cfg: LearnConfig, items: Sequence[dict], rng: np.random.Generator) -> list[Augmentation | None]:
    """The random rotation, scale and jitter of each item, drawn in item order (None: no
    augmentation). Drawn for a whole global batch, they give each mesh the same draw whichever
    rank of a data-parallel world trains on it."""
    if not cfg.augment:
        return [None] * len(items)
    out: list[Augmentation | None] = []
    for it in items:
        rot = random_rotation(rng, cfg.aug_rotation)
        scale = rng.uniform(*cfg.aug_scale)
        jitter = np.clip(rng.normal(scale=cfg.aug_jitter, size=tuple(it["pos"].shape)), -cfg.aug_jitter_clip,
                         cfg.aug_jitter_clip) if cfg.aug_jitter > 0 else 0.0
        out.append((rot, scale, jitter))
    return out


def make_batch(cfg: LearnConfig, items: Sequence[dict], device: torch.device,
               rng: np.random.Generator | None = None,
               augmentations: Sequence[Augmentation | None] | None = None) -> dict:
    """Collate prepared meshes (numpy items, or `to_device` items); augment coordinates with
    `augmentations` (one per item), or with draws from `rng` when only it is given. Numpy
    items are augmented in float64 on the host, device items in float32 on their device."""
    if augmentations is None:
        augmentations = draw_augmentations(cfg, items, rng) if rng is not None else [None] * len(items)
    if cfg.model == "meshcnn":
        return meshcnn_batch(cfg, items, device, augmentations)
    levels, offsets = collate_plans([it["plan"] for it in items])
    on_device = torch.is_tensor(items[0]["pos"])
    pos_parts, extra_parts = [], []
    for it, aug in zip(items, augmentations, strict=True):
        pos, extra = (it["pos"], it["extra"]) if on_device else (it["pos"].astype(np.float64),
                                                                  it["extra"].astype(np.float64))
        if aug is not None:
            rot, scale, jitter = aug
            col = it["vector_col"]
            if on_device:
                rot_t = torch.as_tensor(rot.T, dtype=pos.dtype, device=pos.device)
                pos = pos @ rot_t * float(scale)
                if cfg.aug_jitter > 0:
                    pos = pos + torch.as_tensor(jitter, dtype=pos.dtype, device=pos.device)
                if col is not None:
                    extra = torch.cat([extra[:, :col], extra[:, col:col + 3] @ rot_t, extra[:, col + 3:]], 1)
            else:
                pos = pos @ rot.T * scale + jitter
                if col is not None:
                    extra = extra.copy()
                    extra[:, col:col + 3] = extra[:, col:col + 3] @ rot.T
        pos_parts.append(pos)
        extra_parts.append(extra)
    if on_device:
        p0, extra = torch.cat(pos_parts).to(device), torch.cat(extra_parts).to(device)
    else:
        p0 = torch.from_numpy(np.concatenate(pos_parts).astype(np.float32)).to(device)
        extra = torch.from_numpy(np.concatenate(extra_parts).astype(np.float32)).to(device)
    for lv in levels:
        for key in list(lv):
            lv[key] = lv[key].to(device)
        lv["p"] = p0.index_select(0, lv["orig"])
    batch = {"levels": levels, "offsets": offsets, "x": torch.cat([p0, extra], 1), "extra": extra}
    if all("target" in it for it in items):
        targets = [it["target"] for it in items]
        batch["target"] = (torch.cat(targets) if on_device else torch.from_numpy(np.concatenate(targets))).to(device)
    if all("in_region" in it for it in items):
        masks = [it["in_region"] for it in items]
        batch["in_region"] = (torch.cat(masks) if on_device else torch.from_numpy(np.concatenate(masks))).to(device)
    return batch
