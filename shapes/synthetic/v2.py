"""Synthetic v2: the default dataset, built to resemble the real Schelling / feature-point collections.

Why a v2
--------
On v1 (``shapes.synthetic.v1``) the learned methods ranked the opposite way from a held-out set
of real meshes with human landmarks. v1 differs from the real collections (the SHREC 2007
watertight meshes of Chen et al. 2012 and their feature-point annotations) in four ways that
v2 removes, each a named parameter below:

- **Pose** (``V2Options.pose``): the real classes are consistently posed (upright, facing one
  way); v1 rotated every shape at random. v2 builds every category in one canonical frame
  (up +z, front +x) and turns it by at most ``POSE_JITTER_DEG``. Rotation robustness is a
  perturbation to measure, not a property of the data (``pose="random"`` restores v1's).
- **Landmarks** (``V2Options.landmarks``): people pick a median of 16 points per mesh (2-36),
  interior ones too: joints, waists, junctions of parts, centres of a chest or a seat, a
  plier's pivot. v1 had 2-10 per shape, nearly all extremities. v2's rules (``assembly``)
  label every landmark extremity / joint / junction / centre / corner; ``"extremities"`` keeps
  v1's kinds (free ends and corners; a base centre where fewer than 2 remain).
- **Categories**: 16 classes that mirror the real 19-20 (human, four-legged animal, ant,
  octopus, bird, fish, hand, airplane, plier, chair, table, glasses, cup, vase, spring,
  mechanical part); the real bust, teddy, armadillo and bearing have no counterpart.
- **Resolution and triangles** (``V2Options.resolution``): the real meshes have a median of
  18k faces (1.5k-56k) and modelling-tool triangulations with long thin triangles. v2 draws
  the face count from ``FACE_RANGES`` (a share of the meshes above 12k) and one of three
  triangulations (``TRIANGULATION_SHARES``): relaxed (near-equilateral), graded (quadric
  simplification: decimated-scan triangles of a few degrees) and stretched (marching cubes on a
  grid ``STRETCH_RANGE`` times coarser along one axis: strips of long thin triangles).
  ``"v1"`` restores v1's face range and triangulation mix; ``"real-size"`` draws the real
  collection's face counts (half 4k-18k, half 18k-56k; the marching-cubes cap grows with the
  target, so every draw of ``"real-like"`` is unchanged).

Construction
------------
Shape ``i`` has category ``CATEGORIES[i % 16]`` and four independent random streams seeded by
``(seed, i, 2, stream)``: the shape's parameters, its mesh spec, its noise, its pose. So the
ablations change one thing: the same shape with another pose, landmark rule or mesh. Each
builder assembles parts (``assembly.Assembly``) in the canonical frame, with distractors
(knobs and dents on large parts, creases, rims) as in v1; the field is meshed by
``meshing.implicit_mesh`` and checked (watertight, oriented, one component, the category's
genus). Landmarks are rays from inside a part to the surface, mapped to the nearest vertex; two
closer than 0.06 sqrt(area) keep the one of higher ``assembly.KIND_PRIORITY`` (a draw is
redrawn only when fewer than 2 remain). Then v1's mild normal noise, the pose, a normalisation
to bounding-box diagonal 2, a scale in ``SCALE_RANGE`` and a shift in [-1, 1]^3. Bit-identical
on one machine and library stack.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from shapes.synthetic import portable as pm
from shapes.synthetic import v2_creatures as creatures
from shapes.synthetic import v2_objects as objects
from shapes.synthetic.assembly import KIND_PRIORITY
from shapes.synthetic.finish import add_normal_noise, first_valid, select_landmarks
from shapes.synthetic.meshing import MeshSpec
from shapes.synthetic.shape import SyntheticShape, frozen_shape

__all__ = ["CATEGORIES", "CATEGORY_DESCRIPTIONS", "V2Options", "generate_shape"]

POSE_JITTER_DEG = 5.0  # canonical pose turned about a random axis by at most this angle
SCALE_RANGE = (0.5, 2.0)  # uniform scale after normalisation to bounding-box diagonal 2
MAX_GT = 40  # the real collections: 2-36 per mesh
# landmarks="extremities" keeps v1's kinds of GT: free ends and the corners of box-like parts
# (v1's polyhedra), and the centres only where fewer than 2 remain (v1's vases and mugs).
V1_LIKE_KINDS = ("extremity", "corner")
# (share of meshes, (fewest, most) target faces drawn log-uniformly)
FACE_RANGES = {"real-like": ((0.6, (2500, 12000)), (0.4, (12000, 36000))),
               "real-size": ((0.5, (4000, 18000)), (0.5, (18000, 56000))),
               "v1": ((1.0, (1500, 8000)),)}
# share of the relaxed, graded and stretched triangulations
TRIANGULATION_SHARES = {"real-like": (0.5, 0.3, 0.2), "real-size": (0.5, 0.3, 0.2), "v1": (0.6, 0.4, 0.0)}
STRETCH_RANGE = (2.5, 4.0)
MAX_MC_FACES = 90000  # a draw whose thin parts need a finer marching-cubes mesh is redrawn
SIMPLIFY_ABOVE = 1.3  # a relaxed or stretched mesh above this x its target is simplified to it

BUILDERS = {
    "human": creatures.build_humanoid,
    "fourleg": creatures.build_fourleg,
    "ant": creatures.build_insect,
    "octopus": creatures.build_octopus,
    "bird": creatures.build_bird,
    "fish": creatures.build_fish,
    "hand": creatures.build_hand,
    "airplane": objects.build_airplane,
    "plier": objects.build_plier,
    "chair": objects.build_chair,
    "table": objects.build_table,
    "glasses": objects.build_glasses,
    "cup": objects.build_cup,
    "vase": objects.build_vase,
    "spring": objects.build_spring,
    "mech": objects.build_mech,
}
CATEGORIES: tuple[str, ...] = tuple(BUILDERS)

CATEGORY_DESCRIPTIONS: dict[str, str] = {
    "human": "standing person facing +x, arms raised 15-80 deg, bent elbows and knees. GT: top of the head, "
             "nose, hands, toes, heels (extremities); elbows, knees (joints); shoulders, crotch (junctions); "
             "chest, navel (centres).",
    "fourleg": "four-legged animal, head towards +x. GT: hooves, snout, ear tips, tail tip; knees; tail base; "
               "middle of the back, belly.",
    "ant": "ant: head, thorax, thin waist, abdomen, six jointed legs, two elbowed antennae. GT: feet, antenna "
           "tips, mandibles, abdomen tip; knees, antenna elbows; waist; top of the thorax.",
    "octopus": "mantle over eight tentacles spread on the ground, curled at the tips. GT: tentacle tips, top of "
               "the mantle, eyes; mouth (centre, between the tentacles).",
    "bird": "bird on two legs, wings spread or half folded. GT: beak, top of the head, wing tips, tail tip, "
            "feet; wing wrists, knees; shoulders.",
    "fish": "laterally flat fish along +x, forked tail. GT: mouth, tail tips, dorsal, anal and pectoral fin "
            "tips; the fork of the tail; eyes.",
    "hand": "palm in x-y, four fingers of three phalanges along +y, thumb, forearm stub. GT: finger and thumb "
            "tips, forearm end; knuckles, finger joints, thumb joint; back of the wrist; palm centre.",
    "airplane": "airliner along +x: swept wings with engines, stabilisers, fin. GT: nose, tail cone, wing, "
                "stabiliser and fin tips; wing roots; engine intakes.",
    "plier": "pliers lying flat, jaws towards +x. GT: jaw tips, handle ends; handle bends; jaw roots; the "
             "pivot on both faces.",
    "chair": "four-legged chair facing +x, solid back or a framed back with an opening (genus 1). GT: feet; "
             "seat and back-rest corners; seat centre, back-rest (or top-rail) centre.",
    "table": "rectangular top on four legs. GT: feet; corners of the top; the legs just under the top; centre "
             "of the top.",
    "glasses": "spectacles facing +x: two lens rims (genus 2), bridge, temples bent down at the ears. GT: "
               "temple ends; ear bends; hinges; tops and bottoms of the rims; bridge.",
    "cup": "cup about +z with one handle towards +y (genus 1). GT: handle apex; lip above and opposite the "
           "handle; inner joins of the handle; centres of the base and of the cavity floor.",
    "vase": "v1's vase (solid of revolution, closed / knob / open, maybe on feet). GT: base centre, top "
            "landmark, feet.",
    "spring": "coil spring about +z, 3.5-6.5 turns, straight tangent ends. GT: the two wire ends.",
    "mech": "machined block with a cylindrical boss and a through hole (genus 1). GT: the eight corners, the "
            "top of the boss.",
}


@dataclass(frozen=True)
class V2Options:
    """The ablatable choices of v2 (defaults: the v2 dataset)."""

    pose: str = "canonical"  # or "random": a uniform random rotation, as v1
    landmarks: str = "all"  # or "extremities": v1's kinds only (see V1_LIKE_KINDS)
    resolution: str = "real-like"  # or "v1": v1's face range and triangulations; "real-size": the real counts

    def __post_init__(self) -> None:
        for name, allowed in (("pose", ("canonical", "random")), ("landmarks", ("all", "extremities")),
                              ("resolution", tuple(FACE_RANGES))):
            if getattr(self, name) not in allowed:
                raise ValueError(f"synthetic v2 option {name}={getattr(self, name)!r}: expected one of "
                                 f"{', '.join(allowed)}")


def _v1_like(kinds) -> list[int]:
    """Indices of the rules landmarks="extremities" keeps (V1_LIKE_KINDS; centres too where
    fewer than 2 remain, as v1's vases and mugs)."""
    keep = [i for i, kind in enumerate(kinds) if kind in V1_LIKE_KINDS]
    return keep if len(keep) >= 2 else [i for i, kind in enumerate(kinds) if kind in V1_LIKE_KINDS + ("centre",)]


def _stream(seed: int, index: int, which: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, index, 2, which]))


def draw_mesh_spec(rng: np.random.Generator, resolution: str) -> MeshSpec:
    """The face count and triangulation of one mesh (see FACE_RANGES, TRIANGULATION_SHARES)."""
    ranges = FACE_RANGES[resolution]
    band = ranges[int(rng.choice(len(ranges), p=[share for share, _ in ranges]))][1]
    target = int(pm.exp(rng.uniform(pm.log(band[0]), pm.log(band[1]))))
    style = int(rng.choice(3, p=TRIANGULATION_SHARES[resolution]))
    mc_cap = max(MAX_MC_FACES, int(2.5 * target))  # the cap of "real-like" for every one of its targets
    if style == 0:  # relaxed
        return MeshSpec(target, adaptive=False, max_faces=int(SIMPLIFY_ABOVE * target), max_mc_faces=mc_cap,
                        check_spacing=False)
    if style == 1:  # graded: decimated, its slivers kept
        return MeshSpec(target, adaptive=True, max_mc_faces=mc_cap, relax_after_simplify=0,
                        check_spacing=False)
    return MeshSpec(target, adaptive=False, stretch=float(rng.uniform(*STRETCH_RANGE)),  # stretched
                    stretch_axis=int(rng.integers(3)), max_faces=int(SIMPLIFY_ABOVE * target),
                    max_mc_faces=mc_cap, relax_iters=1, relax_after_simplify=0, check_spacing=False)


def draw_pose(rng: np.random.Generator, pose: str) -> np.ndarray:
    if pose == "random":
        return Rotation.random(random_state=rng).as_matrix()
    axis = rng.normal(size=3)
    angle = np.deg2rad(POSE_JITTER_DEG) * rng.uniform(0.0, 1.0)
    return Rotation.from_rotvec(angle * axis / pm.norm(axis)).as_matrix()


def generate_shape(index: int, *, seed: int = 0, n_shapes: int = 400,
                   options: V2Options = V2Options()) -> SyntheticShape:
    """Shape ``index`` of synthetic v2; depends only on (index, seed, options).

    Returns a SyntheticShape with vertices (V, 3) float64, faces (F, 3) int64, gt_points (K,)
    int64 with 2 <= K <= MAX_GT, and gt_kinds (K,)."""
    if not 0 <= index < n_shapes:
        raise IndexError(f"index {index} outside [0, {n_shapes})")
    category = CATEGORIES[index % len(CATEGORIES)]
    build = BUILDERS[category]
    shape_rng, spec_rng = _stream(seed, index, 0), _stream(seed, index, 1)
    def draw():
        mesh, anchors, kinds, _genus = build(shape_rng, draw_mesh_spec(spec_rng, options.resolution))
        anchors = np.asarray(anchors, dtype=np.float64)
        # Every option accepts or redraws exactly the draws the full rules do, so an option
        # changes its own choice and never the mesh.
        full = select_landmarks(mesh, anchors, tuple(kinds), KIND_PRIORITY, MAX_GT)
        if options.landmarks == "all":
            return mesh, full
        keep = _v1_like(kinds)
        return mesh, select_landmarks(mesh, anchors[keep], tuple(kinds[i] for i in keep), KIND_PRIORITY, MAX_GT)

    mesh, (gt_idx, kinds) = first_valid(draw, attempts=60, what=f"{category} for index={index}, seed={seed}")
    faces = np.array(mesh.faces, dtype=np.int64)
    v = add_normal_noise(_stream(seed, index, 2), mesh)
    pose_rng = _stream(seed, index, 3)
    v = pm.transform(v, draw_pose(pose_rng, options.pose))
    v = v - 0.5 * (v.max(0) + v.min(0))
    v = v * (2.0 / pm.norm(v.max(0) - v.min(0)))
    v = v * pose_rng.uniform(*SCALE_RANGE) + pose_rng.uniform(-1.0, 1.0, 3)
    return frozen_shape(category, index, v, faces, gt_idx, kinds)
