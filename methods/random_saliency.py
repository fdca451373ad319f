"""Uniform random saliency: the chance floor every method must beat."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.mesh import Mesh
from methods.base import ClassicalMethod


@dataclass(eq=False)
class RandomSaliency(ClassicalMethod):
    """i.i.d. U(0, 1) per vertex, seeded by the run seed and the mesh's identity (its name,
    vertex count and faces: `Mesh.identity_hash`).

    Seeding per mesh keeps predictions independent of evaluation order (a resumed run gives the
    same table as an uninterrupted one); seeding by identity rather than by the positions' bytes
    keeps them the same on every CPU, whose float kernels differ in the last bits. For the same
    reason the map does not change when the mesh is moved or scaled (the identity ignores the
    positions), but it does when the vertices or faces are put in another order.
    """

    name = "random"
    invariances = ("rigid", "translation", "scale")
    vertex_order_dependence = "the draw is seeded by the faces' vertex indices (Mesh.identity_hash)"

    seed: int = 0

    def predict(self, mesh: Mesh) -> np.ndarray:
        entropy = [self.seed, int(mesh.identity_hash[:16], 16)]
        return np.random.default_rng(np.random.SeedSequence(entropy)).random(mesh.n_vertices)
