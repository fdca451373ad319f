"""Perturbations of a mesh for the robustness axis: pure functions, seeded by their caller.

Each takes a `Mesh` (and a numpy Generator where it is random) and returns a `Perturbed`:
the new mesh and, where the perturbation keeps vertices, the map from old vertex ids to new
ones. `shapes.perturb` applies them to Samples and carries the ground truth across.

- `normal_noise`: every vertex moved along its (area-weighted) normal by N(0, sigma^2),
  sigma = `level` x the mean edge length; `isotropic_noise`: the same sigma, in 3D.
- `refine`: conforming edge bisection, longest edges first, until the mesh has `factor`
  times its faces: resolution up, the surface exactly where it was (every new vertex is an
  edge midpoint of a flat triangle pair).
- `decimate`: the suite's quadric simplifier (`geometry.decimation.simplify`, QSlim) to
  `fraction` of the vertices: resolution down.
- `random_flips`: `fraction` x (edge count) random anti-Delaunay edge flips (only where the
  surface bends little): the same vertices, an irregular triangulation of nearly the same surface, with
  long thin triangles and uneven valence (the paper's "irregular topology").
- `rotate`: a rotation by `degrees` about a random axis through the area centroid.
- `cut_holes`: `count` geodesic discs of radius `radius` x sqrt(area) around random
  vertices removed (faces whose three corners lie inside), unreferenced vertices dropped.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.decimation import simplify
from geometry.measure import face_cross, face_normals, unique_edges
from geometry.mesh import Mesh


@dataclass(frozen=True, eq=False)
class Perturbed:
    """A perturbed mesh.

    Attributes:
        mesh: the new mesh.
        vertex_map: (V_old,) int64 new index of every old vertex (-1: removed), or None when
            the perturbation does not keep vertices (the caller then transfers by position).
    """

    mesh: Mesh
    vertex_map: np.ndarray | None


def unique_edges_with_faces(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(E, 2) undirected edges (sorted pairs) and (E, 2) the faces on each side (-1: none).

    Edges with more than two faces (non-manifold) report their first two.
    """
    face_of_half = np.repeat(np.arange(len(faces)), 3)
    edges, inverse = unique_edges(faces)
    order = np.argsort(inverse, kind="stable")
    sorted_edge = inverse[order]
    first = np.searchsorted(sorted_edge, np.arange(len(edges)))
    count = np.bincount(inverse, minlength=len(edges))
    sides = np.full((len(edges), 2), -1, dtype=np.int64)
    sides[:, 0] = face_of_half[order[first]]
    two = count >= 2
    sides[two, 1] = face_of_half[order[first[two] + 1]]
    return edges, sides


def mean_edge_length(mesh: Mesh) -> float:
    edges, _ = unique_edges_with_faces(mesh.faces)
    return float(np.linalg.norm(mesh.vertices[edges[:, 0]] - mesh.vertices[edges[:, 1]], axis=1).mean())


def vertex_normals(mesh: Mesh) -> np.ndarray:
    """(V, 3) unit area-weighted vertex normals (zero where undefined).

    `Mesh.vertex_normals` up to the order of the sums; this order is the one the pinned
    noise perturbations (tests/golden) were generated with.
    """
    v, f = mesh.vertices, mesh.faces
    doubled = face_cross(v, f)  # the face normals scaled by 2 x area
    normals = np.zeros_like(v)
    for corner in range(3):
        np.add.at(normals, f[:, corner], doubled)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)


def _identity(mesh: Mesh) -> np.ndarray:
    return np.arange(mesh.n_vertices, dtype=np.int64)


def normal_noise(mesh: Mesh, level: float, rng: np.random.Generator) -> Perturbed:
    """Displacement along vertex normals, sigma = level x mean edge length; level 0: the mesh itself."""
    if level == 0:
        return Perturbed(mesh, _identity(mesh))
    sigma = level * mean_edge_length(mesh)
    offsets = rng.normal(0.0, sigma, size=mesh.n_vertices)[:, None] * vertex_normals(mesh)
    return Perturbed(Mesh(mesh.vertices + offsets, mesh.faces, name=mesh.name), _identity(mesh))


def isotropic_noise(mesh: Mesh, level: float, rng: np.random.Generator) -> Perturbed:
    """3D Gaussian displacement, sigma = level x mean edge length per axis; level 0: the mesh itself."""
    if level == 0:
        return Perturbed(mesh, _identity(mesh))
    sigma = level * mean_edge_length(mesh)
    offsets = rng.normal(0.0, sigma, size=mesh.vertices.shape)
    return Perturbed(Mesh(mesh.vertices + offsets, mesh.faces, name=mesh.name), _identity(mesh))


def _split_edges(vertices: np.ndarray, faces: np.ndarray, limit: int) -> tuple[np.ndarray, np.ndarray]:
    """One pass of conforming bisection: up to `limit` edges, longest first, no two sharing a face."""
    edges, sides = unique_edges_with_faces(faces)
    lengths = np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1)
    used = np.zeros(len(faces), dtype=bool)
    picked: list[int] = []
    for e in np.argsort(-lengths, kind="stable"):
        a, b = sides[e]
        if used[a] or (b >= 0 and used[b]):
            continue
        used[a] = True
        if b >= 0:
            used[b] = True
        picked.append(e)
        if len(picked) >= limit:
            break
    chosen = np.asarray(picked, dtype=np.int64)
    midpoints = 0.5 * (vertices[edges[chosen, 0]] + vertices[edges[chosen, 1]])
    new_ids = len(vertices) + np.arange(len(chosen))
    owners = np.concatenate([sides[chosen, 0], sides[chosen, 1]])
    edge_of_owner = np.concatenate([chosen, chosen])
    vertex_of_owner = np.concatenate([new_ids, new_ids])
    real = owners >= 0
    owners, edge_of_owner, vertex_of_owner = owners[real], edge_of_owner[real], vertex_of_owner[real]
    corners = faces[owners]  # (K, 3)
    low, high = edges[edge_of_owner, 0], edges[edge_of_owner, 1]
    matches = np.stack([(np.minimum(corners[:, i], corners[:, (i + 1) % 3]) == low)
                        & (np.maximum(corners[:, i], corners[:, (i + 1) % 3]) == high) for i in range(3)], 1)
    split_at = matches.argmax(axis=1)
    # each split face as (x, y, z) with edge x-y split at m -> (x, m, z) and (m, y, z): orientation kept
    rolled = corners[np.arange(len(owners))[:, None], (split_at[:, None] + np.arange(3)) % 3]
    m = vertex_of_owner
    halves = np.concatenate([np.stack([rolled[:, 0], m, rolled[:, 2]], 1),
                             np.stack([m, rolled[:, 1], rolled[:, 2]], 1)])
    keep = np.ones(len(faces), dtype=bool)
    keep[owners] = False
    return np.concatenate([vertices, midpoints]), np.concatenate([faces[keep], halves])


def refine(mesh: Mesh, factor: float) -> Perturbed:
    """Conforming longest-edge bisection to about `factor` times the faces (old vertices keep their ids)."""
    if factor < 1:
        raise ValueError(f"refine factor must be at least 1, got {factor}")
    vertices, faces = mesh.vertices.copy(), mesh.faces.copy()
    target = int(round(factor * mesh.n_faces))
    while len(faces) < target:
        before = len(faces)
        vertices, faces = _split_edges(vertices, faces, limit=max(1, (target - len(faces) + 1) // 2))
        if len(faces) == before:
            break
    return Perturbed(Mesh(vertices, faces, name=mesh.name), _identity(mesh))


def decimate(mesh: Mesh, fraction: float) -> Perturbed:
    """QSlim (the suite's simplifier) to `fraction` of the vertices."""
    if not 0 < fraction <= 1:
        raise ValueError(f"decimate fraction must be in (0, 1], got {fraction}")
    simplified = simplify(mesh, max(4, int(round(fraction * mesh.n_vertices))))
    return Perturbed(Mesh(simplified.vertices, simplified.faces, name=mesh.name), None)


def random_axis(rng: np.random.Generator) -> np.ndarray:
    axis = rng.normal(size=3)
    return axis / np.linalg.norm(axis)


def _flip_pass(vertices: np.ndarray, faces: np.ndarray, rng: np.random.Generator, limit: int,
               min_cos: float) -> tuple[np.ndarray, int]:
    """Flip up to `limit` random interior edges, no two sharing a face; returns (faces, flips)."""
    edges, sides = unique_edges_with_faces(faces)
    candidates = np.nonzero(sides[:, 1] >= 0)[0]
    candidates = candidates[rng.permutation(len(candidates))]
    f1, f2 = faces[sides[candidates, 0]], faces[sides[candidates, 1]]
    a, b = edges[candidates, 0], edges[candidates, 1]
    c = np.where((f1 != a[:, None]) & (f1 != b[:, None]), f1, -1).max(1)  # the corner of f1 off the edge
    d = np.where((f2 != a[:, None]) & (f2 != b[:, None]), f2, -1).max(1)
    # orient: f1 holds the directed edge (x, y); the flipped faces are (c, x, d) and (d, y, c)
    pos = np.argmax(f1 == a[:, None], axis=1)
    x_first = f1[np.arange(len(f1)), (pos + 1) % 3] == b
    x, y = np.where(x_first, a, b), np.where(x_first, b, a)
    new1, new2 = np.stack([c, x, d], 1), np.stack([d, y, c], 1)
    n_old = face_normals(vertices, f1) + face_normals(vertices, f2)
    n1, n2 = face_normals(vertices, new1), face_normals(vertices, new2)
    existing = set((edges[:, 0] * len(vertices) + edges[:, 1]).tolist())
    new_key = np.minimum(c, d) * len(vertices) + np.maximum(c, d)
    ok = ((c != d) & (np.einsum("ij,ij->i", n1, n2) >= min_cos)
          & (np.einsum("ij,ij->i", n1, n_old) > 0) & (np.einsum("ij,ij->i", n2, n_old) > 0)
          & ~np.isin(new_key, list(existing))
          # only flips that lengthen the diagonal: each one makes the triangulation less Delaunay
          & (np.linalg.norm(vertices[c] - vertices[d], axis=1) > np.linalg.norm(vertices[a] - vertices[b], axis=1)))
    used = np.zeros(len(faces), dtype=bool)
    taken_keys: set[int] = set()
    out = faces.copy()
    flips = 0
    for i in np.nonzero(ok)[0]:
        s1, s2 = sides[candidates[i]]
        if used[s1] or used[s2] or int(new_key[i]) in taken_keys:
            continue
        used[s1] = used[s2] = True
        taken_keys.add(int(new_key[i]))
        out[s1], out[s2] = new1[i], new2[i]
        flips += 1
        if flips >= limit:
            break
    return out, flips


def random_flips(mesh: Mesh, fraction: float, rng: np.random.Generator, *, max_bend_degrees: float = 30.0) -> Perturbed:
    """Irregular re-triangulation of the same vertices: random edge flips, `fraction` x (edge count) in all.

    A flip replaces the diagonal (a, b) of two triangles (a, b, c), (b, a, d) by (c, d). It is
    done only where (c, d) is longer than (a, b) (an anti-Delaunay flip: each one makes thinner
    triangles), the two new triangles bend by at most `max_bend_degrees` against each other,
    neither folds over the old pair, and (c, d) is not an edge already (the mesh stays a
    simplicial 2-manifold, its orientation kept). Fewer flips are done when no edge qualifies.
    On a 2.9k-face synthetic mesh, triangles with a smallest angle under 10 degrees go from 7%
    to 14%, 33% and 37% at fractions 0.1, 0.3, 0.6, valence from 4-8 to 3-16, and the surface
    moves by at most 0.14 mean edge lengths. Vertices never move: the GT keeps its indices.
    """
    if fraction < 0:
        raise ValueError(f"flip fraction must be non-negative, got {fraction}")
    edges, _ = unique_edges_with_faces(mesh.faces)
    target = int(round(fraction * len(edges)))
    faces, done = mesh.faces.copy(), 0
    min_cos = float(np.cos(np.deg2rad(max_bend_degrees)))
    while done < target:
        faces, flips = _flip_pass(mesh.vertices, faces, rng, target - done, min_cos)
        if flips == 0:
            break
        done += flips
    return Perturbed(Mesh(mesh.vertices, faces, name=mesh.name), _identity(mesh))


def area_centroid(mesh: Mesh) -> np.ndarray:
    areas = mesh.face_areas
    return (mesh.face_centroids * areas[:, None]).sum(0) / max(areas.sum(), 1e-300)


def rotate(mesh: Mesh, degrees: float, rng: np.random.Generator) -> Perturbed:
    """Rotation by `degrees` about a random axis through the area centroid."""
    from scipy.spatial.transform import Rotation

    matrix = Rotation.from_rotvec(np.deg2rad(degrees) * random_axis(rng)).as_matrix()
    centre = area_centroid(mesh)
    return Perturbed(Mesh((mesh.vertices - centre) @ matrix.T + centre, mesh.faces, name=mesh.name), _identity(mesh))


def cut_holes(mesh: Mesh, count: int, rng: np.random.Generator, *, radius: float = 0.1,
              centres: np.ndarray | None = None) -> Perturbed:
    """Remove `count` geodesic discs of radius `radius` x sqrt(area) (faces with all corners inside).

    Args:
        centres: the disc centres (vertex ids); default: `count` random distinct vertices.
    """
    from geometry.geodesic import GeodesicSolver

    if centres is None:
        centres = rng.choice(mesh.n_vertices, size=min(int(count), mesh.n_vertices), replace=False)
    r = radius * np.sqrt(mesh.area)
    fields = GeodesicSolver(mesh).from_sources([int(c) for c in centres], radius=r)
    inside = (fields < r).any(axis=0)
    keep_faces = ~inside[mesh.faces].all(axis=1)
    faces = mesh.faces[keep_faces]
    used = np.zeros(mesh.n_vertices, dtype=bool)
    used[faces.reshape(-1)] = True
    vertex_map = np.full(mesh.n_vertices, -1, dtype=np.int64)
    vertex_map[used] = np.arange(int(used.sum()))
    return Perturbed(Mesh(mesh.vertices[used], vertex_map[faces], name=mesh.name), vertex_map)
