"""Synthetic v1: the deterministic six-category Schelling-point dataset (no download, generated from a seed).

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

import numpy as np
from scipy.spatial.transform import Rotation

from shapes.synthetic import portable as pm
from shapes.synthetic.finish import add_normal_noise, first_valid, gt_indices
from shapes.synthetic.meshing import MeshSpec
from shapes.synthetic.shape import SyntheticShape, frozen_shape
from shapes.synthetic.v1_limbs import build_creature, build_hand, build_star
from shapes.synthetic.v1_solids import build_mug, build_polyhedron, build_vase

__all__ = ["CATEGORIES", "CATEGORY_DESCRIPTIONS", "generate_shape", "generate_dataset"]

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


# huge triangles and no vertex near the landmark.
_BUILDERS = {
    "star": (build_star, (1500, 8000), 0.4),
    "creature": (build_creature, (2000, 8000), 0.4),
    "polyhedron": (build_polyhedron, (1500, 8000), 0.4),
    "vase": (build_vase, (1500, 8000), 0.0),
    "mug": (build_mug, (3000, 8000), 0.0),
    "hand": (build_hand, (2500, 8000), 0.4),
}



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
    def draw():
        n_faces = int(pm.exp(rng.uniform(pm.log(f_lo), pm.log(f_hi))))
        spec = MeshSpec(n_faces, bool(rng.random() < adaptive_share))
        mesh, anchors, on_surface = build(rng, spec)
        return mesh, gt_indices(mesh, np.asarray(anchors, dtype=np.float64), on_surface)

    mesh, gt_idx = first_valid(draw, attempts=50, what=f"{category} for index={index}, seed={seed}")
    faces = np.array(mesh.faces, dtype=np.int64)
    v = add_normal_noise(rng, mesh)
    # Pose: centre, normalise to bounding-box diagonal 2, then random scale, rotation, shift.
    v = v - 0.5 * (v.max(0) + v.min(0))
    v = v * (2.0 / pm.norm(v.max(0) - v.min(0)))
    rot = Rotation.random(random_state=rng).as_matrix()
    v = pm.transform(v, rot) * rng.uniform(0.5, 2.0) + rng.uniform(-1.0, 1.0, 3)
    return frozen_shape(category, index, v, faces, gt_idx)


def generate_dataset(n_shapes: int = 400, *, seed: int = 0) -> list[SyntheticShape]:
    """All ``n_shapes`` shapes, in index order (about equal counts per category)."""
    return [generate_shape(i, seed=seed, n_shapes=n_shapes) for i in range(n_shapes)]
