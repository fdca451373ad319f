"""The immutable `Mesh` type.

Derived quantities are cached properties over the pure functions of the topic modules
(`geometry.topology`, `geometry.curvature`, ...), following trimesh's pattern. The arrays
are read-only, so nothing cached ever needs invalidating.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from geometry import measure


def _read_only(array: np.ndarray) -> np.ndarray:
    """A cached derived array, made read-only so that no caller can change what the cache holds."""
    array = np.asarray(array)
    if array.flags.writeable and not array.flags.owndata and array.base is not None:
        array = array.copy()  # a view of someone else's memory: own it before freezing
    array.setflags(write=False)
    return array


def _frozen(array: np.ndarray, dtype) -> np.ndarray:
    out = np.ascontiguousarray(array, dtype=dtype).copy()
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh.

    Attributes:
        vertices: (V, 3) float64, read-only.
        faces: (F, 3) int64 vertex indices, read-only.
        name: free-form label used in error messages and reports.
    """

    vertices: np.ndarray
    faces: np.ndarray
    name: str = field(default="")

    def __post_init__(self) -> None:
        object.__setattr__(self, "vertices", _frozen(self.vertices, np.float64))
        object.__setattr__(self, "faces", _frozen(self.faces, np.int64))
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3:
            raise ValueError(f"{self.name or 'mesh'}: vertices must be (V, 3), got {self.vertices.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3:
            raise ValueError(f"{self.name or 'mesh'}: faces must be (F, 3), got {self.faces.shape}")

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    @cached_property
    def content_hash(self) -> str:
        """SHA-256 of vertices and faces bytes: the identity of the geometry for caching."""
        digest = hashlib.sha256()
        digest.update(self.vertices.tobytes())
        digest.update(self.faces.tobytes())
        return digest.hexdigest()

    @cached_property
    def identity_hash(self) -> str:
        """SHA-256 of the name, the vertex count and the faces, not of the positions: what seeds
        random draws per mesh (random saliency, perturbation noise). The last bits of generated or
        computed positions differ between CPUs; connectivity and names do not, so a draw seeded
        from this is the same on every machine."""
        digest = hashlib.sha256()
        digest.update((self.name or "").encode())
        digest.update(np.int64(self.n_vertices).tobytes())
        digest.update(np.ascontiguousarray(self.faces, dtype=np.int64).tobytes())
        return digest.hexdigest()

    @cached_property
    def face_areas(self) -> np.ndarray:
        """(F,) triangle areas, read-only."""
        return _read_only(measure.face_areas(self.vertices, self.faces))

    @cached_property
    def face_normals(self) -> np.ndarray:
        """(F, 3) unit triangle normals (zero for a degenerate face), read-only."""
        return _read_only(measure.face_normals(self.vertices, self.faces))

    @cached_property
    def edges(self) -> np.ndarray:
        """(E, 2) int64 undirected edges as sorted vertex pairs, lexicographic order, read-only."""
        return _read_only(measure.unique_edges(self.faces)[0])

    @cached_property
    def edge_lengths(self) -> np.ndarray:
        """(E,) length of each of `edges`, read-only."""
        return _read_only(np.linalg.norm(self.vertices[self.edges[:, 1]] - self.vertices[self.edges[:, 0]], axis=1))

    @cached_property
    def area(self) -> float:
        """Total surface area."""
        return float(self.face_areas.sum())

    @cached_property
    def face_centroids(self) -> np.ndarray:
        """(F, 3) triangle centroids, read-only."""
        return _read_only(self.vertices[self.faces].mean(axis=1))

    @cached_property
    def bbox_diagonal(self) -> float:
        """Length of the axis-aligned bounding-box diagonal."""
        return measure.bbox_diagonal(self.vertices)

    @cached_property
    def face_adjacency(self) -> np.ndarray:
        """(F, 3) edge-adjacent face of each face edge, -1 on a boundary (see `geometry.topology`), read-only."""
        from geometry.topology import face_adjacency

        return _read_only(face_adjacency(self.faces))

    @cached_property
    def vertex_faces(self):
        """One-ring faces of every vertex as a CSR (V, F) incidence matrix with unit entries (its
        arrays read-only)."""
        from geometry.topology import vertex_face_incidence

        incidence = vertex_face_incidence(self.faces, self.n_vertices)
        for array in (incidence.data, incidence.indices, incidence.indptr):
            array.setflags(write=False)
        return incidence

    @cached_property
    def vertex_normals(self) -> np.ndarray:
        """(V, 3) area-weighted unit vertex normals (zero vector for an isolated vertex), read-only."""
        normals = np.asarray(self.vertex_faces @ measure.face_cross(self.vertices, self.faces))  # length = 2 * area
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        return _read_only(normals)

    @cached_property
    def vertex_gaussian_curvature(self) -> np.ndarray:
        """(V,) angle deficit 2*pi - sum of incident angles (docs/protocol.md section 6), read-only."""
        from geometry.curvature import angle_deficit

        return _read_only(angle_deficit(self.vertices, self.faces))

    def faces_to_vertices(self, face_values: np.ndarray) -> np.ndarray:
        """(F,) per-face values -> (V,) mean over each vertex's one-ring faces (docs/protocol.md section 3)."""
        from geometry.topology import face_to_vertex_mean

        return face_to_vertex_mean(self.vertex_faces, face_values)
