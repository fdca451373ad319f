"""Model construction, the training loss and mesh-level prediction of the learned methods."""
from __future__ import annotations

from typing import Any

import numpy as np
import torch

from geometry.mesh import Mesh
from methods.learning.config import LearnConfig, domain, in_channels
from methods.learning.data import make_batch, prepare
from methods.learning.losses import per_point_bce, region_aware_loss


def schellingformer_planes(cfg: LearnConfig) -> tuple[int, ...]:
    """Stage widths: `planes` x `width`, each rounded to a multiple of `share_planes` (>= 1 group)."""
    share = cfg.share_planes
    return tuple(max(share, int(round(p * cfg.width / share)) * share) for p in cfg.planes)


def meshcnn_channels(cfg: LearnConfig) -> tuple[int, ...]:
    """MeshCNN's U-Net widths: `meshcnn_channels` x `width`, each at least 4."""
    return tuple(max(4, int(round(c * cfg.width))) for c in cfg.meshcnn_channels)


# the input pipelines a plugin's own network may take (`LearnConfig.network`): those of the built-in networks
NETWORK_INPUTS = ("pointnet2", "dgcnn", "schellingformer")


def build_model(cfg: LearnConfig) -> torch.nn.Module:
    """The network of `cfg`: a plugin's own (`cfg.network`, "module:callable" called with the
    input channels and the config) or the built-in `cfg.model`."""
    if cfg.network:
        import importlib

        module_name, _, attribute = cfg.network.partition(":")
        builder: Any = importlib.import_module(module_name)
        for part in attribute.split("."):
            builder = getattr(builder, part)
        return builder(in_channels(cfg), cfg)
    if cfg.model == "schellingformer":
        from methods.learning.schellingformer import SchellingFormerNet

        return SchellingFormerNet(in_channels(cfg), planes=schellingformer_planes(cfg), strides=cfg.strides,
                                  blocks=cfg.blocks,
                                  dec_blocks=cfg.dec_blocks, share_planes=cfg.share_planes,
                                  laplacian=cfg.laplacian)
    if cfg.model == "pointnet2":
        from methods.learning.pointnet2 import PointNet2Net

        return PointNet2Net(in_channels(cfg) - 3, n_sa=cfg.pn2_n_sa, width=cfg.width, dropout=cfg.dropout)
    if cfg.model == "meshcnn":
        from methods.learning.meshcnn import MeshCNNNet

        return MeshCNNNet(meshcnn_channels(cfg), pool_fractions=cfg.meshcnn_pool, blocks=cfg.meshcnn_blocks,
                          in_channels=in_channels(cfg))
    from methods.learning.dgcnn import DGCNNNet

    return DGCNNNet(in_channels(cfg), k=cfg.dgcnn_k, emb=cfg.dgcnn_emb, width=cfg.width, dropout=cfg.dropout)


def compute_loss(cfg: LearnConfig, output: torch.Tensor, batch: dict) -> torch.Tensor:
    """Scalar training loss of a batch: per-mesh losses averaged over its meshes, x loss_scale."""
    offsets = batch["offsets"][0]
    if cfg.loss == "region":
        loss = region_aware_loss(output, batch["target"], tau=cfg.tau, lam=cfg.lam,
                                 reduction=cfg.loss_reduction, offsets=offsets, in_region=batch.get("in_region"))
    else:
        loss = per_point_bce(output, batch["target"], pos_weight=cfg.pos_weight, offsets=offsets)
    return loss * cfg.loss_scale if cfg.loss_scale != 1.0 else loss


@torch.no_grad()
def predict_prepared(cfg: LearnConfig, model: torch.nn.Module, mesh: Mesh, item: dict,
                     device: torch.device | None = None) -> np.ndarray:
    """(V,) float64 saliency in [0, 1] of a mesh from its `prepare`d item (`saliency_from_output`
    of the network's output on it, in eval mode).

    Raises FloatingPointError naming the mesh when the network outputs NaN or inf."""
    device = device or next(model.parameters()).device
    model.eval()
    return saliency_from_output(cfg, mesh, item, model(make_batch(cfg, [item], device)))


def saliency_from_output(cfg: LearnConfig, mesh: Mesh, item: dict, output: torch.Tensor) -> np.ndarray:
    """(V,) float64 saliency in [0, 1] from the network's (n,) output on one prepared mesh:
    (BCE: sigmoid), 3-NN interpolation to every face / vertex (`data.prepare`), (faces:
    min-max, one-ring mean to vertices), min-max over the mesh.

    Raises FloatingPointError naming the mesh when the output holds NaN or inf."""
    if cfg.loss == "bce":
        output = torch.sigmoid(output)
    kept = output.detach().double().cpu().numpy()
    bad = int((~np.isfinite(kept)).sum())
    if bad:
        raise FloatingPointError(f"{cfg.model}: {bad} of {len(kept)} network outputs are NaN or inf on mesh "
                                 f"{mesh.name!r} (a diverged or damaged checkpoint)")
    values = (kept[item["up_idx"]] * item["up_w"]).sum(1)
    if domain(cfg) == "face":
        values = mesh.faces_to_vertices(minmax(values))
    return minmax(values)


def predict_mesh(cfg: LearnConfig, model: torch.nn.Module, mesh: Mesh,
                 device: torch.device | None = None) -> np.ndarray:
    """`predict_prepared` on a mesh prepared here."""
    return predict_prepared(cfg, model, mesh, prepare(cfg, mesh, fps_start=cfg.fps_start), device)


def minmax(values: np.ndarray) -> np.ndarray:
    lo, hi = float(values.min()), float(values.max())
    return (values - lo) / (hi - lo) if hi > lo else np.zeros_like(values)
