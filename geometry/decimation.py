"""Mesh decimation and the transfer of per-vertex fields back to the full mesh.

`decimate` simplifies with libigl's QSlim (Garland and Heckbert's quadric error metric, which
Song et al. 2014 use), falling back to fast-simplification (Sp4cerat's
Fast-Quadric-Mesh-Simplification) on meshes QSlim cannot take (see `simplify`). The result is
cleaned like a loaded file (`geometry.io.clean_arrays`: merged duplicates, dropped degenerate
faces and unreferenced vertices).

Decimation runs in the mesh's principal frame (`principal_frame`: centred, rotated onto the
principal axes, divided by the principal box diagonal) and the result is mapped back, so that
a rigid motion or a uniform scaling of the input moves the output along with it: the
simplifier's stopping thresholds are absolute, and would otherwise depend on the units.

Transfers from a simplified mesh (V_s vertices) to N query points (usually the original
vertices):
- `nearest_vertex_map`: (N,) index of the nearest simplified vertex (KD-tree, Euclidean);
  a field f_s (V_s,) transfers as f_s[map];
- `barycentric_transfer`: (N, V_s) sparse matrix whose row n holds the barycentric
  coordinates of the closest point on the simplified surface to query n, so a field
  transfers as T @ f_s (linear, exact at the simplified vertices).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from geometry.measure import bbox_diagonal
from geometry.mesh import Mesh


def principal_frame(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centroid and principal axes of a point set, with deterministic signs.

    Axes are the covariance eigenvectors by decreasing variance; each is signed so that the
    third moment of the coordinates along it is >= 0, and the last is flipped if needed to
    make a right-handed frame. Rotating or scaling the points rotates the frame along with
    them, except where the signs are ambiguous (a zero third moment).

    Args:
        vertices: (N, 3) float.
    Returns:
        centre (3,), axes (3, 3) with the axes as columns (local = (x - centre) @ axes).
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    centre = vertices.mean(axis=0)
    offsets = vertices - centre
    _, axes = np.linalg.eigh(offsets.T @ offsets / max(len(vertices), 1))
    axes = axes[:, ::-1].copy()
    skew = np.sum((offsets @ axes) ** 3, axis=0)
    axes *= np.where(skew < 0, -1.0, 1.0)
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1.0
    return centre, axes


def principal_box_diagonal(vertices: np.ndarray) -> float:
    """Diagonal of the bounding box in the principal frame: a rotation-invariant size.

    The paper-style axis-aligned bounding-box diagonal changes when the mesh rotates; this
    box, aligned with the principal axes, does not (and equals it for a mesh already in its
    principal pose). (N, 3) -> float.
    """
    centre, axes = principal_frame(vertices)
    local = (np.asarray(vertices, dtype=np.float64) - centre) @ axes
    return bbox_diagonal(local)


DIAGONALS = ("principal", "axis_aligned")


def box_diagonal(vertices: np.ndarray, kind: str = "principal") -> float:
    """The size of a point set (N, 3): its bounding-box diagonal in the principal frame
    ("principal", rotation-invariant) or along the coordinate axes ("axis_aligned", literal)."""
    if kind == "principal":
        return principal_box_diagonal(vertices)
    if kind == "axis_aligned":
        return bbox_diagonal(np.asarray(vertices, dtype=np.float64))
    raise ValueError(f"diagonal must be one of {DIAGONALS}, got {kind!r}")


def _target_faces(mesh: Mesh, target_vertices: int) -> int:
    """Face count to ask the face-driven simplifier for, keeping the mesh's F/V ratio."""
    return max(4, int(round(target_vertices * mesh.n_faces / mesh.n_vertices)))


BACKENDS = ("qslim", "fast_simplification")
AGGRESSIVENESS_LADDER = (2.0, 3.0, 5.0, 7.0)
TARGET_SLACK = 1.1  # a result with at most 1.1 * target vertices counts as reaching the target


def _in_principal_frame(mesh: Mesh, simplifier) -> Mesh:
    """Run simplifier(local vertices (V, 3), faces (F, 3)) -> (points, faces) in the
    principal frame of `mesh` (unit principal diagonal), map back and clean the result."""
    from geometry.io import clean_arrays

    centre, axes = principal_frame(mesh.vertices)
    size = principal_box_diagonal(mesh.vertices) or 1.0
    points, faces = simplifier((mesh.vertices - centre) @ axes / size, mesh.faces)
    points = np.asarray(points, dtype=np.float64) * size @ axes.T + centre
    vertices, faces, _, _ = clean_arrays(points, np.asarray(faces, np.int64),
                                         source=f"{mesh.name or 'mesh'} (decimated)")
    return Mesh(vertices, faces, name=f"{mesh.name}-dec{len(vertices)}")


def _qslim(mesh: Mesh, target_vertices: int) -> Mesh:
    """libigl's QSlim (Garland and Heckbert 1997: quadric cost, optimal placement)."""
    import igl

    def run(local, faces):
        out = igl.qslim(np.asfortranarray(local, dtype=np.float64), np.asfortranarray(faces, dtype=np.int32),
                        min(_target_faces(mesh, target_vertices), mesh.n_faces))
        return out[0], out[1]

    return _in_principal_frame(mesh, run)


def _fast_simplification(mesh: Mesh, target_vertices: int, aggressiveness: float, preserve_border: bool) -> Mesh:
    """fast-simplification (Fast-Quadric-Mesh-Simplification: quadric cost, threshold schedule)."""
    import fast_simplification

    def run(local, faces):
        return fast_simplification.simplify(
            np.ascontiguousarray(local, dtype=np.float64), np.array(faces, dtype=np.int64, order="C"),
            target_count=min(_target_faces(mesh, target_vertices), mesh.n_faces),
            agg=aggressiveness, preserve_border=preserve_border)

    return _in_principal_frame(mesh, run)


def is_edge_manifold(faces: np.ndarray) -> bool:
    """Every edge in one or two faces, oppositely oriented (libigl). (F, 3) -> bool."""
    import igl

    return bool(igl.is_edge_manifold(np.ascontiguousarray(faces, dtype=np.int64))[0])


def simplify(mesh: Mesh, target_vertices: int, *, backend: str = "qslim", aggressiveness: float | None = None,
             preserve_border: bool = False) -> Mesh:
    """Quadric-error simplification to about `target_vertices` vertices.

    A mesh with at most `target_vertices` vertices is returned unchanged (the same object).
    Both simplifiers count faces: they are asked for round(target_vertices * F / V) faces, so
    the vertex count lands near the target (within a few percent on closed meshes).

    Backends:
    - "qslim" (default): libigl's QSlim, the simplifier Song et al. 2014 use; its triangles are
      well shaped (shortest edge 0.13 - 0.21 of the mean on the real test meshes). It needs an
      edge-manifold mesh: otherwise, or when it fails or stops above TARGET_SLACK * target,
      fast-simplification is used instead.
    - "fast_simplification": faster on big meshes but leaves sliver edges (down to 0.004 of the
      mean at its default agg = 7). With `aggressiveness=None` it tries AGGRESSIVENESS_LADDER
      in order and keeps the first result with at most TARGET_SLACK * target vertices (low agg
      leaves fewer slivers but can stop short of the target).

    Args:
        mesh: (V, 3) vertices, (F, 3) faces.
        target_vertices: wanted vertex count V_s.
        backend: one of BACKENDS.
        aggressiveness: fast-simplification's `agg` (0-10), None for the ladder.
        preserve_border: fast-simplification only: never collapse an edge touching a boundary.
    Returns:
        the simplified `Mesh` named "<name>-dec<V_s>".
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if target_vertices < 4:
        raise ValueError(f"target_vertices must be at least 4, got {target_vertices}")
    if mesh.n_vertices <= target_vertices:
        return mesh
    if backend == "qslim" and not preserve_border and is_edge_manifold(mesh.faces):
        try:
            result = _qslim(mesh, target_vertices)
        except Exception:  # noqa: BLE001 - any failure of the C++ simplifier: fall back
            result = None
        if result is not None and 4 <= result.n_vertices <= TARGET_SLACK * target_vertices:
            return result
    ladder = AGGRESSIVENESS_LADDER if aggressiveness is None else (float(aggressiveness),)
    for level in ladder:
        simplified = _fast_simplification(mesh, target_vertices, level, preserve_border)
        if simplified.n_vertices <= TARGET_SLACK * target_vertices:
            break
    return simplified


def nearest_vertex_map(points: np.ndarray, target: Mesh | np.ndarray) -> np.ndarray:
    """Nearest target vertex of every query point (Euclidean; ties: cKDTree's choice).

    Args:
        points: (N, 3) float query points, e.g. the original mesh's vertices.
        target: the simplified `Mesh`, or its (V_s, 3) vertex array.
    Returns:
        (N,) int64 indices into the target's vertices.
    """
    target_vertices = target.vertices if isinstance(target, Mesh) else np.asarray(target, np.float64)
    _, index = cKDTree(target_vertices).query(np.asarray(points, np.float64), k=1)
    return np.asarray(index, dtype=np.int64)


def barycentric_transfer(points: np.ndarray, target: Mesh) -> sp.csr_matrix:
    """Linear transfer from the target's vertices to the closest surface points of the queries.

    Args:
        points: (N, 3) float query points.
        target: the simplified `Mesh` (V_s vertices).
    Returns:
        (N, V_s) CSR matrix, three non-negative entries per row summing to 1.
    """
    import igl

    points = np.ascontiguousarray(points, np.float64)
    _, face_index, closest = igl.point_mesh_squared_distance(points, target.vertices, target.faces)
    corners = target.faces[face_index]
    weights = igl.barycentric_coordinates(
        np.ascontiguousarray(closest), *(np.ascontiguousarray(target.vertices[corners[:, k]]) for k in range(3)))
    weights = np.where(np.isfinite(weights), weights, 1.0 / 3.0)
    weights = np.clip(weights, 0.0, None)
    total = weights.sum(axis=1, keepdims=True)
    weights = np.where(total > 0, weights / np.where(total > 0, total, 1.0), 1.0 / 3.0)
    rows = np.repeat(np.arange(len(points)), 3)
    return sp.csr_matrix((weights.reshape(-1), (rows, corners.reshape(-1))),
                         shape=(len(points), target.n_vertices))


def decimate(mesh: Mesh, target_vertices: int, **options) -> tuple[Mesh, np.ndarray]:
    """Simplify `mesh` and map every original vertex to a simplified vertex.

    Args:
        mesh: the full mesh (V vertices).
        target_vertices: wanted vertex count (see `simplify`; no-op if V <= target).
        **options: passed to `simplify` (backend, aggressiveness, preserve_border).
    Returns:
        (simplified Mesh with V_s vertices, (V,) int64 `nearest_vertex_map` of the original
        vertices); a per-vertex field f_s (V_s,) on the simplified mesh becomes f_s[map] (V,).
        When no simplification happens the map is the identity.
    """
    simplified = simplify(mesh, target_vertices, **options)
    if simplified is mesh:
        return mesh, np.arange(mesh.n_vertices, dtype=np.int64)
    return simplified, nearest_vertex_map(mesh.vertices, simplified)
