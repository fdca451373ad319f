"""The `paper` profile trains: every learned method at the paper's settings (16,384 sampled
points, the per-mesh summed region loss, lr 0.05, SGD) on two meshes above 16k faces, with the
gradient clip every network shares. Without it the summed loss diverged within three steps
(SchellingFormer: gradient norm 1.2e5 at the first step). Six steps per method, one per round."""
from __future__ import annotations

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from geometry.mesh import Mesh  # noqa: E402
from methods.learning.config import resolve_config  # noqa: E402
from methods.registry import REGISTRY, create_method  # noqa: E402
from shapes.poor_meshes import bumpy_sphere  # noqa: E402
from shapes.sample import Sample  # noqa: E402

STEPS = 6
LEARNED = [name for name, spec in REGISTRY.items() if spec.learned and spec.in_all]


@pytest.fixture(scope="module")
def big_meshes() -> list[Sample]:
    """Two bumpy icospheres of 20,480 faces (above the 16,384-point input cap), GT at the bumps."""
    out = []
    for seed in (0, 1):
        vertices, faces, axes = bumpy_sphere(5, seed=seed)
        unit = vertices / np.linalg.norm(vertices, axis=1, keepdims=True)
        gt = np.unique(np.argmax(unit @ axes.T, axis=0))
        out.append(Sample(mesh_id=f"bumpy-{seed}", category="bumpy",
                          mesh=Mesh(vertices, faces, name=f"bumpy-{seed}"), gt_points=gt))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", LEARNED)
def test_paper_profile_takes_finite_falling_steps(big_meshes, name):
    paper = resolve_config(REGISTRY[name].architecture, REGISTRY[name].loss, "paper")
    assert (paper.max_points, paper.lr, paper.grad_clip) == (16384, 0.05, 2.0)
    if paper.loss == "region":
        assert (paper.loss_reduction, paper.loss_scale) == ("sum", 1.0)  # Eq. 11 as written
    method = create_method(name, profile="paper", device="cpu", num_threads=2, progress=False, batch_size=2,
                           max_steps=STEPS, eval_every=1, val_fraction=0.0, bn_recalibrate=False)
    method.fit(big_meshes, seed=0)
    losses = [r["train_loss"] for r in method.training_summary["rounds"]]  # one step per round
    assert len(losses) == STEPS and all(math.isfinite(v) for v in losses), losses
    # the same two meshes every step: the loss falls below its start and stays bounded. It need
    # not fall at every step: DGCNN-SPHM's momentum overshoots (712, 1261, 395, 872, 637, 608),
    # where the unclipped sum went 3.3e3 -> 7.7e13 -> NaN
    assert min(losses[1:]) < 0.9 * losses[0] and max(losses) < 4 * losses[0], losses
