"""Smoothed absolute Gaussian curvature: the simplest geometric heuristic."""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from geometry.curvature import BOUNDARY_RULES, angle_deficit
from geometry.mesh import Mesh
from geometry.smoothing import uniform_laplacian_smooth
from methods.base import ClassicalMethod, option


@dataclass(eq=False)
class CurvatureSaliency(ClassicalMethod):
    """|K(v)| with K the angle deficit divided by the barycentric vertex area, then
    `smoothing_steps` steps of uniform one-ring averaging.

    Dividing by area makes the value a curvature density, so a tip of a fine mesh and of a
    coarse mesh score alike; the smoothing suppresses single-vertex noise. `boundary` is the
    rule for boundary vertices (`geometry.curvature.BOUNDARY_RULES`). [suite choice] "geodesic"
    (pi minus the angle sum on a rim): identical on closed meshes, and on the tuning split with
    1/2/4 holes cut it gains +0.074 / +0.150 / +0.084 F1 over "deficit", paired CIs above 0
    (docs/robustness.md, "Boundaries").
    """

    name = "curvature"
    invariances = ("rigid", "translation", "scale")
    # the value of each option for a unit recorded before the option existed (bench.robustness
    # rebuilds such a unit as it was made)
    legacy_options: ClassVar[dict] = {"boundary": "deficit"}

    smoothing_steps: int = 2
    area_normalised: bool = True
    boundary: str = option("geodesic", choices=BOUNDARY_RULES)

    def predict(self, mesh: Mesh) -> np.ndarray:
        curvature = (np.asarray(mesh.vertex_gaussian_curvature) if self.boundary == "deficit"
                     else angle_deficit(mesh.vertices, mesh.faces, boundary=self.boundary))
        if self.area_normalised:
            vertex_area = np.asarray(mesh.vertex_faces @ mesh.face_areas).reshape(-1) / 3.0
            curvature = curvature / np.maximum(vertex_area, 1e-12 * mesh.area)
        return uniform_laplacian_smooth(mesh, np.abs(curvature), steps=self.smoothing_steps)
