"""Synthetic v3: landmarks from a simulated annotation study, on shapes a shape prior cannot read.

Why a v3
--------
On v2 (``shapes.synthetic.v2``) two priors that see no local geometry, the distance from the
centroid and the average geodesic distance (AGD), beat every classical baseline, while on real
meshes with human landmarks they do not. v2's rules placed most GT where extremity measures peak.
v3 changes three things, each a named option:

- **GT from simulated people** (``V3Options.gt``): every shape carries candidate landmarks
  (v2's tips, joints, junctions, centres and corners, plus the small ``feature`` parts people
  click: eyes, nipples, the navel, rivets, screw heads, a scroll wheel; and ``minor`` extremities
  people mostly ignore). A panel of simulated annotators clicks them (``annotators``); the GT is
  their consensus, with its vote counts and the click distribution per vertex, as Chen et al.
  2012's data has them. ``gt="rules"`` keeps v2's rule (every candidate but the minor ones, spaced
  by ``KIND_PRIORITY``) on the same meshes.
- **Poses** (``V3Options.poses``): ``"articulated"`` widens the creatures' pose ranges
  (``V3_POSES``: hands before the chest, crouching knees, a grazing head), which moves
  extremities toward the centroid; ``"v2"`` keeps v2's ranges.
- **Classes**: the real collection's 20 (``v3_builders`` adds the bust, teddy, armadillo and
  bearing to v2's 16), with each class's candidates and salience sized by the real class's GT
  count per mesh (``shapes.statistics.REAL_PER_CLASS``; ``CLASS_SALIENCE_SHIFT``).

The salience of a kind (``SALIENCE``, the base rate at which an annotator clicks a candidate of
that kind) follows Chen et al. 2012's finding that tips of protrusions are the most obvious
Schelling points and subtler features (centres, points on a symmetry axis) need more than local
curvature to explain. Everything else (face counts, triangulations, canonical pose, noise,
normalisation) is v2's. (Drawing the face counts around the real median of 18k instead of v2's
9.5k was tried on the tuning split: curvature fell, 0.385 -> about 0.36, the priors stayed.)
Shape ``i`` has category ``CATEGORIES[i % 20]`` and independent streams
seeded by ``(seed, i, 3, stream)``: parameters, mesh spec, noise, pose, study. Bit-identical on
every x86-64 CPU (``portable``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial

import numpy as np

from shapes.synthetic import portable as pm
from shapes.synthetic import v2_creatures as creatures
from shapes.synthetic import v3_builders as added
from shapes.synthetic.annotators import StudyParams, simulate_study
from shapes.synthetic.assembly import KIND_PRIORITY
from shapes.synthetic.finish import add_normal_noise, anchor_vertices, first_valid, select_landmarks
from shapes.synthetic.meshing import Reject
from shapes.synthetic.shape import SyntheticShape, frozen_shape
from shapes.synthetic.v2 import BUILDERS, MAX_GT, SCALE_RANGE, draw_mesh_spec, draw_pose

__all__ = ["CATEGORIES", "SALIENCE", "STUDY", "V3Options", "V3_POSES", "generate_shape"]

# Base click rate per candidate kind [suite choice]: tips and the small parts people name (eyes,
# buttons) are clicked by most; corners and joints by about half; centres and junctions, which
# need a reason beyond the local shape, by fewer; minor extremities by almost nobody.
SALIENCE = {"extremity": 0.75, "feature": 0.8, "corner": 0.45, "joint": 0.45, "centre": 0.35,
            "junction": 0.3, "minor": 0.06}
STUDY = StudyParams()
# Per class, a shift (log-odds) of every candidate's salience but the minor ones [suite choice]:
# on the grid -1.5, -1, ..., 2.5, the one whose median consensus count over the class's first 6
# shapes of data seed 0 is nearest the real class's GT count per mesh
# (``shapes.statistics.REAL_PER_CLASS``), ties to the smaller shift; docs/synthetic_v3.md has the fit.
CLASS_SALIENCE_SHIFT: dict[str, float] = {"human": 1.0, "chair": 2.0, "table": 1.5, "cup": 0.5, "mech": 0.5,
                                           "teddy": 1.5, "armadillo": -0.5, "bearing": -0.5}
V3_POSES = creatures.Articulation(arm_forward=(-0.2, 1.0), elbow_deg=(5.0, 120.0), knee_deg=(0.0, 55.0),
                                  head_rise=(-0.45, 0.55), tail_droop=(-1.0, 0.4))


def _builders(poses: creatures.Articulation) -> dict:
    """The real collection's classes: v2's builders (``v2.BUILDERS``) with the creatures in
    ``poses`` and every class's v3 candidates (``features=True``), and the four classes v2 lacks."""
    with_candidates = ("ant", "bird", "fish", "plier", "mech", "airplane", "chair", "table", "glasses", "cup",
                       "octopus")
    return {
        **BUILDERS,
        **{name: partial(BUILDERS[name], features=True) for name in with_candidates},
        "human": partial(creatures.build_humanoid, poses=poses, features=True),
        "fourleg": partial(creatures.build_fourleg, poses=poses, features=True),
        "bust": added.build_bust,
        "teddy": added.build_teddy,
        "armadillo": partial(added.build_armadillo, poses=poses),
        "bearing": added.build_bearing,
    }


CATEGORIES: tuple[str, ...] = tuple(_builders(V3_POSES))


@dataclass(frozen=True)
class V3Options:
    """The ablatable choices of v3 (defaults: the v3 dataset)."""

    gt: str = "study"  # or "rules": v2's rule-placed GT on the same meshes
    poses: str = "articulated"  # or "v2": v2's pose ranges for the creatures

    def __post_init__(self) -> None:
        for name, allowed in (("gt", ("study", "rules")), ("poses", ("articulated", "v2"))):
            if getattr(self, name) not in allowed:
                raise ValueError(f"synthetic v3 option {name}={getattr(self, name)!r}: expected one of "
                                 f"{', '.join(allowed)}")


def class_salience(category: str) -> dict[str, float]:
    """SALIENCE moved by the class's CLASS_SALIENCE_SHIFT in log-odds (minor candidates keep theirs)."""
    shift = CLASS_SALIENCE_SHIFT.get(category, 0.0)
    if shift == 0.0:
        return dict(SALIENCE)
    return {kind: base if kind == "minor" else 1.0 / (1.0 + math.exp(math.log(1.0 - base) - math.log(base) - shift))
            for kind, base in SALIENCE.items()}


def _stream(seed: int, index: int, which: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, index, 3, which]))


def _rule_gt(mesh, anchors: np.ndarray, kinds: tuple[str, ...]) -> tuple[np.ndarray, tuple[str, ...]]:
    """v2's rule GT on a v3 mesh: every candidate but the minor ones, spaced as v2 spaces them;
    where more than MAX_GT remain (the armadillo), the first MAX_GT in ``KIND_PRIORITY`` order."""
    keep = [i for i, kind in enumerate(kinds) if kind != "minor"]
    points, kept_kinds = select_landmarks(mesh, anchors[keep], tuple(kinds[i] for i in keep), KIND_PRIORITY,
                                          len(keep))
    if len(points) <= MAX_GT:
        return points, kept_kinds
    first = sorted(sorted(range(len(points)), key=lambda j: (KIND_PRIORITY[kept_kinds[j]], j))[:MAX_GT])
    return points[first], tuple(kept_kinds[j] for j in first)


def generate_shape(index: int, *, seed: int = 0, n_shapes: int = 400,
                   options: V3Options = V3Options(), study: StudyParams = STUDY) -> SyntheticShape:
    """Shape ``index`` of synthetic v3; depends only on (index, seed, options, study).

    Returns a SyntheticShape with vertices (V, 3) float64, faces (F, 3) int64, gt_points (K,)
    int64 with 2 <= K <= MAX_GT, and, with gt="study", gt_votes (K,) and gt_distribution (V,)."""
    if not 0 <= index < n_shapes:
        raise IndexError(f"index {index} outside [0, {n_shapes})")
    category = CATEGORIES[index % len(CATEGORIES)]
    build = _builders(V3_POSES if options.poses == "articulated" else creatures.V2_POSES)[category]
    shape_rng, spec_rng, noise_rng, study_rng = (_stream(seed, index, k) for k in (0, 1, 2, 4))

    def draw():
        mesh, anchors, kinds, _genus = build(shape_rng, draw_mesh_spec(spec_rng, "real-like"))
        anchors = np.asarray(anchors, dtype=np.float64)
        rules = _rule_gt(mesh, anchors, tuple(kinds))  # every option accepts the same draws
        vertices = add_normal_noise(noise_rng, mesh)
        if options.gt == "rules":
            return mesh, vertices, rules[0], None
        result = simulate_study(study_rng, vertices, np.asarray(mesh.faces), anchor_vertices(mesh, anchors),
                                tuple(kinds), class_salience(category), study)
        if len(result.gt_points) > MAX_GT:
            raise Reject("GT count")
        return mesh, vertices, result.gt_points, result

    mesh, v, gt_idx, result = first_valid(draw, attempts=60, what=f"{category} for index={index}, seed={seed}")
    faces = np.array(mesh.faces, dtype=np.int64)
    pose_rng = _stream(seed, index, 3)
    v = pm.transform(v, draw_pose(pose_rng, "canonical"))
    v = v - 0.5 * (v.max(0) + v.min(0))
    v = v * (2.0 / pm.norm(v.max(0) - v.min(0)))
    v = v * pose_rng.uniform(*SCALE_RANGE) + pose_rng.uniform(-1.0, 1.0, 3)
    study_arrays: dict = {} if result is None else {"gt_votes": result.gt_votes,
                                                    "gt_distribution": result.distribution}
    return frozen_shape(category, index, v, faces, gt_idx, **study_arrays)

