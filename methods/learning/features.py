"""Input tokens and training targets of the learned methods (docs/protocol.md sections 2 and 6).

[suite choices, recorded in the config]
- Coordinates are normalised per mesh: centred on the bounding-box centre and scaled so that
  the farthest vertex lies on the unit sphere (`normalise_points`).
- Curvature features are squashed robustly, because angle deficits have heavy tails and
  shrink with mesh resolution: ``curv_squash="log1p"`` (default) maps
  g -> sign(g) * log1p(|g| / s) with s = mean |g| over the mesh (a per-mesh, resolution-free
  scale; for a closed genus-0 mesh sum G = 4*pi so s > 0); ``"clip"`` clips to the 1st-99th
  percentiles and divides by the largest absolute percentile; ``"none"`` keeps raw values.
- The face target is the mean of the face's three vertex heat-map values (docs/protocol.md section 2).
- Binary targets (plain PointNet++ / DGCNN) are 1 at GT vertices, dilated by `dilate` rings.
"""
from __future__ import annotations

import numpy as np

from geometry.curvature import face_features
from geometry.mesh import Mesh
from geometry.smoothing import vertex_adjacency

FEATURE_SETS = ("xyz", "xyz+gauss", "xyz+gauss+gaussdiff")
SQUASH = ("log1p", "clip", "none")


def normalise_points(mesh: Mesh, points: np.ndarray) -> np.ndarray:
    """Centre on the mesh's bounding-box centre; scale the farthest vertex to radius 1."""
    centre = 0.5 * (mesh.vertices.max(0) + mesh.vertices.min(0))
    radius = float(np.linalg.norm(mesh.vertices - centre, axis=1).max()) or 1.0
    return (np.asarray(points, np.float64) - centre) / radius


def squash(values: np.ndarray, mode: str = "log1p") -> np.ndarray:
    values = np.asarray(values, np.float64)
    if mode == "none":
        return values
    if mode == "log1p":
        scale = float(np.mean(np.abs(values))) + 1e-12
        return np.sign(values) * np.log1p(np.abs(values) / scale)
    if mode == "clip":
        lo, hi = np.percentile(values, [1.0, 99.0])
        bound = max(abs(lo), abs(hi)) or 1.0
        return np.clip(values, lo, hi) / bound
    raise ValueError(f"unknown curvature squash {mode!r}; choose from {SQUASH}")


def n_curvature_channels(features: str) -> int:
    if features not in FEATURE_SETS:
        raise ValueError(f"unknown feature set {features!r}; choose from {FEATURE_SETS}")
    return FEATURE_SETS.index(features)


def face_tokens(mesh: Mesh, features: str = "xyz+gauss+gaussdiff", curv_squash: str = "log1p",
                curv_boundary: str = "deficit") -> tuple[np.ndarray, np.ndarray]:
    """Per-face SchellingFormer tokens (`curv_boundary`: the deficit's rule at boundary vertices,
    `geometry.curvature.BOUNDARY_RULES`).

    Returns:
        positions (F, 3) normalised centroids (the xyz part of the token, augmented later),
        extra (F, 0..2) squashed [G_face, Gdiff] according to `features`.
    """
    n_curv = n_curvature_channels(features)
    positions = normalise_points(mesh, mesh.face_centroids)
    if n_curv == 0:
        return positions, np.zeros((mesh.n_faces, 0))
    curv = face_features(mesh.vertices, mesh.faces, mesh.face_adjacency, boundary=curv_boundary)[:, :n_curv]
    curv = np.nan_to_num(curv, nan=0.0, posinf=0.0, neginf=0.0)  # degenerate triangles
    return positions, np.stack([squash(c, curv_squash) for c in curv.T], axis=1)


def face_normals(mesh: Mesh) -> np.ndarray:
    """(F, 3) unit face normals (zero vector for a degenerate face): `Mesh.face_normals`."""
    return mesh.face_normals


def vertex_tokens(mesh: Mesh, use_normals: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Per-vertex inputs of PointNet++ / DGCNN: normalised xyz and optional unit normals."""
    positions = normalise_points(mesh, mesh.vertices)
    extra = mesh.vertex_normals if use_normals else np.zeros((mesh.n_vertices, 0))
    return positions, extra


def face_targets(mesh: Mesh, vertex_values: np.ndarray) -> np.ndarray:
    """Face target = mean of the face's three vertex values."""
    return np.asarray(vertex_values, np.float64)[mesh.faces].mean(axis=1)


def binary_vertex_targets(mesh: Mesh, gt_points: np.ndarray, dilate: int = 1) -> np.ndarray:
    """(V,) float64: 1 at GT vertices and within `dilate` edge rings of them, else 0."""
    target = np.zeros(mesh.n_vertices)
    target[np.asarray(gt_points, np.int64)] = 1.0
    if dilate > 0 and len(gt_points):
        adj = vertex_adjacency(mesh)
        for _ in range(dilate):
            target = np.maximum(target, (adj @ target > 0).astype(np.float64))
    return target
