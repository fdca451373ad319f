"""The last steps of every synthetic shape: GT anchors mapped to vertices and checked, mild normal noise."""
from __future__ import annotations

import numpy as np
import trimesh

from shapes.synthetic import portable as pm
from shapes.synthetic.fields import nearest_vertex
from shapes.synthetic.meshing import GT_MAX_OFFSET, GT_MIN_SPACING, Reject, vertex_normals


# --------------------------------------------------------------------------------------------
# Post-processing: GT mapping, noise, pose, checks
# --------------------------------------------------------------------------------------------
def _mean_edge_length(mesh: trimesh.Trimesh) -> float:
    return float(pm.edge_lengths(np.asarray(mesh.vertices), np.asarray(mesh.edges_unique)).mean())


def gt_indices(mesh: trimesh.Trimesh, anchors: np.ndarray, on_surface: bool) -> np.ndarray:
    """Map GT anchor points (K, 3) to vertex indices (K,), checking count and spacing.

    With on_surface, the anchors must lie close to the mesh (guards against a part that was
    swallowed by another one)."""
    v = np.asarray(mesh.vertices)
    idx = nearest_vertex(v, anchors)
    if len(np.unique(idx)) != len(idx) or not 2 <= len(idx) <= 10:
        raise Reject("GT count")
    pts = v[idx]
    dist = pm.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(idx)) * 1e9
    if dist.min() < GT_MIN_SPACING * np.sqrt(mesh.area):
        raise Reject("GT points too close")
    tol = max(GT_MAX_OFFSET * np.sqrt(mesh.area), _mean_edge_length(mesh))
    if on_surface and pm.norm(pts - anchors, axis=1).max() > tol:
        raise Reject("GT anchor off the surface")
    return idx


def first_valid(draw, *, attempts: int, what: str):
    """The result of the first call of draw() that does not raise Reject (each call continues the
    same random stream); RuntimeError naming `what` after `attempts` rejected draws."""
    for _attempt in range(attempts):
        try:
            return draw()
        except Reject:
            continue
    raise RuntimeError(f"could not generate a valid {what}")  # pragma: no cover - a broken builder


def anchor_vertices(mesh: trimesh.Trimesh, anchors: np.ndarray) -> np.ndarray:
    """The nearest vertex (K,) int64 of each GT anchor (K, 3); rejects the draw when an anchor is
    farther than GT_MAX_OFFSET x sqrt(area) (or one mean edge) from it."""
    v = np.asarray(mesh.vertices)
    idx = nearest_vertex(v, anchors)
    tol = max(GT_MAX_OFFSET * np.sqrt(mesh.area), _mean_edge_length(mesh))
    if pm.norm(v[idx] - anchors, axis=1).max() > tol:
        raise Reject("GT anchor off the surface")
    return np.asarray(idx, dtype=np.int64)


def select_landmarks(mesh: trimesh.Trimesh, anchors: np.ndarray, kinds: tuple[str, ...], priority: dict[str, int],
                     max_count: int) -> tuple[np.ndarray, tuple[str, ...]]:
    """Map GT anchors (K, 3) on the surface to vertex indices, keeping the spacing rule by
    dropping rather than redrawing: in order of ``priority[kind]`` (then rule order), a landmark
    is kept when its vertex is at least GT_MIN_SPACING x sqrt(area) from every kept one.

    Returns (indices (K',) int64 in rule order, their kinds); rejects the draw when an anchor is
    far from the mesh or fewer than 2 (more than max_count) remain."""
    v = np.asarray(mesh.vertices)
    idx = anchor_vertices(mesh, anchors)
    spacing = GT_MIN_SPACING * np.sqrt(mesh.area)
    kept: list[int] = []
    for i in sorted(range(len(idx)), key=lambda j: (priority[kinds[j]], j)):
        if all(pm.norm(v[idx[i]] - v[idx[j]]) >= spacing for j in kept):
            kept.append(i)
    kept.sort()
    if not 2 <= len(kept) <= max_count:
        raise Reject("GT count")
    return idx[kept].astype(np.int64), tuple(kinds[i] for i in kept)


_NOISE_DIAG = (0.0005, 0.0025)  # normal-noise standard deviation, fraction of the bbox diagonal
_NOISE_EDGE_CAP = 0.1  # ... and at most this fraction of the vertex's mean edge length


def add_normal_noise(rng: np.random.Generator, mesh: trimesh.Trimesh) -> np.ndarray:
    """Vertices (V, 3) moved along their (area-weighted) normals by Gaussian noise.

    Standard deviation drawn per shape in ``_NOISE_DIAG`` x bounding-box diagonal and capped per
    vertex at ``_NOISE_EDGE_CAP`` x its mean edge length, so small triangles never fold."""
    v = np.asarray(mesh.vertices)
    diag = float(pm.norm(v.max(0) - v.min(0)))
    e = np.asarray(mesh.edges_unique)
    length = pm.edge_lengths(v, e)
    deg = np.bincount(e.ravel(), minlength=len(v))
    mean_edge = np.bincount(e.ravel(), weights=np.repeat(length, 2), minlength=len(v)) / deg
    sigma = np.minimum(rng.uniform(*_NOISE_DIAG) * diag, _NOISE_EDGE_CAP * mean_edge)
    return v + vertex_normals(v, np.asarray(mesh.faces)) * (sigma * rng.normal(size=len(v)))[:, None]
