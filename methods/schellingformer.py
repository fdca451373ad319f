"""SchellingFormer (AAAI 2026): Laplacian-guided Point Transformer U-Net on face tokens.

Thin wrapper over `methods.learning`; see `methods.learning.schellingformer` for the network
and `methods.learning.config` for the recipe, profiles and every recorded choice.
"""
from __future__ import annotations

from methods.learning.method import LearnedMethod


class SchellingFormer(LearnedMethod, registered="schellingformer"):
    """Per-face saliency with the region-aware loss on the GT heat map.

    Options: profile ("paper" | "quick" | "tiny"), device, seed, and any `LearnConfig` field,
    e.g. ``features="xyz"`` or ``laplacian=False`` for the ablations.
    """


class SchellingFormerBCE(LearnedMethod, registered="schellingformer-bce"):
    """The same network on the plain baselines' target (per-point BCE on binary GT vertices):
    the like-for-like partner of `pointnet2` and `dgcnn`, as `schellingformer` is of the
    region-loss rows `pointnet2-sphm` and `dgcnn-sphm`."""
