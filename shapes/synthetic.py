"""Deterministic synthetic Schelling-point dataset (no download, generated from a seed).

Why this set exists
-------------------
The real benchmarks (Chen et al. 2012, SHREC 2007 + BIM points) cannot be redistributed, so the
suite needs a default dataset that anyone can regenerate bit-identically from ``(index, seed)``,
that is cheap enough for tests and CPU training, and that is *worth benchmarking on*: the
landmarks are the points a person would click (tips, free ends, corners, the poles of symmetric
parts), but a purely local curvature detector must not solve the task. Every category therefore
carries **distractors**, features of high local curvature that are not landmarks (small sharp
bumps, knobs and dents, rounded creases, decorative rings, the rim of a lip, saddles where parts
join), some landmarks are blunt (flat-topped lobes, paws, corners of obtuse polyhedra), and the
vases and mugs have landmarks in *flat* places (the centre of a base, of a lid, of a cavity floor,
a point of a lip) that curvature cannot see at all. A detector has to reason at the scale of
parts. Measured with the protocol's extraction (top 2 %, greedy Euclidean spacing
0.1 sqrt(area), one-to-one matching within r = 0.05 sqrt(area)) on shapes 0-59 and 200-259 of
seed 0: absolute angle-deficit curvature F1 0.31-0.35, the same smoothed by two one-ring
averages 0.37-0.38 (0.40-0.45 with (t, d) tuned on a grid), uniform-random saliency 0.09-0.11:
the region of the real SHREC 2007 meshes (0.42 and 0.15 there, with about 15 GT points per mesh
where these have 2-10). Per category curvature does best on creatures, hands, polyhedra and
stars (0.4-0.55) and poorly on vases (0.15-0.3) and mugs (about 0.1).

Categories (``CATEGORIES``; shape ``i`` has category ``CATEGORIES[i % len(CATEGORIES)]``)
----------------------------------------------------------------------------------------
``star``        blobs with 3 - 7 smooth protrusions (pointed or blunt).   GT: protrusion tips.
``creature``    animals: ellipsoid body, 2 - 6 bent legs, neck and head, maybe ears, a tail,
                paws.   GT: leg ends, head tip, ear tips, tail tip.
``polyhedron``  rounded convex polyhedra with 4 - 10 corners.   GT: the corners.
``vase``        solids of revolution, closed / with a lid knob / open, maybe on feet.
                GT: base centre, top centre / knob tip / cavity floor centre, feet.
``mug``         thick-walled cups with one handle (genus 1) or two (genus 2).   GT: base centre,
                lip point opposite a single handle, per handle its apex and its two junctions.
``hand``        palm, 3 - 4 fingers and a thumb, forearm stub.   GT: finger tips, forearm end.
Shapes, distractors and the exact GT rule of each category are in ``CATEGORY_DESCRIPTIONS``.
About 17 % of the shapes (the mugs) are not genus 0 (the real data: 59 of 400).

Construction
------------
Every shape is an implicit surface (smooth unions and differences of simple signed-distance
fields; the star is a radial function normalised by a bound on its gradient) polygonised with
``skimage.measure.marching_cubes`` on a narrow-band grid, then improved by tangential Laplacian
relaxation with re-projection onto the surface (marching-cubes slivers removed: smallest angles
of about 10 - 25 degrees). The face count is drawn per shape (log-uniform, about 1.5k - 8k);
40 % of the stars, creatures, polyhedra and hands are meshed *adaptively* (marching cubes at
twice the target, quadric simplification with ``fast_simplification``, relaxation again:
triangles graded by curvature, smallest angles of a few degrees, like decimated scans), the rest
uniformly. GT anchor points come from the construction, are projected onto the surface and
mapped to their nearest vertex. Then mild normal-direction Gaussian noise is added (standard
deviation 0.05 - 0.25 % of the bounding-box diagonal, at most 10 % of the local edge length, so
nothing folds), followed by a centring, normalisation to bounding-box diagonal 2, a uniform
random rotation, a uniform scale in [0.5, 2] and a translation in [-1, 1]^3.

Every mesh is checked before it is returned: watertight, consistently oriented (outward, positive
volume), one component, the category's genus, no degenerate faces, no duplicate vertices, 2 - 10
GT points pairwise at least 0.06 sqrt(area) apart (the requirement is 0.05) and close to their
anchors. A failed check redraws the shape from the same random stream, so the result depends only
on ``(seed, index)`` (``np.random.default_rng(np.random.SeedSequence([seed, index]))``): shapes
are independent of each other and of the dataset size. Bit-identical on one machine and library
stack; another BLAS or numpy version may change the last bits.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import trimesh
from scipy.interpolate import PchipInterpolator
from scipy.spatial.transform import Rotation

__all__ = [
    "SyntheticShape",
    "CATEGORIES",
    "CATEGORY_DESCRIPTIONS",
    "generate_shape",
    "generate_dataset",
]


# --------------------------------------------------------------------------------------------
# Public types and constants
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SyntheticShape:
    """One generated shape.

    Attributes:
        mesh_id: ``"<category>-<index:04d>"``, e.g. ``"star-0007"``.
        category: one of ``CATEGORIES``.
        vertices: (V, 3) float64.
        faces: (F, 3) int64, outward oriented, watertight, manifold.
        gt_points: (K,) int64 vertex indices of the landmarks, 2 <= K <= 10.
    """

    mesh_id: str
    category: str
    vertices: np.ndarray
    faces: np.ndarray
    gt_points: np.ndarray


CATEGORIES: tuple[str, ...] = ("star", "creature", "polyhedron", "vase", "mug", "hand")

CATEGORY_DESCRIPTIONS: dict[str, str] = {
    "star": (
        "Star-like blob: the surface |p| = r(p/|p|) with r = 1 + three random low-frequency waves "
        "(amplitude up to 0.06) + 3-7 protrusions h exp(-(theta/w)^q) (theta: angle to the "
        "protrusion axis; axes at least 45 degrees apart; length h in [0.35, 1.3], width w in "
        "[0.2, 0.5] rad; q = 2 pointed, or q = 4 blunt flat-topped lobe for 35 % of them). "
        "Distractors: 10-25 short bumps (60 %) and dents of width 0.06-0.12 rad and height "
        "0.25-0.6 x width, kept at least 0.8 w + 0.25 rad from every protrusion axis. GT: one "
        "point per protrusion, its tip: the vertex nearest to where the protrusion axis "
        "pierces the surface."
    ),
    "creature": (
        "Limbed creature: smooth union of an ellipsoidal body (semi-axes 0.8-1.25, 0.33-0.5, "
        "0.3-0.45), 2-6 legs in left/right pairs along the body (two tapered segments each, "
        "bent at a knee; 30 % of the creatures have flattened ellipsoidal paws), a neck with an "
        "ellipsoidal head (half of them with two small ears) and, for 60 %, a thin tail. "
        "Distractors: 3-10 small spherical knobs "
        "(radius 0.04-0.08) and 0-4 shallow dents on the body, the saddles where parts join, "
        "the toe and heel of paws. GT: the free end of every leg (the apex of the end cap, end "
        "point + end radius along the last segment; with paws the lowest point of the paw), "
        "the tip of the head (its most extreme point along the snout axis), the ear tips and the "
        "tail tip."
    ),
    "polyhedron": (
        "Rounded convex polyhedron: tetrahedron, box, octahedron, triangular or pentagonal "
        "prism, square or pentagonal pyramid, or triangular bipyramid, with random per-axis "
        "proportions (0.7-1.3) and vertex jitter (sigma 0.04); the surface is the log-sum-exp "
        "smooth maximum of its face planes with rounding scale 0.03-0.07 (size about 1). "
        "Distractors: the rounded edges (curvature along lines, and faint creases where jitter "
        "broke a face into two planes) and 3-9 spherical dents (70 %) or studs of radius "
        "0.04-0.08 and depth 0.4-0.7 x radius inside the faces, at least 0.3 from any corner. "
        "GT: every corner (4-10), the vertex nearest to the sharp corner of the polyhedron."
    ),
    "vase": (
        "Vase: a solid of revolution about its axis, height 1.4-2.4, radius profile a monotone "
        "cubic through 5 random radii plus 1-4 narrow decorative rings (70 % ridges, 30 % "
        "grooves; amplitude 0.025-0.05, width 0.015-0.03), base and top rims rounded. One of "
        "three styles with equal chance: closed, closed with a spherical knob on the lid, or "
        "open (wall 0.12-0.18 thick, a cavity down to a floor 0.3-0.45 thick); 30 % stand on "
        "3-4 small spherical feet. Distractors: the rings and the rims. GT: the centre of the "
        "base (where the axis meets the bottom), the top landmark (the knob tip; else the "
        "centre of the closed top; else the centre of the cavity floor) and the lowest point "
        "of each foot."
    ),
    "mug": (
        "Mug: a thick-walled cup (height 0.9-1.5, nearly cylindrical slightly tapered profile "
        "with 0-2 decorative rings, wall 0.09-0.14, floor 0.1-0.16, rounded lip and base rim) "
        "with one handle (75 %, genus 1) or two opposite handles (genus 2), each an elliptical "
        "torus tube (tube radius 0.06-0.09) in a plane through the axis, cut at the middle of "
        "the wall and blended into it. Distractors: the lip (a ring of high curvature), the "
        "base rim, the rings. GT: the centre of the outer base; with one handle the point of "
        "the lip opposite the handle; per handle its outermost point and the two junctions "
        "with the wall (where the tube's centre line meets the outer wall), all projected onto "
        "the surface and mapped to the nearest vertex."
    ),
    "hand": (
        "Hand: a flat rounded-box palm, 4 (80 %) or 3 fingers of three tapered phalanges with "
        "random spread and curl, a thumb of three segments from the side of the palm, and a "
        "forearm stub. Distractors: knuckle bumps on the back of the hand (85 % of fingers) and "
        "over the middle finger joints (60 %), a bracelet ring on the forearm (40 %), the "
        "saddles between fingers. GT: every finger tip and the thumb tip (apex of the last "
        "phalanx's end cap) and the end of the forearm stub (centre of its end cap)."
    ),
}


# --------------------------------------------------------------------------------------------
# Small geometric helpers
# --------------------------------------------------------------------------------------------
def _unit(v: np.ndarray) -> np.ndarray:
    """Normalise vectors along the last axis. (..., 3) -> (..., 3)."""
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _random_directions(rng: np.random.Generator, n: int) -> np.ndarray:
    """n uniform random unit vectors, (n, 3)."""
    return _unit(rng.normal(size=(n, 3)))


def _separated_directions(rng: np.random.Generator, n: int, min_angle: float) -> np.ndarray:
    """Up to n unit vectors pairwise at least ``min_angle`` radians apart (dart throwing), (k, 3)."""
    out: list[np.ndarray] = []
    cos_max = np.cos(min_angle)
    for _ in range(200 * n):
        d = _random_directions(rng, 1)[0]
        if all(np.dot(d, o) < cos_max for o in out):
            out.append(d)
            if len(out) == n:
                break
    return np.array(out)


def _rotate_towards(d: np.ndarray, towards: np.ndarray, angle: float) -> np.ndarray:
    """Rotate unit vector d (3,) by ``angle`` radians in the plane of d and ``towards`` (3,)."""
    perp = towards - np.dot(towards, d) * d
    n = np.linalg.norm(perp)
    if n < 1e-12:
        return d
    return np.cos(angle) * d + np.sin(angle) * perp / n


def _nearest_vertex(vertices: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Index of the vertex (V, 3) nearest to each point (K, 3) -> (K,) int64."""
    d2 = ((vertices[None, :, :] - points[:, None, :]) ** 2).sum(-1)
    return d2.argmin(axis=1).astype(np.int64)


# --------------------------------------------------------------------------------------------
# Signed distance functions and smooth Boolean operators (negative inside)
# --------------------------------------------------------------------------------------------
SDF = Callable[[np.ndarray], np.ndarray]


def _smin(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Polynomial smooth minimum (smooth union) of two fields, blend radius k."""
    if k <= 0:
        return np.minimum(a, b)
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b + (a - b) * h - k * h * (1.0 - h)


def _smax(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Smooth maximum (smooth intersection / difference) of two fields, blend radius k."""
    return -_smin(-a, -b, k)


def _norm(v: np.ndarray) -> np.ndarray:
    """Row norms of v (N, 3) -> (N,)."""
    return np.sqrt(np.einsum("ij,ij->i", v, v))


def _sd_sphere(p: np.ndarray, c: np.ndarray, r: float) -> np.ndarray:
    """Sphere of centre c (3,) radius r at points p (N, 3) -> (N,)."""
    return _norm(p - c) - r


def _sd_round_cone(p: np.ndarray, a: np.ndarray, b: np.ndarray, ra: float, rb: float) -> np.ndarray:
    """Tapered capsule from a (3,) radius ra to b (3,) radius rb, at p (N, 3) -> (N,).

    The radius is interpolated linearly along the segment (a close bound of the true distance
    for the mild tapers used here)."""
    ab = b - a
    pa = p - a
    t = np.clip(pa @ ab / float(ab @ ab), 0.0, 1.0)
    return _norm(pa - t[:, None] * ab) - (ra + t * (rb - ra))


def _sd_ellipsoid(p: np.ndarray, c: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Axis-aligned ellipsoid (centre c (3,), semi-axes radii (3,)) at p (N, 3) -> (N,).

    Uses the first-order bound k0 (k0 - 1) / k1 with k0 = |q / r|, k1 = |q / r^2|."""
    q = p - c
    k0 = np.linalg.norm(q / radii, axis=1)
    k1 = np.linalg.norm(q / radii**2, axis=1)
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-12)


def _sd_round_box(p: np.ndarray, half: np.ndarray, r: float) -> np.ndarray:
    """Axis-aligned box of half sizes ``half`` (3,) rounded by r, centred at 0, p (N, 3) -> (N,)."""
    q = np.abs(p) - (half - r)
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    return outside + inside - r


class _Blend:
    """A field built by folding primitives, in insertion order, onto a base field with smooth
    unions (or smooth differences), each with its own blend radius k.

    Every primitive carries a bounding sphere whose distance is a lower bound of the primitive's
    field; a point is only evaluated where that bound says the primitive can change the running
    value (smin(f, g, k) == f whenever g >= f + k). The same field as the naive fold (up to
    rounding), several times faster for shapes made of many small parts."""

    def __init__(self, base: SDF):
        self.base = base
        self.items: list[tuple[SDF, float, np.ndarray, float, bool]] = []

    def add(self, fn: SDF, k: float, centre: np.ndarray, radius: float, subtract: bool = False) -> None:
        """Fold fn (N, 3) -> (N,) in; fn >= |p - centre| - radius must hold everywhere."""
        self.items.append((fn, k, np.asarray(centre, dtype=np.float64), float(radius), subtract))

    def cone(self, a: np.ndarray, b: np.ndarray, ra: float, rb: float, k: float) -> None:
        """Smooth union with a tapered capsule (see ``_sd_round_cone``)."""
        bound = 0.5 * np.linalg.norm(b - a) + max(ra, rb)
        self.add(lambda p: _sd_round_cone(p, a, b, ra, rb), k, 0.5 * (a + b), bound)

    def sphere(self, c: np.ndarray, r: float, k: float, subtract: bool = False) -> None:
        """Smooth union with (or, subtract=True, smooth difference of) a sphere."""
        self.add(lambda p: _sd_sphere(p, c, r), k, c, r, subtract)

    def __call__(self, p: np.ndarray) -> np.ndarray:
        f = np.array(self.base(p), dtype=np.float64)
        if not self.items:
            return f
        centres = np.array([it[2] for it in self.items])  # (M, 3)
        radii = np.array([it[3] for it in self.items])
        # Lower bounds of all primitives at once, (N, M): |p - c| - r.
        d2 = np.einsum("ij,ij->i", p, p)[:, None] - 2.0 * (p @ centres.T)
        d2 += np.einsum("ij,ij->i", centres, centres)
        lower = np.sqrt(np.maximum(d2, 0.0)) - radii - 1e-9
        for j, (fn, k, _, _, subtract) in enumerate(self.items):
            # union changes f only where g < f + k; difference smax(f, -g) only where g < k - f
            idx = np.nonzero(lower[:, j] < (k - f if subtract else f + k))[0]
            if len(idx):
                g = fn(p[idx])
                f[idx] = _smax(f[idx], -g, k) if subtract else _smin(f[idx], g, k)
        return f


# --------------------------------------------------------------------------------------------
# Meshing: marching cubes, cleaning, simplification, validation
# --------------------------------------------------------------------------------------------
_MAX_FACES = 8500  # a uniform mesh above this is simplified to its target
_MAX_MC_FACES = 60000  # a draw whose thin parts need a finer marching-cubes mesh is redrawn
_GT_MIN_SPACING = 0.06  # GT points pairwise at least this x sqrt(area) apart (spec: 0.05)
_GT_MAX_OFFSET = 0.04  # on-surface GT anchor to its vertex: at most this x sqrt(area) (or 1 edge)
_BLOCK = 4  # narrow-band block size (cells per axis) of the grid evaluation
_LIPSCHITZ = 1.3  # safety factor: our approximate SDFs change by at most this per unit length


class _Reject(Exception):
    """A drawn shape failed a check; the caller redraws from the same random stream."""


def _evaluate_grid(sdf: SDF, lo: np.ndarray, hi: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Sample sdf on a regular grid of spacing h covering [lo, hi] padded by 2 cells.

    Narrow band: sdf is first evaluated at the centres of blocks of ``_BLOCK``^3 cells; a block
    whose centre is farther from the surface than ``_LIPSCHITZ`` x its half-diagonal cannot
    contain the surface, so its nodes only get the block's sign (times the band width). Only
    the nodes of the other blocks are evaluated exactly. Marching cubes sees the same crossings.

    Returns (volume (nx, ny, nz), origin (3,))."""
    c = _BLOCK
    lo = lo - 2.0 * h
    nb = np.ceil((hi + 2.0 * h - lo) / (c * h)).astype(int)  # blocks per axis
    n = nb * c + 1  # nodes per axis
    centres = [lo[i] + c * h * (np.arange(nb[i]) + 0.5) for i in range(3)]
    gx, gy, gz = np.meshgrid(*centres, indexing="ij")
    coarse = sdf(np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)).reshape(nb)
    band = _LIPSCHITZ * 0.5 * np.sqrt(3.0) * c * h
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
    values = sdf(np.stack([lo[k] + h * ii[k] for k in range(3)], axis=1))
    # Keep grid values off the iso-level so that no marching-cubes vertex sits on a grid node
    # (which would create zero-area triangles and, after merging, non-manifold vertices).
    tiny = 1e-7 * h
    vol[ii] = np.where(np.abs(values) < tiny, np.where(values < 0, -tiny, tiny), values)
    return vol, lo


def _marching_cubes(sdf: SDF, lo: np.ndarray, hi: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Polygonise the zero level set of sdf inside [lo, hi] with grid spacing h.

    Returns vertices (V, 3) float64 and faces (F, 3) int64, outward oriented."""
    from skimage.measure import marching_cubes

    vol, origin = _evaluate_grid(sdf, lo, hi, h)
    if vol.min() >= 0 or vol[[0, -1]].min() < 0 or vol[:, [0, -1]].min() < 0 or vol[:, :, [0, -1]].min() < 0:
        raise _Reject("surface empty or not inside the grid")
    verts, faces, _, _ = marching_cubes(vol, level=0.0, spacing=(h, h, h))
    verts = verts.astype(np.float64) + origin
    faces = faces.astype(np.int64)
    return verts, faces


def _clean(vertices: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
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


def _is_valid(mesh: trimesh.Trimesh, genus: int) -> bool:
    """Watertight, winding-consistent, outward, given genus, non-degenerate, no duplicate
    vertices. (One component is guaranteed by ``_clean``.)"""
    if not (mesh.is_watertight and mesh.is_winding_consistent):
        return False
    if mesh.euler_number != 2 - 2 * genus or mesh.volume <= 0:
        return False
    e = mesh.edges_unique_length
    if e.min() <= 1e-6 * e.mean() or mesh.area_faces.min() <= 1e-10 * e.mean() ** 2:
        return False
    return len(np.unique(mesh.vertices, axis=0)) == len(mesh.vertices)


def _simplify(mesh: trimesh.Trimesh, target_faces: int, genus: int) -> trimesh.Trimesh:
    """Quadric simplification to about target_faces faces, keeping the mesh valid.

    Tries a few nearby targets; keeps the input when it is already small enough and valid."""
    import fast_simplification

    if len(mesh.faces) <= target_faces * 1.05:
        if _is_valid(mesh, genus):
            return mesh
        raise _Reject("input mesh invalid")
    for factor in (1.0, 0.95, 1.05, 0.9):
        v, f = fast_simplification.simplify(
            np.ascontiguousarray(mesh.vertices),
            np.ascontiguousarray(mesh.faces, dtype=np.int32),
            target_count=int(target_faces * factor),
            agg=5.0,
        )
        out = _clean(v, f.astype(np.int64))
        if _is_valid(out, genus):
            return out
    raise _Reject("simplification broke the mesh")


def _coarse_area(sdf: SDF, lo: np.ndarray, hi: np.ndarray) -> float:
    """Surface area of the zero set of sdf in the box [lo, hi], from a coarse marching cubes."""
    v, f = _marching_cubes(sdf, lo, hi, float((hi - lo).max()) / 32.0)
    return float(trimesh.triangles.area(v[f]).sum())


def _check_anchors(sdf: SDF, anchors: np.ndarray, area: float, on_surface: bool) -> None:
    """Early (before fine meshing) version of the GT checks on anchor points (K, 3)."""
    d = np.linalg.norm(anchors[:, None] - anchors[None], axis=-1) + 1e9 * np.eye(len(anchors))
    if d.min() < _GT_MIN_SPACING * 1.1 * np.sqrt(area):
        raise _Reject("GT anchors too close")
    if on_surface and np.abs(sdf(anchors)).max() > _GT_MAX_OFFSET * np.sqrt(area):
        raise _Reject("GT anchor off the surface")


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray, incidence) -> np.ndarray:
    """Area-weighted unit vertex normals (V, 3); incidence is the (V, F) vertex-face matrix."""
    v0 = vertices[faces[:, 0]]
    fn = np.cross(vertices[faces[:, 1]] - v0, vertices[faces[:, 2]] - v0)
    n = incidence @ fn
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def _project(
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
        step = (f / np.maximum((g * g).sum(1), 1e-12))[:, None] * g
        length = np.maximum(np.linalg.norm(step, axis=1, keepdims=True), 1e-300)
        p = p - step * np.minimum(1.0, max_step / length)
    return p


def _relax(sdf: SDF, mesh: trimesh.Trimesh, iters: int) -> trimesh.Trimesh:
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
    def unit_face_normals(x: np.ndarray) -> np.ndarray:
        c = np.cross(x[f[:, 1]] - x[f[:, 0]], x[f[:, 2]] - x[f[:, 0]])
        return c / np.maximum(np.linalg.norm(c, axis=1, keepdims=True), 1e-300)

    reference = unit_face_normals(v)
    for it in range(iters):
        old = v
        n = _vertex_normals(v, f, inc)
        d = avg @ v - v
        v = v + 0.5 * (d - (d * n).sum(1, keepdims=True) * n)
        if it % 2 == 1 or it == iters - 1:
            v = _project(sdf, v, normals=n)
        # Undo this step for every vertex of a face that turned by more than ~70 degrees.
        bad = (reference * unit_face_normals(v)).sum(1) < 0.35
        if bad.any():
            idx = np.unique(f[bad])
            v[idx] = old[idx]
    return trimesh.Trimesh(v, f, process=False)


@dataclass(frozen=True)
class _MeshSpec:
    """How to mesh one shape: the face count to aim for and the triangulation style.

    uniform (adaptive=False): marching cubes at the target resolution, relaxed: near-equilateral
    triangles of one size. adaptive: marching cubes at twice the target, relaxed, quadric
    simplification to the target, relaxed again: triangles graded by curvature, smallest angles
    of a few degrees, like decimated scans."""

    target_faces: int
    adaptive: bool


def _implicit_mesh(
    sdf: SDF,
    lo: np.ndarray,
    hi: np.ndarray,
    spec: _MeshSpec,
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
    _check_anchors(sdf, anchors, area, on_surface)
    n_faces = spec.target_faces * (2 if spec.adaptive else 1)
    h = min(float(np.sqrt(3.0 * area / n_faces)), h_max)
    if 3.0 * area / h**2 > _MAX_MC_FACES:
        raise _Reject("thin parts need too fine a grid")
    v, f = _marching_cubes(sdf, lo, hi, h)
    mesh = _clean(v, f)
    if mesh.euler_number != 2 - 2 * genus or not mesh.is_watertight:
        raise _Reject("marching cubes output invalid (wrong genus or fused parts)")
    mesh = _relax(sdf, mesh, iters=4)
    if len(mesh.faces) > (1.15 * spec.target_faces if spec.adaptive else _MAX_FACES):
        mesh = _simplify(mesh, spec.target_faces, genus)
        mesh = _relax(sdf, mesh, iters=6)
    if not _is_valid(mesh, genus):
        raise _Reject("relaxed mesh invalid")
    return mesh, (_project(sdf, anchors, steps=3) if on_surface else anchors)


# --------------------------------------------------------------------------------------------
# Category builders. Each takes (rng, _MeshSpec) and returns (mesh, GT anchor points
# (K, 3), whether the anchors lie on the surface), in a canonical frame; GT mapping, noise,
# pose and checks are applied by generate_shape.
# --------------------------------------------------------------------------------------------
def _build_star(rng: np.random.Generator, spec: _MeshSpec) -> tuple[trimesh.Trimesh, np.ndarray, bool]:
    """Star blob: the surface |p| = r(p / |p|). Returns (mesh, tip points (K, 3), True)."""
    # Each term of r: (axis (3,), height, angular width, exponent); r = 1 + sum h exp(-(t/w)^p)
    # with t the angle to the axis, plus three low-frequency waves (amp, freq, phase, direction).
    n_main = int(rng.integers(3, 8))
    axes = _separated_directions(rng, n_main, np.deg2rad(45.0))
    n_main = len(axes)
    waves = [
        (rng.uniform(0.0, 0.06), rng.uniform(1.0, 3.0), rng.uniform(0, 2 * np.pi), _random_directions(rng, 1)[0])
        for _ in range(3)
    ]
    widths = rng.uniform(0.2, 0.5, n_main)
    bumps = [
        (axes[k], rng.uniform(0.35, 1.3), widths[k], 4.0 if rng.random() < 0.35 else 2.0) for k in range(n_main)
    ]
    # Distractors: short sharp bumps and dents away from the protrusion tips.
    n_small = int(rng.integers(10, 26))
    placed = 0
    for _ in range(20 * n_small):
        if placed == n_small:
            break
        d = _random_directions(rng, 1)[0]
        if (np.arccos(np.clip(axes @ d, -1.0, 1.0)) < 0.8 * widths + 0.25).any():
            continue
        w = rng.uniform(0.06, 0.12)
        bumps.append((d, w * rng.uniform(0.25, 0.6) * (1.0 if rng.random() < 0.6 else -0.7), w, 2.0))
        placed += 1

    b_dir = np.array([b[0] for b in bumps])  # (B, 3)
    b_h = np.array([b[1] for b in bumps])
    b_w = np.array([b[2] for b in bumps])
    b_blunt = np.array([b[3] == 4.0 for b in bumps])
    b_cut = np.cos(np.minimum(3.5 * b_w, np.pi))

    def radius(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """r(u) (N,) at unit directions u (N, 3), and a bound (N,) on its angular gradient."""
        r = np.ones(len(u))
        g = np.zeros(len(u))
        for amp, freq, phase, d in waves:
            r += amp * np.cos(freq * (u @ d) + phase)
            g += amp * freq
        # Only (point, bump) pairs within 3.5 widths of the bump axis (the rest add < 1e-5 h).
        rows, cols = np.nonzero(u @ b_dir.T > b_cut)
        t = np.arccos(np.clip(np.einsum("ij,ij->i", u[rows], b_dir[cols]), -1.0, 1.0)) / b_w[cols]
        t2 = t * t
        blunt = b_blunt[cols]
        e = np.exp(-np.where(blunt, t2 * t2, t2))
        r += np.bincount(rows, weights=e * b_h[cols], minlength=len(u))
        slope = e * np.where(blunt, 4.0 * t2 * t, 2.0 * t) * np.abs(b_h[cols]) / b_w[cols]
        g += np.bincount(rows, weights=slope, minlength=len(u))
        return r, g

    def sdf(p: np.ndarray) -> np.ndarray:
        rho = np.maximum(np.linalg.norm(p, axis=1), 1e-9)
        r, g = radius(p / rho[:, None])
        return (rho - r) / np.sqrt(1.0 + (g / rho) ** 2)

    tips = axes * radius(axes)[0][:, None]
    ext = float(np.abs(tips).max()) + 0.3
    lo, hi = np.full(3, -ext), np.full(3, ext)
    mesh, tips = _implicit_mesh(sdf, lo, hi, spec, genus=0, h_max=0.06, anchors=tips)
    return mesh, tips, True


def _build_creature(rng: np.random.Generator, spec: _MeshSpec) -> tuple[trimesh.Trimesh, np.ndarray, bool]:
    """Limbed creature (body along x, up = z), genus 0. Returns (mesh, GT anchors (K, 3), True)."""
    body = np.array([rng.uniform(0.8, 1.25), rng.uniform(0.33, 0.5), rng.uniform(0.3, 0.45)])
    sdf = _Blend(lambda p: _sd_ellipsoid(p, np.zeros(3), body))
    gt: list[np.ndarray] = []

    # Legs: pairs (or staggered) along the body, hanging down and slightly outwards.
    n_legs = int(rng.choice([2, 3, 4, 4, 4, 5, 6]))
    xs = np.linspace(-0.65, 0.65, (n_legs + 1) // 2) * body[0]
    hips = []
    for i in range(n_legs):
        x = xs[i // 2] + rng.uniform(-0.08, 0.08) * body[0]
        side = 1.0 if i % 2 == 0 else -1.0
        hips.append(np.array([x, side * 0.6 * body[1], -0.55 * body[2]]))
    leg_len = rng.uniform(0.7, 1.2) * body[2] * 2.2
    r_leg = rng.uniform(0.09, 0.14)
    paws = rng.random() < 0.3  # flattened feet: the curvature peaks move to toe and heel
    for hip in hips:
        side = np.sign(hip[1])
        d1 = _unit(np.array([rng.uniform(-0.3, 0.3), side * rng.uniform(0.2, 0.7), -1.0]))
        l1 = leg_len * rng.uniform(0.45, 0.55)
        knee = hip + l1 * d1
        d2 = _unit(np.array([rng.uniform(-0.5, 0.5), side * rng.uniform(-0.1, 0.3), -1.0]))
        l2 = leg_len * rng.uniform(0.45, 0.6)
        foot = knee + l2 * d2
        r1, r2, r3 = r_leg, r_leg * rng.uniform(0.7, 0.9), r_leg * rng.uniform(0.55, 0.75)
        sdf.cone(hip, knee, r1, r2, 0.08)
        sdf.cone(knee, foot, r2, r3, 0.03)
        if paws:
            radii = np.array([rng.uniform(1.6, 2.2), 1.15, 0.75]) * r3
            centre = foot + np.array([0.5 * r3, 0.0, -0.25 * r3])
            sdf.add(lambda p, c=centre, rr=radii: _sd_ellipsoid(p, c, rr), 0.03, centre, 1.5 * radii.max())
            gt.append(centre - np.array([0.0, 0.0, radii[2]]))
        else:
            gt.append(foot + r3 * d2)
    # Neck and head at the front.
    neck_base = np.array([0.85 * body[0], 0.0, 0.3 * body[2]])
    nd = _unit(np.array([rng.uniform(0.3, 1.0), rng.uniform(-0.2, 0.2), rng.uniform(0.4, 1.0)]))
    neck_len = rng.uniform(0.3, 0.7)
    head_c = neck_base + neck_len * nd
    head_r = np.array([rng.uniform(0.22, 0.34), rng.uniform(0.15, 0.22), rng.uniform(0.15, 0.22)])
    r_neck = rng.uniform(0.1, 0.16)
    sdf.cone(neck_base, head_c, r_neck * 1.2, r_neck, 0.1)
    # Head: ellipsoid elongated along the snout direction (rotated into x by construction).
    snout = _unit(np.array([1.0, 0.0, rng.uniform(-0.4, 0.2)]))
    e1 = snout
    e2 = np.array([0.0, 1.0, 0.0])
    e3 = np.cross(e1, e2)
    rot = np.stack([e1, e2, e3])  # rows: local axes
    def head(p: np.ndarray) -> np.ndarray:
        return _sd_ellipsoid((p - head_c) @ rot.T, np.zeros(3), head_r)

    sdf.add(head, 0.08, head_c, 1.5 * head_r.max())
    gt.append(head_c + head_r[0] * snout)
    h_max = min(r_leg * 0.6, 0.05)
    # Ears (half of the creatures): two small tapered horns on top of the head.
    if rng.random() < 0.5:
        length, r_ear = rng.uniform(0.12, 0.22), rng.uniform(0.04, 0.055)
        for side in (1.0, -1.0):
            base = head_c - 0.3 * head_r[0] * snout + side * 0.55 * head_r[1] * e2 + 0.75 * head_r[2] * e3
            d = _unit(e3 + side * rng.uniform(0.3, 0.8) * e2 - rng.uniform(0.1, 0.5) * snout)
            sdf.cone(base, base + length * d, r_ear, 0.5 * r_ear, 0.03)
            gt.append(base + (length + 0.5 * r_ear) * d)
        h_max = min(h_max, 0.8 * r_ear)
    # Tail.
    if rng.random() < 0.6:
        tb = np.array([-0.92 * body[0], 0.0, 0.2 * body[2]])
        td = _unit(np.array([-1.0, rng.uniform(-0.4, 0.4), rng.uniform(-0.3, 0.9)]))
        te = tb + rng.uniform(0.4, 0.8) * td
        rt = rng.uniform(0.035, 0.06)
        sdf.cone(tb, te, rt * 1.6, rt, 0.05)
        gt.append(te + rt * td)
        h_max = min(h_max, 1.1 * rt)
    # Distractors: knobs and dents on the upper body.
    for _ in range(int(rng.integers(3, 11))):
        d = _unit(rng.normal(size=3) * np.array([1.0, 1.0, 0.6]) + np.array([0, 0, 0.5]))
        rk = rng.uniform(0.04, 0.08)
        sdf.sphere(d / np.linalg.norm(d / body) + rng.uniform(0.0, 0.4) * rk * d, rk, 0.02)
    for _ in range(int(rng.integers(0, 5))):
        d = _unit(rng.normal(size=3))
        sdf.sphere(d / np.linalg.norm(d / body) + 0.04 * d, rng.uniform(0.07, 0.11), 0.02, subtract=True)

    gt_arr = np.array(gt)
    lo = np.minimum(gt_arr.min(0), -body) - 0.4
    hi = np.maximum(gt_arr.max(0), body) + 0.4
    mesh, gt_arr = _implicit_mesh(sdf, lo, hi, spec, genus=0, h_max=h_max, anchors=gt_arr)
    return mesh, gt_arr, True


def _ring(n: int, z: float, phase: float = 0.0) -> np.ndarray:
    """n points (n, 3) evenly spaced on the unit circle at height z."""
    a = phase + 2.0 * np.pi * np.arange(n) / n
    return np.stack([np.cos(a), np.sin(a), np.full(n, z)], axis=1)


def _polyhedron_vertices(rng: np.random.Generator) -> np.ndarray:
    """Corners (K, 3), 4 <= K <= 10, of a random convex polyhedron of size about 1."""
    kind = rng.choice(["tetra", "box", "octa", "prism3", "prism5", "pyramid4", "pyramid5", "bipyramid3"])
    if kind == "tetra":
        v = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float) / np.sqrt(3)
    elif kind == "box":
        v = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) / np.sqrt(3)
    elif kind == "octa":
        v = np.concatenate([np.eye(3), -np.eye(3)])
    elif kind == "prism3":
        v = np.concatenate([_ring(3, -0.6), _ring(3, 0.6)])
    elif kind == "prism5":
        v = np.concatenate([_ring(5, -0.55), _ring(5, 0.55)])
    elif kind == "pyramid4":
        v = np.concatenate([_ring(4, -0.5, phase=np.pi / 4), [[0, 0, 0.9]]])
    elif kind == "pyramid5":
        v = np.concatenate([_ring(5, -0.5), [[0, 0, 0.9]]])
    else:  # bipyramid3
        v = np.concatenate([_ring(3, 0.0), [[0, 0, 1.0], [0, 0, -1.0]]])
    v = v * rng.uniform(0.7, 1.3, 3) + rng.normal(scale=0.04, size=v.shape)
    return v - v.mean(0)


def _build_polyhedron(rng: np.random.Generator, spec: _MeshSpec) -> tuple[trimesh.Trimesh, np.ndarray, bool]:
    """Rounded polyhedron, genus 0. Returns (mesh, sharp corners (K, 3), False): the corners lie
    off the rounded surface, their GT vertex is simply the nearest one."""
    corners = _polyhedron_vertices(rng)
    hull = trimesh.convex.convex_hull(corners)
    if len(hull.vertices) != len(corners):
        raise _Reject("a corner is not extreme")
    normals = np.array(hull.face_normals)
    offsets = np.einsum("ij,ij->i", normals, hull.triangles[:, 0])
    # Merge (nearly) coplanar hull triangles into one plane each.
    keys = np.round(np.concatenate([normals, offsets[:, None]], 1), 6)
    _, first = np.unique(keys, axis=0, return_index=True)
    normals, offsets = normals[first], offsets[first]
    rho = rng.uniform(0.03, 0.07)

    def planes(p: np.ndarray) -> np.ndarray:
        z = (p @ normals.T - offsets) / rho
        zmax = z.max(axis=1, keepdims=True)
        return rho * (zmax[:, 0] + np.log(np.exp(z - zmax).sum(axis=1)))

    # Distractors on the faces: small dents (or studs), away from the corners.
    sdf = _Blend(planes)
    tri_area = hull.area_faces / hull.area_faces.sum()
    for _ in range(int(rng.integers(3, 10))):
        for _try in range(30):
            fi = rng.choice(len(hull.faces), p=tri_area)
            b = rng.dirichlet([2.0, 2.0, 2.0])
            pt = b @ hull.triangles[fi]
            if np.linalg.norm(corners - pt, axis=1).min() > 0.3:
                n = hull.face_normals[fi]
                r = rng.uniform(0.04, 0.08)
                dent = rng.random() < 0.7
                depth = rng.uniform(0.4, 0.7) * r  # how deep the pit / how high the stud
                sdf.sphere(pt + n * (r - depth if dent else depth - r), r, 0.02, subtract=dent)
                break

    lo, hi = corners.min(0) - 0.2, corners.max(0) + 0.2
    mesh, corners = _implicit_mesh(sdf, lo, hi, spec, genus=0, h_max=0.04, anchors=corners, on_surface=False)
    return mesh, corners, False


class _Profile:
    """Radius of a surface of revolution as a function of height z in [0, height].

    A monotone cubic through ``radii`` (n,) at even heights plus narrow Gaussian rings
    (ridges a > 0, grooves a < 0); constant beyond the ends."""

    def __init__(self, rng: np.random.Generator, height: float, radii: np.ndarray, n_rings: int):
        self.height = height
        self.base = PchipInterpolator(np.linspace(0.0, height, len(radii)), radii)
        self.slope = self.base.derivative()
        self.rings = [
            (
                rng.uniform(0.15, 0.9) * height,
                rng.uniform(0.025, 0.05) * (1 if rng.random() < 0.7 else -1),
                rng.uniform(0.015, 0.03),
            )
            for _ in range(n_rings)
        ]

    def __call__(self, z: np.ndarray) -> np.ndarray:
        """r(z), same shape as z."""
        return self.with_slope(np.asarray(z, dtype=np.float64))[0]

    def with_slope(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(r(z), dr/dz (z)), each of z's shape."""
        inside = (z > 0.0) & (z < self.height)
        zc = np.clip(z, 0.0, self.height)
        r = self.base(zc)
        dr = np.where(inside, self.slope(zc), 0.0)
        for zr, a, s in self.rings:
            u = (zc - zr) / s
            g = a * np.exp(-0.5 * u * u)
            r = r + g
            dr = dr - np.where(inside, g * u / s, 0.0)
        return r, dr


def _revolved_sdf(rho: np.ndarray, r: np.ndarray, slope: np.ndarray) -> np.ndarray:
    """Approximate distance to the surface of revolution rho = r(z): (rho - r) / sqrt(1 + r'^2),
    from the distance to the axis rho (N,), the radius r (N,) and its slope (N,) at the points."""
    return (rho - r) / np.sqrt(1.0 + slope * slope)


def _build_vase(rng: np.random.Generator, spec: _MeshSpec) -> tuple[trimesh.Trimesh, np.ndarray, bool]:
    """Vase about the z axis, base at z = 0, genus 0. Returns (mesh, GT anchors (K, 3), True)."""
    H = rng.uniform(1.4, 2.4)
    radii = np.concatenate([[rng.uniform(0.3, 0.55)], rng.uniform(0.25, 0.8, 3), [rng.uniform(0.15, 0.5)]])
    r = _Profile(rng, H, radii, int(rng.integers(1, 5)))
    k_rim = rng.uniform(0.03, 0.08)
    style = rng.choice(["closed", "knob", "open"])
    wall = rng.uniform(0.12, 0.18)
    floor = rng.uniform(0.3, 0.45)  # thick, so base centre and cavity floor are well apart
    knob_r = rng.uniform(0.08, 0.14)
    n_feet = int(rng.choice([3, 4])) if rng.random() < 0.3 else 0
    foot_r = rng.uniform(0.07, 0.11)
    foot_ph = rng.uniform(0, 2 * np.pi)
    r0 = float(r(np.array([0.0]))[0])
    feet = list(0.8 * r0 * _ring(n_feet, 0.0, phase=foot_ph) * np.array([1.0, 1.0, 0.0])) if n_feet else []
    r_top = float(r(np.array([H]))[0])
    if style == "open" and r_top - wall < 0.12:
        raise _Reject("mouth too narrow for an open vase")

    def sdf(p: np.ndarray) -> np.ndarray:
        z = p[:, 2]
        rho = np.hypot(p[:, 0], p[:, 1])
        rz, slope = r.with_slope(z)
        f = _smax(_smax(_revolved_sdf(rho, rz, slope), -z, k_rim), z - H, k_rim)
        if style == "open":
            inner = _smax(_revolved_sdf(rho, rz - wall, slope), floor - z, 0.03)
            f = _smax(f, -inner, 0.03)
        elif style == "knob":
            f = _smin(f, _sd_sphere(p, np.array([0.0, 0.0, H + 0.6 * knob_r]), knob_r), 0.04)
        for c in feet:
            f = _smin(f, _sd_sphere(p, c, foot_r), 0.04)
        return f

    gt = [np.array([0.0, 0.0, 0.0])]
    if style == "closed":
        gt.append(np.array([0.0, 0.0, H]))
    elif style == "knob":
        gt.append(np.array([0.0, 0.0, H + 1.6 * knob_r]))
    else:
        gt.append(np.array([0.0, 0.0, floor]))
    gt += [c - np.array([0.0, 0.0, foot_r]) for c in feet]
    rmax = float(r(np.linspace(0, H, 200)).max())
    lo = np.array([-rmax, -rmax, -foot_r]) - 0.1
    hi = np.array([rmax, rmax, H + 2 * knob_r]) + 0.1
    h_max = wall / 1.8 if style == "open" else 0.1
    gt_arr = np.array(gt)
    mesh, gt_arr = _implicit_mesh(sdf, lo, hi, spec, genus=0, h_max=h_max, anchors=gt_arr)
    return mesh, gt_arr, True


def _build_mug(rng: np.random.Generator, spec: _MeshSpec) -> tuple[trimesh.Trimesh, np.ndarray, bool]:
    """Mug with 1 or 2 handles (genus 1 or 2). Returns (mesh, GT anchors (K, 3), True)."""
    H = rng.uniform(0.9, 1.5)
    r_mid = rng.uniform(0.35, 0.55)
    taper = rng.uniform(-0.12, 0.12)
    radii = r_mid + taper * np.linspace(-1, 1, 5) + rng.uniform(-0.03, 0.03, 5)
    r = _Profile(rng, H, radii, int(rng.integers(0, 3)))
    wall = rng.uniform(0.09, 0.14)
    floor = rng.uniform(0.1, 0.16)
    k_rim = rng.uniform(0.02, 0.05)
    n_handles = 2 if rng.random() < 0.25 else 1
    phi0 = rng.uniform(0, 2 * np.pi)
    zc = rng.uniform(0.45, 0.55) * H
    R = rng.uniform(0.25, 0.36) * H  # vertical half-extent of the handle loop
    ell = rng.uniform(0.6, 1.0)  # horizontal / vertical ratio
    rt = rng.uniform(0.06, 0.09)
    zz = np.linspace(zc - R, zc + R, 50)
    r_wall = float(r(zz).mean())
    handles = []
    for i in range(n_handles):
        phi = phi0 + np.pi * i
        e_r, e_t = np.array([np.cos(phi), np.sin(phi), 0.0]), np.array([-np.sin(phi), np.cos(phi), 0.0])
        handles.append((e_r, e_t))

    def handle_sdf(p: np.ndarray, e_r: np.ndarray, e_t: np.ndarray, mid_wall: np.ndarray) -> np.ndarray:
        x = p @ e_r - r_wall  # radial offset from the wall
        y = p @ e_t  # out of the handle plane
        z = p[:, 2] - zc
        ring = np.hypot(x / ell, z) - R
        d = np.hypot(ring * np.sqrt(ell), y) - rt  # approximate tube around an ellipse
        # Keep the part outside the middle of the wall (follows the wall's curvature).
        return _smax(d, -mid_wall, 0.01)

    def sdf(p: np.ndarray) -> np.ndarray:
        z = p[:, 2]
        rho = np.hypot(p[:, 0], p[:, 1])
        rz, slope = r.with_slope(z)
        outer = _smax(_smax(_revolved_sdf(rho, rz, slope), -z, k_rim), z - H, k_rim)
        inner = _smax(_revolved_sdf(rho, rz - wall, slope), floor - z, 0.03)
        f = _smax(outer, -inner, k_rim)
        mid_wall = _revolved_sdf(rho, rz - 0.5 * wall, slope)
        for e_r, e_t in handles:
            f = _smin(f, handle_sdf(p, e_r, e_t, mid_wall), 0.04)
        return f

    gt = [np.array([0.0, 0.0, 0.0])]
    if n_handles == 1:  # the point of the lip opposite the handle
        gt.append(-handles[0][0] * (float(r(np.array([H]))[0]) - 0.5 * wall) + np.array([0.0, 0.0, H]))
    for e_r, _ in handles:
        gt.append(e_r * (r_wall + ell * R + rt) + np.array([0, 0, zc]))
        # Where the centre ellipse meets the outer wall (x offset from the wall = 0 -> z = zc +- R).
        for sgn in (1.0, -1.0):
            zj = zc + sgn * R
            gt.append(e_r * float(r(np.array([zj]))[0]) + np.array([0, 0, zj]))
    rmax = float(r(np.linspace(0, H, 200)).max()) + ell * R + rt
    lo = np.array([-rmax, -rmax, 0.0]) - 0.1
    hi = np.array([rmax, rmax, H]) + 0.1
    gt_arr = np.array(gt)
    h_max = min(wall / 2.2, rt / 1.4)
    mesh, gt_arr = _implicit_mesh(sdf, lo, hi, spec, genus=n_handles, h_max=h_max, anchors=gt_arr)
    return mesh, gt_arr, True


def _build_hand(rng: np.random.Generator, spec: _MeshSpec) -> tuple[trimesh.Trimesh, np.ndarray, bool]:
    """Hand: palm in the x-y plane (fingers along +y, back of hand +z).

    Genus 0. Returns (mesh, GT anchors (K, 3), True)."""
    half = np.array([rng.uniform(0.38, 0.48), rng.uniform(0.42, 0.52), rng.uniform(0.1, 0.13)])
    sdf = _Blend(lambda p: _sd_round_box(p, half, 0.08))
    gt: list[np.ndarray] = []
    n_fingers = 4 if rng.random() < 0.8 else 3
    r_f = rng.uniform(0.07, 0.09)
    xs = np.linspace(-1, 1, n_fingers) * (half[0] - r_f * 1.1)
    r_f = min(r_f, 0.36 * (xs[1] - xs[0]))  # keep a gap of at least 0.28 x spacing between fingers
    spread = rng.uniform(0.05, 0.25)
    up = np.array([0.0, 0.0, 1.0])
    joints_all = []
    for i, x in enumerate(xs):
        ang = spread * (x / half[0])
        d = np.array([np.sin(ang), np.cos(ang), 0.0])
        length = rng.uniform(0.65, 0.95) * (1.0 - 0.25 * abs(x / half[0]))
        p0 = np.array([x, half[1] - 0.05, 0.0])
        pts, rads = [p0], [r_f]
        for seg in (0.45, 0.3, 0.25):
            d = _rotate_towards(d, -up, rng.uniform(0.0, 0.4))
            pts.append(pts[-1] + seg * length * d)
            rads.append(rads[-1] * 0.9)
        for a, b, ra, rb in zip(pts[:-1], pts[1:], rads[:-1], rads[1:]):
            sdf.cone(a, b, ra, rb, 0.015)
        gt.append(pts[-1] + rads[-1] * d)
        joints_all.append((pts, rads))
    # Thumb from the side of the palm, pointing out and up.
    side = 1.0 if rng.random() < 0.5 else -1.0
    p0 = np.array([side * (half[0] - 0.1), -0.1 * half[1], -0.02])
    d = _unit(np.array([side * 1.0, rng.uniform(0.6, 1.2), rng.uniform(-0.6, 0.0)]))
    pts, rads = [p0], [r_f * 1.3]
    for seg in (0.3, 0.25, 0.22):
        pts.append(pts[-1] + seg * d)
        rads.append(rads[-1] * 0.85)
        d = _rotate_towards(d, np.array([0.0, 1.0, -0.5]), rng.uniform(0.0, 0.35))
    for a, b, ra, rb in zip(pts[:-1], pts[1:], rads[:-1], rads[1:]):
        sdf.cone(a, b, ra, rb, 0.03)
    last = _unit(pts[-1] - pts[-2])
    gt.append(pts[-1] + rads[-1] * last)
    # Forearm stub.
    fl = rng.uniform(0.35, 0.8)
    fr = rng.uniform(0.17, 0.23)
    a, b = np.array([0.0, -half[1] + 0.1, 0.0]), np.array([0.0, -half[1] - fl, 0.0])
    sdf.cone(a, b, fr, fr * 0.9, 0.12)
    gt.append(b + np.array([0.0, -fr * 0.9, 0.0]))
    # Distractors: knuckle bumps on the back of the hand and of the middle finger joints, and
    # sometimes a bracelet (a ridge ring) around the forearm.
    for pts, rads in joints_all:
        if rng.random() < 0.85:
            sdf.sphere(pts[0] + np.array([0.0, -0.04, half[2] - 0.015]), rng.uniform(0.035, 0.055), 0.015)
        if rng.random() < 0.6:
            dj = _unit(pts[2] - pts[1])
            dorsal = _unit(up - np.dot(up, dj) * dj)
            sdf.sphere(pts[1] + 0.75 * rads[1] * dorsal, rng.uniform(0.35, 0.5) * rads[1], 0.015)
    if rng.random() < 0.4:
        yb, rb, tb = b[1] + rng.uniform(0.25, 0.6) * fl, fr * 0.93, rng.uniform(0.025, 0.04)
        def bracelet(p: np.ndarray) -> np.ndarray:
            return np.hypot(np.hypot(p[:, 0], p[:, 2]) - rb, p[:, 1] - yb) - tb

        sdf.add(bracelet, 0.01, np.array([0.0, yb, 0.0]), rb + tb)

    gt_arr = np.array(gt)
    lo = np.minimum(gt_arr.min(0), -half) - 0.3
    hi = np.maximum(gt_arr.max(0), half) + 0.3
    gap = (xs[1] - xs[0]) - 2 * r_f if n_fingers > 1 else r_f
    mesh, gt_arr = _implicit_mesh(sdf, lo, hi, spec, genus=0, h_max=min(r_f / 2.2, gap / 1.6), anchors=gt_arr)
    return mesh, gt_arr, True


# Per category: builder, range of target face counts (drawn log-uniformly), and the share of
# shapes meshed adaptively (simplified) rather than uniformly. Vases and mugs are always
# uniform: simplification would leave their flat bases (where GT points lie) with a handful of
# huge triangles and no vertex near the landmark.
_BUILDERS = {
    "star": (_build_star, (1500, 8000), 0.4),
    "creature": (_build_creature, (2000, 8000), 0.4),
    "polyhedron": (_build_polyhedron, (1500, 8000), 0.4),
    "vase": (_build_vase, (1500, 8000), 0.0),
    "mug": (_build_mug, (3000, 8000), 0.0),
    "hand": (_build_hand, (2500, 8000), 0.4),
}


# --------------------------------------------------------------------------------------------
# Post-processing: GT mapping, noise, pose, checks
# --------------------------------------------------------------------------------------------
def _gt_indices(mesh: trimesh.Trimesh, anchors: np.ndarray, on_surface: bool) -> np.ndarray:
    """Map GT anchor points (K, 3) to vertex indices (K,), checking count and spacing.

    With on_surface, the anchors must lie close to the mesh (guards against a part that was
    swallowed by another one)."""
    v = np.asarray(mesh.vertices)
    idx = _nearest_vertex(v, anchors)
    if len(np.unique(idx)) != len(idx) or not 2 <= len(idx) <= 10:
        raise _Reject("GT count")
    pts = v[idx]
    dist = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(idx)) * 1e9
    if dist.min() < _GT_MIN_SPACING * np.sqrt(mesh.area):
        raise _Reject("GT points too close")
    tol = max(_GT_MAX_OFFSET * np.sqrt(mesh.area), float(mesh.edges_unique_length.mean()))
    if on_surface and np.linalg.norm(pts - anchors, axis=1).max() > tol:
        raise _Reject("GT anchor off the surface")
    return idx


_NOISE_DIAG = (0.0005, 0.0025)  # normal-noise standard deviation, fraction of the bbox diagonal
_NOISE_EDGE_CAP = 0.1  # ... and at most this fraction of the vertex's mean edge length


def _add_noise(rng: np.random.Generator, mesh: trimesh.Trimesh) -> np.ndarray:
    """Vertices (V, 3) moved along their normals by Gaussian noise.

    Standard deviation drawn per shape in ``_NOISE_DIAG`` x bounding-box diagonal and capped per
    vertex at ``_NOISE_EDGE_CAP`` x its mean edge length, so small triangles never fold."""
    v = np.asarray(mesh.vertices)
    diag = float(np.linalg.norm(v.max(0) - v.min(0)))
    e = np.asarray(mesh.edges_unique)
    length = np.asarray(mesh.edges_unique_length)
    deg = np.bincount(e.ravel(), minlength=len(v))
    mean_edge = np.bincount(e.ravel(), weights=np.repeat(length, 2), minlength=len(v)) / deg
    sigma = np.minimum(rng.uniform(*_NOISE_DIAG) * diag, _NOISE_EDGE_CAP * mean_edge)
    return v + np.asarray(mesh.vertex_normals) * (sigma * rng.normal(size=len(v)))[:, None]


def generate_shape(index: int, *, seed: int = 0, n_shapes: int = 400) -> SyntheticShape:
    """Shape number ``index`` of the dataset.

    Depends only on (index, seed); ``n_shapes`` is accepted for the API (it fixes nothing about
    a single shape) and checked. Category = ``CATEGORIES[index % len(CATEGORIES)]``.

    Returns a SyntheticShape with vertices (V, 3) float64, faces (F, 3) int64 and gt_points (K,)
    int64, K in [2, 10]."""
    if not 0 <= index < n_shapes:
        raise IndexError(f"index {index} outside [0, {n_shapes})")
    category = CATEGORIES[index % len(CATEGORIES)]
    build, (f_lo, f_hi), adaptive_share = _BUILDERS[category]
    rng = np.random.default_rng(np.random.SeedSequence([seed, index]))
    for _attempt in range(50):
        n_faces = int(np.exp(rng.uniform(np.log(f_lo), np.log(f_hi))))
        spec = _MeshSpec(n_faces, bool(rng.random() < adaptive_share))
        try:
            mesh, anchors, on_surface = build(rng, spec)
            gt_idx = _gt_indices(mesh, np.asarray(anchors, dtype=np.float64), on_surface)
            break
        except _Reject:
            continue
    else:  # pragma: no cover - would mean a builder is broken for this seed
        raise RuntimeError(f"could not generate a valid {category} for index={index}, seed={seed}")

    faces = np.array(mesh.faces, dtype=np.int64)
    v = _add_noise(rng, mesh)
    # Pose: centre, normalise to bounding-box diagonal 2, then random scale, rotation, shift.
    v = v - 0.5 * (v.max(0) + v.min(0))
    v = v * (2.0 / np.linalg.norm(v.max(0) - v.min(0)))
    rot = Rotation.random(random_state=rng).as_matrix()
    v = (v @ rot.T) * rng.uniform(0.5, 2.0) + rng.uniform(-1.0, 1.0, 3)
    v = np.ascontiguousarray(v, dtype=np.float64)
    v.setflags(write=False)
    faces.setflags(write=False)
    gt_idx = np.ascontiguousarray(gt_idx, dtype=np.int64)
    gt_idx.setflags(write=False)
    return SyntheticShape(
        mesh_id=f"{category}-{index:04d}", category=category, vertices=v, faces=faces, gt_points=gt_idx
    )


def generate_dataset(n_shapes: int = 400, *, seed: int = 0) -> list[SyntheticShape]:
    """All ``n_shapes`` shapes, in index order (about equal counts per category)."""
    return [generate_shape(i, seed=seed, n_shapes=n_shapes) for i in range(n_shapes)]
