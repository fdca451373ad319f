"""From an implicit surface to a valid triangle mesh: narrow-band grid evaluation, marching
cubes, cleaning, quadric simplification, tangential relaxation and validation."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from shapes.synthetic import portable as pm
from shapes.synthetic.fields import SDF

# --------------------------------------------------------------------------------------------
# Meshing: marching cubes, cleaning, simplification, validation
# --------------------------------------------------------------------------------------------
_MAX_FACES = 8500  # a uniform mesh above this is simplified to its target
_MAX_MC_FACES = 60000  # a draw whose thin parts need a finer marching-cubes mesh is redrawn
GT_MIN_SPACING = 0.06  # GT points pairwise at least this x sqrt(area) apart (spec: 0.05)
GT_MAX_OFFSET = 0.04  # on-surface GT anchor to its vertex: at most this x sqrt(area) (or 1 edge)
_BLOCK = 4  # narrow-band block size (cells per axis) of the grid evaluation
_LIPSCHITZ = 1.3  # safety factor: our approximate SDFs change by at most this per unit length


class Reject(Exception):
    """A drawn shape failed a check; the caller redraws from the same random stream."""


def _evaluate_grid(sdf: SDF, lo: np.ndarray, hi: np.ndarray, h) -> tuple[np.ndarray, np.ndarray]:
    """Sample sdf on a regular grid of spacing h (a float, or (3,) per axis) covering [lo, hi]
    padded by 2 cells.

    Narrow band: sdf is first evaluated at the centres of blocks of ``_BLOCK``^3 cells; a block
    whose centre is farther from the surface than ``_LIPSCHITZ`` x its half-diagonal cannot
    contain the surface, so its nodes only get the block's sign (times the band width). Only
    the nodes of the other blocks are evaluated exactly. Marching cubes sees the same crossings.

    Returns (volume (nx, ny, nz), origin (3,))."""
    c = _BLOCK
    hv = np.broadcast_to(np.asarray(h, dtype=np.float64), (3,))
    h_coarsest = float(hv.max())
    lo = lo - 2.0 * hv
    nb = np.ceil((hi + 2.0 * hv - lo) / (c * hv)).astype(int)  # blocks per axis
    n = nb * c + 1  # nodes per axis
    centres = [lo[i] + c * hv[i] * (np.arange(nb[i]) + 0.5) for i in range(3)]
    gx, gy, gz = np.meshgrid(*centres, indexing="ij")
    coarse = sdf(np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)).reshape(nb)
    band = _LIPSCHITZ * 0.5 * np.sqrt(3.0) * c * h_coarsest
    # Node i of an axis belongs to blocks i // c and (i - 1) // c: a node is near if any block
    # containing it is (a separable dilation, one axis at a time).
    near = np.abs(coarse) <= band
    inside = coarse < 0
    for axis in range(3):
        i = np.arange(n[axis])
        b0 = np.minimum(i // c, nb[axis] - 1)
        b1 = np.clip((i - 1) // c, 0, nb[axis] - 1)
        near = np.take(near, b0, axis=axis) | np.take(near, b1, axis=axis)
        inside = np.take(inside, b0, axis=axis)
    vol = np.where(inside, -band, band)
    ii = np.nonzero(near)
    values = sdf(np.stack([lo[k] + hv[k] * ii[k] for k in range(3)], axis=1))
    # Keep grid values off the iso-level so that no marching-cubes vertex sits on a grid node
    # (which would create zero-area triangles and, after merging, non-manifold vertices).
    tiny = 1e-7 * h_coarsest
    vol[ii] = np.where(np.abs(values) < tiny, np.where(values < 0, -tiny, tiny), values)
    return vol, lo


def marching_cubes_mesh(sdf: SDF, lo: np.ndarray, hi: np.ndarray, h) -> tuple[np.ndarray, np.ndarray]:
    """Polygonise the zero level set of sdf inside [lo, hi] with grid spacing h (float or (3,)).

    Returns vertices (V, 3) float64 and faces (F, 3) int64, outward oriented."""
    from skimage.measure import marching_cubes

    vol, origin = _evaluate_grid(sdf, lo, hi, h)
    if vol.min() >= 0 or vol[[0, -1]].min() < 0 or vol[:, [0, -1]].min() < 0 or vol[:, :, [0, -1]].min() < 0:
        raise Reject("surface empty or not inside the grid")
    verts, faces, _, _ = marching_cubes(vol, level=0.0, spacing=tuple(float(x) for x in np.broadcast_to(h, (3,))))
    verts = verts.astype(np.float64) + origin
    faces = faces.astype(np.int64)
    return verts, faces


def clean_mesh(vertices: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
    """Mesh of the largest connected component, without degenerate (repeated-index) faces and
    unreferenced vertices, oriented outward. vertices (V, 3), faces (F, 3)."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    faces = np.asarray(faces, dtype=np.int64)
    faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])]
    n = len(vertices)
    rows, cols = np.r_[faces[:, 0], faces[:, 1]], np.r_[faces[:, 1], faces[:, 2]]
    graph = sp.csr_matrix((np.ones(2 * len(faces)), (rows, cols)), shape=(n, n))
    n_comp, label = connected_components(graph, directed=False)
    if n_comp > 1:
        face_label = label[faces[:, 0]]
        faces = faces[face_label == np.bincount(face_label).argmax()]
    used = np.unique(faces)
    remap = np.full(n, -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    mesh = trimesh.Trimesh(np.asarray(vertices, dtype=np.float64)[used], remap[faces], process=False)
    if mesh.volume < 0:
        mesh = trimesh.Trimesh(mesh.vertices, mesh.faces[:, ::-1], process=False)
    return mesh


def is_valid_mesh(mesh: trimesh.Trimesh, genus: int) -> bool:
    """Watertight, winding-consistent, outward, given genus, non-degenerate, no duplicate
    vertices. (One component is guaranteed by ``clean_mesh``.)"""
    if not (mesh.is_watertight and mesh.is_winding_consistent):
        return False
    if mesh.euler_number != 2 - 2 * genus or mesh.volume <= 0:
        return False
    e = pm.edge_lengths(np.asarray(mesh.vertices), np.asarray(mesh.edges_unique))
    areas = 0.5 * pm.norm(pm.face_normals(np.asarray(mesh.vertices), np.asarray(mesh.faces), unit=False))
    if e.min() <= 1e-6 * e.mean() or areas.min() <= 1e-10 * e.mean() ** 2:
        return False
    return len(np.unique(mesh.vertices, axis=0)) == len(mesh.vertices)


def simplify_mesh(mesh: trimesh.Trimesh, target_faces: int, genus: int) -> trimesh.Trimesh:
    """Quadric simplification to about target_faces faces, keeping the mesh valid.

    Tries a few nearby targets; keeps the input when it is already small enough and valid."""
    import fast_simplification

    if len(mesh.faces) <= target_faces * 1.05:
        if is_valid_mesh(mesh, genus):
            return mesh
        raise Reject("input mesh invalid")
    for factor in (1.0, 0.95, 1.05, 0.9):
        v, f = fast_simplification.simplify(
            np.ascontiguousarray(mesh.vertices),
            np.ascontiguousarray(mesh.faces, dtype=np.int32),
            target_count=int(target_faces * factor),
            agg=5.0,
        )
        out = clean_mesh(v, f.astype(np.int64))
        if is_valid_mesh(out, genus):
            return out
    raise Reject("simplification broke the mesh")


def _coarse_area(sdf: SDF, lo: np.ndarray, hi: np.ndarray) -> float:
    """Surface area of the zero set of sdf in the box [lo, hi], from a coarse marching cubes."""
    v, f = marching_cubes_mesh(sdf, lo, hi, float((hi - lo).max()) / 32.0)
    return float(trimesh.triangles.area(v[f]).sum())


def _check_anchors(sdf: SDF, anchors: np.ndarray, area: float, on_surface: bool, spacing: bool = True) -> None:
    """Early (before fine meshing) version of the GT checks on anchor points (K, 3)."""
    d = pm.norm(anchors[:, None] - anchors[None], axis=-1) + 1e9 * np.eye(len(anchors))
    if spacing and d.min() < GT_MIN_SPACING * 1.1 * np.sqrt(area):
        raise Reject("GT anchors too close")
    if on_surface and np.abs(sdf(anchors)).max() > GT_MAX_OFFSET * np.sqrt(area):
        raise Reject("GT anchor off the surface")


def vertex_normals(vertices: np.ndarray, faces: np.ndarray, incidence=None) -> np.ndarray:
    """Area-weighted unit vertex normals (V, 3) of faces (F, 3); incidence is the (V, F)
    vertex-face matrix (built when None)."""
    import scipy.sparse as sp

    if incidence is None:
        incidence = sp.csr_matrix((np.ones(3 * len(faces)), (faces.ravel(), np.repeat(np.arange(len(faces)), 3))),
                                  (len(vertices), len(faces)))
    n = incidence @ pm.face_normals(vertices, faces, unit=False)
    return n / np.maximum(pm.norm(n, axis=1, keepdims=True), 1e-300)


def project_to_surface(
    sdf: SDF, p: np.ndarray, steps: int = 1, normals: np.ndarray | None = None, max_step: float = 0.03
) -> np.ndarray:
    """Damped Newton steps p <- p - f grad f / |grad f|^2 (each at most max_step long) towards
    the zero set, p (N, 3) -> (N, 3).

    With unit normals (N, 3) (of a mesh already close to the surface) the step is taken along
    them with a unit gradient assumed, p <- p - f n: one sdf evaluation instead of four."""
    eps = 1e-5
    for _ in range(steps):
        f = sdf(p)
        if normals is not None:
            p = p - np.clip(f, -max_step, max_step)[:, None] * normals
            continue
        g = np.stack([(sdf(p + eps * e) - f) / eps for e in np.eye(3)], axis=1)
        step = (f / np.maximum(pm.dot3(g, g), 1e-12))[:, None] * g
        length = np.maximum(pm.norm(step, axis=1, keepdims=True), 1e-300)
        p = p - step * np.minimum(1.0, max_step / length)
    return p


def relax_on_surface(sdf: SDF, mesh: trimesh.Trimesh, iters: int) -> trimesh.Trimesh:
    """Tangential Laplacian smoothing with re-projection onto the implicit surface.

    Each iteration moves every vertex halfway to the centroid of its neighbours, within its
    tangent plane; every second iteration (and at the end) vertices are projected back onto
    sdf = 0. Removes marching-cubes slivers (minimum angles go from ~0 to ~20 degrees) while
    the connectivity, hence watertightness and genus, is unchanged. A step that would turn a
    face by more than ~70 degrees from its initial normal is undone for that face's vertices."""
    import scipy.sparse as sp

    v = np.array(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces)
    n_v = len(v)
    e = np.asarray(mesh.edges_unique)
    adj = sp.csr_matrix((np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), (n_v, n_v))
    avg = sp.diags(1.0 / np.asarray(adj.sum(1)).ravel()) @ adj
    inc = sp.csr_matrix((np.ones(3 * len(f)), (f.ravel(), np.repeat(np.arange(len(f)), 3))), (n_v, len(f)))
    reference = pm.face_normals(v, f)
    for it in range(iters):
        old = v
        n = vertex_normals(v, f, inc)
        d = avg @ v - v
        v = v + 0.5 * (d - pm.dot3(d, n)[:, None] * n)
        if it % 2 == 1 or it == iters - 1:
            v = project_to_surface(sdf, v, normals=n)
        # Undo this step for every vertex of a face that turned by more than ~70 degrees.
        bad = pm.dot3(reference, pm.face_normals(v, f)) < 0.35
        if bad.any():
            idx = np.unique(f[bad])
            v[idx] = old[idx]
    return trimesh.Trimesh(v, f, process=False)


@dataclass(frozen=True)
class MeshSpec:
    """How to mesh one shape: the face count to aim for and the triangulation style.

    uniform (adaptive=False): marching cubes at the target resolution, relaxed: near-equilateral
    triangles of one size. adaptive: marching cubes at twice the target, relaxed, quadric
    simplification to the target, relaxed again: triangles graded by curvature, smallest angles
    of a few degrees, like decimated scans. stretch > 1: marching cubes on a grid that is
    ``stretch`` times coarser along one axis (capped at 1.5 h_max there), lightly relaxed:
    strips of long thin triangles, like the triangulations of modelling tools."""

    target_faces: int
    adaptive: bool
    stretch: float = 1.0  # grid spacing along stretch_axis / along the others (> 1: long thin triangles)
    stretch_axis: int = 2
    max_faces: int = _MAX_FACES  # a uniform mesh above this is simplified to its target
    max_mc_faces: int = _MAX_MC_FACES  # a draw needing a finer marching-cubes grid is redrawn
    relax_iters: int = 4
    relax_after_simplify: int = 6  # 0 keeps the decimation's slivers
    check_spacing: bool = True  # reject anchors closer than GT_MIN_SPACING before meshing


def implicit_mesh(
    sdf: SDF,
    lo: np.ndarray,
    hi: np.ndarray,
    spec: MeshSpec,
    genus: int,
    h_max: float,
    anchors: np.ndarray,
    on_surface: bool = True,
) -> tuple[trimesh.Trimesh, np.ndarray]:
    """Mesh the zero set of sdf inside the box [lo, hi] (3,), (3,) as described by spec.

    The grid spacing h comes from a coarse area estimate A (marching cubes gives about
    3 A / h^2 faces), capped by h_max so that thin parts (walls, fingers) stay resolved; a
    uniform mesh that the cap makes larger than ``_MAX_FACES`` is simplified too. The GT
    anchors (K, 3) are checked on the coarse estimate first, to reject a bad draw
    cheaply, and (with on_surface) projected onto the surface.

    Returns (mesh, anchors (K, 3))."""
    area = _coarse_area(sdf, lo, hi)
    _check_anchors(sdf, anchors, area, on_surface, spec.check_spacing)
    n_faces = spec.target_faces * (2 if spec.adaptive else 1)
    h = min(float(np.sqrt(3.0 * area / n_faces)), h_max)
    if 3.0 * area / h**2 > spec.max_mc_faces:
        raise Reject("thin parts need too fine a grid")
    spacing = h
    if spec.stretch != 1.0:
        spacing = np.full(3, h)
        spacing[spec.stretch_axis] = min(h * spec.stretch, max(1.5 * h_max, h))
    v, f = marching_cubes_mesh(sdf, lo, hi, spacing)
    mesh = clean_mesh(v, f)
    if mesh.euler_number != 2 - 2 * genus or not mesh.is_watertight:
        raise Reject("marching cubes output invalid (wrong genus or fused parts)")
    mesh = relax_on_surface(sdf, mesh, iters=spec.relax_iters)
    if len(mesh.faces) > (1.15 * spec.target_faces if spec.adaptive else spec.max_faces):
        mesh = simplify_mesh(mesh, spec.target_faces, genus)
        if spec.relax_after_simplify:
            mesh = relax_on_surface(sdf, mesh, iters=spec.relax_after_simplify)
    if not is_valid_mesh(mesh, genus):
        raise Reject("relaxed mesh invalid")
    return mesh, (project_to_surface(sdf, anchors, steps=3) if on_surface else anchors)
