"""Real-like meshes with poor triangles, as benchmark and test inputs for the geodesic backends.

The synthetic datasets mesh with relaxed marching cubes and have well-shaped triangles; real
collections (modelling tools, CAD exports, scans) do not, and those are the meshes on which
the heat method fails its lower-bound guard (`geometry.geodesic`). Each builder here is
deterministic and returns a `Sample` with a few GT points, so `bench profile`, the
benchmarks and the tests run on the same inputs:

- `uv_capsule`: trimesh's UV capsule: a band of long thin cylinder triangles (20:1 at 32
  segments, 100:1 at 167) and two pole fans of high-valence vertices, as CAD exports
  triangulate cylinders (the heat guard's classic failure); `capsule-56k` is the same at
  167 x 167 segments (55,778 faces), the size target's worst case;
- `anisotropic_cad`: a rounded box stretched 6:1, decimated with fast-simplification's sliver
  edges kept, then un-stretched: long thin triangles along the stretch axis, like a CAD
  export after anisotropic decimation;
- `needle_scan`: a bumpy sphere (scan-like surface) where a third of the triangles are split
  at a point 1% from an edge midpoint: needle triangles with angles near 180 degrees and 0;
- `real_size`: a bumpy, stretched sphere of about 56k faces (the largest mesh of the held-out
  real collection) with fast-simplification's slivers, for the size targets.
"""
from __future__ import annotations

import numpy as np

from geometry.decimation import simplify
from geometry.io import clean_arrays
from geometry.mesh import Mesh
from shapes.sample import Sample

POOR_MESHES = ("uv-capsule", "capsule-56k", "anisotropic-cad", "needle-scan", "real-size")


def _sample(name: str, vertices: np.ndarray, faces: np.ndarray, n_gt: int = 6, seed: int = 0) -> Sample:
    vertices, faces = clean_arrays(np.asarray(vertices, np.float64), np.asarray(faces, np.int64), source=name)[:2]
    mesh = Mesh(vertices, faces, name=name)
    rng = np.random.default_rng(seed)
    gt = np.sort(rng.choice(mesh.n_vertices, size=n_gt, replace=False))
    return Sample(mesh_id=name, category="poor-triangles", mesh=mesh, gt_points=gt)


def bumpy_sphere(subdivisions: int, *, n_bumps: int = 12, height: float = 0.25, width: float = 0.25,
                 seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An icosphere (20 * 4**s faces) pushed out by Gaussian bumps around random directions.

    Returns:
        vertices (V, 3), faces (F, 3), and the (n_bumps, 3) unit bump directions.
    """
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(n_bumps, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    unit = sphere.vertices / np.linalg.norm(sphere.vertices, axis=1, keepdims=True)
    bumps = height * np.exp(-np.square(np.arccos(np.clip(unit @ axes.T, -1, 1)) / width)).sum(axis=1)
    return unit * (1.0 + bumps)[:, None], np.asarray(sphere.faces), axes


def uv_capsule(count: int = 32) -> Sample:
    """Capsule of height 2 and radius 0.5 with `count` x `count` UV segments (2 count^2 faces)."""
    import trimesh

    capsule = trimesh.creation.capsule(height=2.0, radius=0.5, count=[count, count])
    return _sample(f"uv-capsule-{count}", capsule.vertices, capsule.faces)


def anisotropic_cad(stretch: float = 20.0, target_vertices: int = 3000) -> Sample:
    """A rounded box decimated in a frame stretched `stretch`:1 along x, then mapped back."""
    import trimesh

    box = trimesh.creation.box(extents=(1.0, 0.6, 0.3)).subdivide_to_size(0.02, max_iter=20)
    vertices = np.asarray(box.vertices)
    # round the box: pull every vertex towards an inner box by a fixed radius
    inner = np.clip(vertices, -np.array([0.4, 0.2, 0.05]), np.array([0.4, 0.2, 0.05]))
    offset = vertices - inner
    rounded = inner + 0.1 * offset / np.maximum(np.linalg.norm(offset, axis=1, keepdims=True), 1e-12)
    scale = np.array([1.0 / stretch, 1.0, 1.0])
    squeezed = Mesh(rounded * scale, np.asarray(box.faces), name="cad")
    decimated = simplify(squeezed, target_vertices, backend="fast_simplification", aggressiveness=7.0)
    return _sample(f"anisotropic-cad-{decimated.n_faces}", decimated.vertices / scale, decimated.faces)


def needle_scan(subdivisions: int = 5, fraction: float = 1 / 3, seed: int = 0) -> Sample:
    """A bumpy icosphere (20 * 4**s faces) with `fraction` of its faces split into needles."""
    vertices, faces, _ = bumpy_sphere(subdivisions, seed=seed)
    rng = np.random.default_rng(seed + 1)
    chosen = rng.random(len(faces)) < fraction
    a, b, c = (faces[chosen, i] for i in range(3))
    # a point 1% of the edge length inside the face from the midpoint of edge (a, b)
    mid = 0.5 * (vertices[a] + vertices[b])
    new = mid + 0.01 * (vertices[c] - mid)
    ids = len(vertices) + np.arange(len(new))
    split = np.concatenate([np.stack([a, ids, c], 1), np.stack([ids, b, c], 1), np.stack([a, b, ids], 1)])
    all_faces = np.concatenate([faces[~chosen], split])
    return _sample(f"needle-scan-{len(all_faces)}", np.concatenate([vertices, new]), all_faces)


def real_size(target_faces: int = 56_000, stretch: float = 8.0, seed: int = 0) -> Sample:
    """A bumpy sphere, 3:1 long, of about `target_faces` faces, decimated in a frame squeezed
    `stretch`:1 along its long axis (so its triangles are long and thin), with the slivers
    of fast-simplification kept."""
    vertices, faces, _ = bumpy_sphere(7, seed=seed)  # 327,680 faces
    scale = np.array([3.0 / stretch, 1.0, 1.0])
    squeezed = Mesh(vertices * scale, faces, name="dense")
    decimated = simplify(squeezed, int(round(target_faces / 2)) + 2, backend="fast_simplification",
                         aggressiveness=7.0)
    return _sample(f"real-size-{decimated.n_faces}", decimated.vertices / scale * np.array([3.0, 1, 1]),
                   decimated.faces)


def poor_mesh(name: str) -> Sample:
    """One of POOR_MESHES by name, at its default size."""
    builders = {"uv-capsule": uv_capsule, "capsule-56k": lambda: uv_capsule(167), "anisotropic-cad": anisotropic_cad,
                "needle-scan": needle_scan, "real-size": real_size}
    if name not in builders:
        raise ValueError(f"unknown poor mesh {name!r}; choose from {POOR_MESHES}")
    return builders[name]()
