"""Shape-agnostic priors: floors that ignore local shape, so a dataset on which they beat the
classical baselines is exposed as measuring the prior rather than the methods."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.extremity import average_geodesic_distance, surface_centroid
from geometry.mesh import Mesh
from methods.base import ClassicalMethod, option


@dataclass(eq=False)
class CentroidDistance(ClassicalMethod):
    """Euclidean distance of each vertex from the area-weighted surface centroid: points far
    from the middle of the shape (tips, ends) score high. No options (and no seed: it is
    deterministic)."""

    name = "centroid"
    invariances = ("rigid", "translation", "scale")

    def predict(self, mesh: Mesh) -> np.ndarray:
        return np.linalg.norm(mesh.vertices - surface_centroid(mesh), axis=1)


@dataclass(eq=False)
class AverageGeodesicDistance(ClassicalMethod):
    """Average geodesic distance (Katz, Leifman and Tal 2005, eq. 1) from `n_sources`
    farthest-point sources: the extremity measure behind many feature-point detectors. The
    sampling starts from the vertex farthest from the vertex mean, so the map does not depend
    on the vertex order (up to ties)."""

    name = "agd"
    invariances = ("rigid", "translation", "scale")

    n_sources: int = option(32, minimum=1)

    def predict(self, mesh: Mesh) -> np.ndarray:
        return average_geodesic_distance(mesh, n_sources=self.n_sources)
