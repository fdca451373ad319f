"""Points on a mesh's surface made vertices: each point given by a face and barycentric weights
is inserted into the mesh, so that a landmark annotated inside a face sits exactly on a vertex.

For each point, in order (`insert_surface_points`):
- within `snap` x sqrt(area) of a corner of its (current) triangle: that corner is the point's
  vertex, nothing is inserted;
- within `snap` x sqrt(area) of an edge of its triangle: the edge is split at the point's
  projection onto it, and so is the triangle across the edge (two faces become four), so that
  no T-junction opens a crack;
- otherwise the triangle is split into three at the point.
A point that lands in a triangle an earlier point split is located among that triangle's
descendants. Weights are clamped at 0 and normalised to sum 1 first (an annotation's weights may
be off by rounding), so every point lies in its face; a zero-area face is refused. The mesh's
vertices keep their ids and positions; new vertices are appended in the order of the points that
made them; faces keep their orientation. Distances of the returned vertices from their points: 0
for a face split, at most `snap` x sqrt(area) otherwise.
"""
from __future__ import annotations

import math

import numpy as np

from geometry.mesh import Mesh

SNAP = 1e-9  # x sqrt(area): a point this close to a corner or an edge lands on it


def insert_surface_points(mesh: Mesh, faces: np.ndarray, barycentric: np.ndarray, *,
                          snap: float = SNAP) -> tuple[Mesh, np.ndarray]:
    """(mesh with the points as vertices, (K,) int64 vertex id of each point).

    Args:
        mesh: the mesh (V vertices, F faces).
        faces: (K,) int64 face of each point, indices into `mesh.faces`.
        barycentric: (K, 3) weights of that face's corners in its own vertex order (each point
            is ``barycentric[k] @ mesh.vertices[mesh.faces[faces[k]]]``).
        snap: the distance, times sqrt(mesh area), under which a point lands on a corner or an
            edge instead of splitting the face (module docstring).
    """
    faces = np.asarray(faces, dtype=np.int64).reshape(-1)
    weights = np.asarray(barycentric, dtype=np.float64).reshape(-1, 3)
    if len(faces) != len(weights):
        raise ValueError(f"{len(faces)} faces for {len(weights)} barycentric triples")
    if len(faces) and (faces.min() < 0 or faces.max() >= mesh.n_faces):
        raise ValueError(f"face index out of range 0..{mesh.n_faces - 1}")
    if not np.isfinite(weights).all():
        raise ValueError("barycentric weights must be finite")
    weights = np.maximum(weights, 0.0)
    totals = weights.sum(axis=1, keepdims=True)
    if len(weights) and (totals <= 0).any():
        raise ValueError("barycentric weights must not all be 0")
    weights = weights / np.where(totals > 0, totals, 1.0)
    vertices = [row for row in np.asarray(mesh.vertices, dtype=np.float64)]
    triangles = [list(map(int, f)) for f in mesh.faces]
    origin = list(range(mesh.n_faces))  # the input face each current face descends from
    tolerance = snap * (math.sqrt(mesh.area) or 1.0)
    out = np.empty(len(faces), dtype=np.int64)
    for k, (face, w) in enumerate(zip(faces, weights, strict=True)):
        point = w @ np.asarray([vertices[i] for i in mesh.faces[face]])
        out[k] = _insert_one(vertices, triangles, origin, int(face), point, tolerance)
    return Mesh(np.asarray(vertices), np.asarray(triangles, dtype=np.int64), name=mesh.name), out


def _insert_one(vertices: list, triangles: list, origin: list, face: int, point: np.ndarray, tolerance: float) -> int:
    """Insert one point (module docstring) into the descendant of input face `face` holding it;
    returns its vertex id. `vertices`, `triangles` and `origin` are edited in place."""
    current = _containing(vertices, triangles, origin, face, point)
    if current < 0:
        raise ValueError(f"face {face} has no area: a point cannot be inserted into it")
    corners = triangles[current]
    positions = np.asarray([vertices[i] for i in corners])
    gaps = np.linalg.norm(positions - point, axis=1)
    if gaps.min() <= tolerance:
        return corners[int(np.argmin(gaps))]
    for j in range(3):
        a, b = corners[j], corners[(j + 1) % 3]
        projected, distance = _onto_segment(point, vertices[a], vertices[b])
        if distance <= tolerance:
            vertices.append(projected)
            _split_edge(triangles, origin, a, b, len(vertices) - 1)
            return len(vertices) - 1
    vertices.append(np.asarray(point, dtype=np.float64))
    new = len(vertices) - 1
    a, b, c = corners
    triangles[current] = [a, b, new]
    triangles.extend([[b, c, new], [c, a, new]])
    origin.extend([origin[current], origin[current]])
    return new


def _containing(vertices: list, triangles: list, origin: list, face: int, point: np.ndarray) -> int:
    """The current face descending from input face `face` whose triangle holds `point` (the one
    with the largest smallest barycentric weight, so a point on a shared edge picks either)."""
    best, best_weight = -1, -math.inf
    for index, source in enumerate(origin):
        if source != face:
            continue
        weight = float(_barycentric(point, *(vertices[i] for i in triangles[index])).min())
        if math.isfinite(weight) and weight > best_weight:
            best, best_weight = index, weight
    return best


def _barycentric(point: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(3,) weights of `point` projected onto the plane of triangle (a, b, c)."""
    v0, v1, v2 = b - a, c - a, point - a
    d00, d01, d11 = v0 @ v0, v0 @ v1, v1 @ v1
    d20, d21 = v2 @ v0, v2 @ v1
    denominator = d00 * d11 - d01 * d01
    if denominator <= 0:
        return np.array([-math.inf, -math.inf, -math.inf])
    v = (d11 * d20 - d01 * d21) / denominator
    w = (d00 * d21 - d01 * d20) / denominator
    return np.array([1.0 - v - w, v, w])


def _onto_segment(point: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
    """(the point of segment a-b nearest `point`, its distance from `point`)."""
    direction = b - a
    t = float(np.clip((point - a) @ direction / (direction @ direction), 0.0, 1.0))
    nearest = a + t * direction
    return nearest, float(np.linalg.norm(point - nearest))


def _split_edge(triangles: list, origin: list, a: int, b: int, new: int) -> None:
    """Split edge a-b at vertex `new` in every face that has it (one or two on a manifold
    edge), each face into two with its orientation kept."""
    for index in range(len(triangles)):
        corners = triangles[index]
        for j in range(3):
            u, v = corners[j], corners[(j + 1) % 3]
            if {u, v} == {a, b}:
                w = corners[(j + 2) % 3]
                triangles[index] = [u, new, w]
                triangles.append([new, v, w])
                origin.append(origin[index])
                break
