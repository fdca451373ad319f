"""Synthetic v2 builders of creatures, in the canonical pose of their category (up +z, front +x).

Each builder takes (rng, MeshSpec) and returns (mesh, GT anchors (K, 3), kinds (K,), genus).
The landmark rules (``assembly.Landmark``) are the ones people pick on the real classes: free
ends, and also joints, junctions and centres. The rules of each category are listed in
``v2.CATEGORY_DESCRIPTIONS``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shapes.synthetic import portable as pm
from shapes.synthetic.assembly import Assembly, frame
from shapes.synthetic.fields import sd_ellipsoid, sd_round_box, unit
from shapes.synthetic.meshing import MeshSpec


@dataclass(frozen=True)
class Articulation:
    """Ranges of the pose draws of the creatures (defaults: v2's). Synthetic v3 widens them, so
    that hands reach in front of the chest, knees bend to a crouch and heads drop to the ground:
    poses that move extremities toward the centroid."""

    arm_forward: tuple[float, float] = (-0.2, 0.3)  # x of the upper arm's direction (before normalising)
    elbow_deg: tuple[float, float] = (5.0, 70.0)
    knee_deg: tuple[float, float] = (0.0, 25.0)
    head_rise: tuple[float, float] = (0.3, 0.55)  # four-legged animal: head above the neck base
    tail_droop: tuple[float, float] = (-0.6, 0.4)


V2_POSES = Articulation()


def _ellipsoid_base(centre, radii):
    centre, radii = np.asarray(centre, float), np.asarray(radii, float)
    return (lambda p: sd_ellipsoid(p, centre, radii)), centre - radii, centre + radii


def add_surface_detail(rng: np.random.Generator, a: Assembly, centre, radii, n_range=(2, 7),
                       size=(0.03, 0.06)) -> None:
    """Distractors: small knobs (60 %) and shallow dents on the ellipsoid (centre (3,), radii (3,))
    of a part, which carry curvature but are not landmarks."""
    centre, radii = np.asarray(centre, float), np.asarray(radii, float)
    for _ in range(int(rng.integers(*n_range))):
        d = unit(rng.normal(size=3))
        on_surface = centre + d / pm.norm(d / radii)
        r = rng.uniform(*size)
        if rng.random() < 0.6:
            a.field.sphere(on_surface, r, 0.015)
        else:
            a.field.sphere(on_surface + 0.5 * r * d, r, 0.015, subtract=True)


def humanoid_assembly(rng: np.random.Generator, *, poses: Articulation = V2_POSES,
                      features: bool = False) -> tuple[Assembly, dict]:
    """The standing person of ``build_humanoid`` before meshing, and its key points (head_c,
    torso_c, build w, and per side (+1, -1) the shoulder, elbow, wrist, hand, hip, knee and ankle)
    for builders that add parts to it (synthetic v3's armadillo)."""
    w = rng.uniform(0.85, 1.15)  # build
    torso_c, torso_r = np.array([0.0, 0.0, 1.2]), np.array([0.13, 0.21 * w, 0.33])
    base, lo, hi = _ellipsoid_base(torso_c, torso_r)
    a = Assembly(base, lo, hi)
    add_surface_detail(rng, a, torso_c, torso_r, (1, 5))
    head_c = np.array([0.02, 0.0, 1.72 + rng.uniform(-0.03, 0.03)])
    a.limb([[0.0, 0.0, 1.45], head_c - [0.0, 0.0, 0.1]], [0.06, 0.05], k=0.04, tip=False)
    a.ellipsoid(head_c, [0.11, 0.095, 0.125], k=0.04)
    a.mark(head_c, [0.0, 0.0, 1.0], "extremity")  # top of the head
    a.limb([head_c + [0.07, 0.0, -0.02], head_c + [0.13, 0.0, -0.04]], [0.03, 0.025], k=0.02)  # nose tip
    points: dict = {"head_c": head_c, "torso_c": torso_c, "w": w}
    for side in (1.0, -1.0):
        shoulder = np.array([0.0, side * 0.23 * w, 1.45])
        lift = np.deg2rad(rng.uniform(15.0, 80.0))
        d1 = np.array([rng.uniform(*poses.arm_forward), side * pm.sin(lift), -pm.cos(lift)])
        elbow = shoulder + 0.29 * unit(d1)
        bend = np.deg2rad(rng.uniform(*poses.elbow_deg))
        d2 = unit(pm.cos(bend) * unit(d1) + pm.sin(bend) * np.array([1.0, 0.0, 0.3]))
        wrist = elbow + 0.26 * d2
        hand = wrist + 0.16 * d2
        a.limb([shoulder, elbow, wrist, hand], [0.055, 0.045, 0.035, 0.03], k=0.02, root_k=0.06,
               joints=[1], joint_hint=[-1.0, 0.0, 0.0])
        a.mark(shoulder, [0.0, 0.3 * side, 1.0], "junction")
        hip = np.array([0.0, side * 0.1 * w, 0.93])
        flex = np.deg2rad(rng.uniform(*poses.knee_deg))
        knee = hip + 0.44 * np.array([pm.sin(flex), side * 0.03, -pm.cos(flex)])
        ankle = knee + 0.42 * unit(np.array([-pm.sin(flex) * rng.uniform(0.5, 1.0), 0.0, -1.0]))
        ankle[2] = 0.07
        a.limb([hip, knee, ankle], [0.08, 0.06, 0.045], k=0.02, root_k=0.06, tip=False,
               joints=[1], joint_hint=[1.0, 0.0, 0.0])
        a.limb([ankle, ankle + [0.17, side * 0.02, -0.035]], [0.045, 0.035], k=0.02)  # toe tip
        a.mark(ankle, [-1.0, 0.0, -0.6], "extremity")  # heel
        points[side] = {"shoulder": shoulder, "elbow": elbow, "wrist": wrist, "hand": hand, "forearm": d2,
                        "hip": hip, "knee": knee, "ankle": ankle}
    a.mark([0.0, 0.0, 0.93], [0.0, 0.0, -1.0], "junction")  # crotch
    a.mark(torso_c + [0.0, 0.0, 0.12], [1.0, 0.0, 0.0], "centre")  # chest
    a.mark(torso_c - [0.0, 0.0, 0.12], [1.0, 0.0, 0.0], "centre")  # navel
    if features:
        _humanoid_features(a, points)
    return a, points


def _humanoid_features(a: Assembly, points: dict) -> None:
    """Synthetic v3's candidates on a person: the face (eyes, mouth corners, ears, chin), the
    torso (nipples, navel, collarbones, the neck's notch and nape, shoulder blades, buttocks),
    and the wrists, hips and ankle bones. Sized by the real Human class's 36 landmarks per mesh
    (``shapes.statistics.REAL_PER_CLASS``), most of them away from the extremities."""
    head_c, torso_c, w = points["head_c"], points["torso_c"], points["w"]
    for side in (1.0, -1.0):
        limb = points[side]
        a.feature(head_c + [0.0, side * 0.035, 0.02], [1.0, side * 0.4, 0.1], 0.03, dent=True)  # eye
        a.feature(head_c + [0.0, side * 0.03, -0.07], [1.0, side * 0.3, -0.2], 0.022, dent=True)  # mouth corner
        a.feature(torso_c + [0.0, side * 0.09 * w, 0.16], [1.0, side * 0.2, 0.0], 0.035)  # nipple
        a.feature(head_c + [-0.01, 0.0, -0.01], [0.0, side, 0.0], 0.03)  # ear
        a.feature(torso_c + [0.0, side * 0.11 * w, 0.27], [1.0, 0.0, 0.6], 0.025)  # collarbone
        a.feature(limb["ankle"], [0.0, side, 0.1], 0.028)  # ankle bone
        a.mark(limb["wrist"], unit(np.cross(limb["forearm"], [0.0, side, 0.0])) + [0.0, 0.0, 0.3], "joint")  # wrist
        a.mark(limb["hip"], [0.2, side, 0.2], "junction")  # side of the hip
        a.mark(torso_c + [0.0, side * 0.1 * w, 0.13], [-1.0, 0.0, 0.0], "centre")  # shoulder blade
        a.mark(torso_c + [0.0, side * 0.08 * w, -0.26], [-1.0, 0.0, -0.3], "centre")  # buttock
    a.feature(torso_c - [0.0, 0.0, 0.1], [1.0, 0.0, 0.0], 0.04, dent=True)  # navel
    a.feature(head_c + [0.05, 0.0, -0.09], [1.0, 0.0, -0.8], 0.025)  # chin
    a.mark([0.0, 0.0, 1.47], [1.0, 0.0, 0.2], "centre")  # the notch at the front of the neck
    a.mark([0.0, 0.0, 1.5], [-1.0, 0.0, 0.2], "centre")  # nape


def build_humanoid(rng: np.random.Generator, spec: MeshSpec, *, poses: Articulation = V2_POSES,
                   features: bool = False):
    """Standing person, feet on z = 0, facing +x; arms raised 15-80 degrees, bent elbows and knees.

    With features (v3): the candidates of ``_humanoid_features``."""
    a, _ = humanoid_assembly(rng, poses=poses, features=features)
    return (*a.mesh(spec, genus=0), 0)


def build_fourleg(rng: np.random.Generator, spec: MeshSpec, *, poses: Articulation = V2_POSES,
                  features: bool = False):
    """Four-legged animal, hooves on z = 0, head towards +x. With features (v3): eyes and nostrils."""
    bl = rng.uniform(0.75, 1.15)
    leg = rng.uniform(0.55, 0.95)
    body_c, body_r = np.array([0.0, 0.0, leg + 0.22]), np.array([bl, rng.uniform(0.25, 0.33), rng.uniform(0.26, 0.34)])
    base, lo, hi = _ellipsoid_base(body_c, body_r)
    a = Assembly(base, lo, hi)
    add_surface_detail(rng, a, body_c, body_r, (2, 7))
    r_leg = rng.uniform(0.07, 0.1)
    for front in (1.0, -1.0):
        for side in (1.0, -1.0):
            hip = body_c + [front * 0.68 * bl, side * 0.55 * body_r[1], -0.45 * body_r[2]]
            knee = np.array([hip[0] + rng.uniform(-0.08, 0.08), hip[1] * 1.05, 0.5 * (hip[2] + 0.05)])
            hoof = np.array([knee[0] + front * rng.uniform(-0.02, 0.08), hip[1] * 1.08, r_leg * 0.6])
            a.limb([hip, knee, hoof], [r_leg * 1.2, r_leg * 0.8, r_leg * 0.65], k=0.025, root_k=0.08,
                   joints=[1], joint_hint=[front, 0.0, 0.0])
            a.mark(hip, [0.0, side, 0.0], "junction")  # shoulder / hip, on the flank
    neck_base = body_c + [0.8 * bl, 0.0, 0.1]
    head_c = neck_base + [rng.uniform(0.2, 0.4), 0.0, rng.uniform(*poses.head_rise)]
    a.limb([neck_base, head_c], [0.14, 0.1], k=0.08, tip=False)
    snout = unit(np.array([1.0, 0.0, rng.uniform(-0.6, -0.1)]))
    head_r = np.array([rng.uniform(0.2, 0.3), 0.12, 0.13])
    a.ellipsoid(head_c, head_r, k=0.06, axes=frame(snout, [0.0, 0.0, 1.0]))
    a.mark(head_c, snout, "extremity")
    for side in (1.0, -1.0):
        ear = head_c + [-0.05, side * 0.06, 0.08]
        a.limb([ear, ear + [-0.04, side * 0.06, rng.uniform(0.12, 0.2)]], [0.04, 0.028], k=0.02)
    tail_root = body_c + [-0.95 * bl, 0.0, 0.12]
    droop = rng.uniform(*poses.tail_droop)
    a.limb([tail_root, tail_root + 0.3 * unit([-1.0, 0.0, droop]), tail_root + 0.55 * unit([-1.0, 0.0, droop - 0.6])],
           [0.05, 0.035, 0.028], k=0.02, root_k=0.05)
    a.mark(tail_root, [-0.3, 0.0, 1.0], "junction")
    a.mark(body_c, [0.0, 0.0, 1.0], "centre")  # middle of the back
    a.mark(body_c, [0.0, 0.0, -1.0], "centre")  # belly
    if features:
        side_axis = frame(snout, [0.0, 0.0, 1.0])[1]
        for side in (1.0, -1.0):
            a.feature(head_c, 0.35 * snout + side * side_axis + [0.0, 0.0, 0.45], 0.04)  # eye
            a.feature(head_c, snout + 0.25 * side * side_axis + [0.0, 0.0, 0.2], 0.025, dent=True)  # nostril
        # Sized by the real Four-legged class (21 landmarks per mesh, 0.90 away from extremities):
        a.feature(head_c, snout - [0.0, 0.0, 0.8], 0.03)  # chin
        a.mark(head_c, [-0.2, 0.0, 1.0], "centre")  # forehead, between the ears
        a.mark(neck_base, [0.5, 0.0, -1.0], "centre")  # throat
        a.mark(body_c + [0.6 * bl, 0.0, 0.0], [0.0, 0.0, 1.0], "centre")  # withers
        a.mark(body_c + [-0.6 * bl, 0.0, 0.0], [0.0, 0.0, 1.0], "centre")  # croup
    return (*a.mesh(spec, genus=0), 0)


def build_insect(rng: np.random.Generator, spec: MeshSpec, *, features: bool = False):
    """Ant-like insect: head, thorax, thin waist, abdomen; six jointed legs, two antennae.
    With features (v3): the compound eyes (bumps)."""
    s = rng.uniform(0.9, 1.1)
    thorax_c = np.array([0.3, 0.0, 0.42]) * s
    base, lo, hi = _ellipsoid_base(thorax_c, np.array([0.24, 0.12, 0.11]) * s)
    a = Assembly(base, lo, hi)
    head_c = np.array([0.78, 0.0, 0.47]) * s
    a.limb([thorax_c + [0.2 * s, 0.0, 0.0], head_c], [0.07 * s, 0.06 * s], k=0.03, tip=False)
    a.ellipsoid(head_c, np.array([0.15, 0.13, 0.12]) * s, k=0.03)
    a.mark(head_c, [1.0, 0.0, -0.2], "extremity")  # mandibles
    waist = np.array([0.0, 0.0, 0.42]) * s
    a.limb([thorax_c - [0.2 * s, 0.0, 0.0], waist - [0.13 * s, 0.0, 0.0]], [0.05 * s, 0.05 * s], k=0.02, tip=False)
    abdomen_c = np.array([-0.45, 0.0, 0.47]) * s
    abdomen_r = np.array([rng.uniform(0.26, 0.34), 0.19, 0.17]) * s
    a.ellipsoid(abdomen_c, abdomen_r, k=0.03)
    a.mark(abdomen_c, [-1.0, 0.0, 0.1], "extremity")
    a.mark(waist, [0.0, 0.0, 1.0], "junction")
    a.mark(thorax_c, [0.0, 0.0, 1.0], "centre")
    for x in (0.45, 0.3, 0.15):
        for side in (1.0, -1.0):
            root = np.array([x * s, side * 0.06 * s, 0.38 * s])
            knee = root + np.array([rng.uniform(-0.1, 0.1), side * rng.uniform(0.25, 0.35), rng.uniform(0.08, 0.2)]) * s
            foot = np.array([knee[0] + (x - 0.3) * rng.uniform(0.5, 1.5), side * rng.uniform(0.5, 0.65) * s, 0.03])
            a.limb([root, knee, foot], [0.04, 0.032, 0.026], k=0.015, root_k=0.03, joints=[1],
                   joint_hint=[0.0, 0.0, 1.0])
    for side in (1.0, -1.0):
        root = head_c + np.array([0.06, side * 0.05, 0.08]) * s
        elbow = root + np.array([0.02, side * 0.08, rng.uniform(0.18, 0.26)]) * s
        tip = elbow + np.array([rng.uniform(0.15, 0.25), side * 0.1, rng.uniform(-0.05, 0.05)]) * s
        a.limb([root, elbow, tip], [0.03, 0.027, 0.025], k=0.015, joints=[1], joint_hint=[-1.0, 0.0, 1.0])
    if features:
        for side in (1.0, -1.0):
            a.feature(head_c, [0.3, side, 0.25], 0.035 * s)  # compound eye
        # Sized by the real Ant class (21 landmarks per mesh):
        a.mark(head_c, [-0.2, 0.0, 1.0], "centre")  # top of the head
        a.mark(abdomen_c, [0.0, 0.0, 1.0], "centre")  # top of the abdomen
        a.mark(thorax_c + [0.2 * s, 0.0, 0.0], [0.3, 0.0, 1.0], "junction")  # neck
    return (*a.mesh(spec, genus=0), 0)


def build_octopus(rng: np.random.Generator, spec: MeshSpec, *, features: bool = False):
    """Octopus: a mantle above eight tentacles that spread on the ground and curl at the tips.
    With features (v3): the siphon (a bump) and where the mantle meets the head, front and back."""
    mantle_c = np.array([0.0, 0.0, 0.62])
    mantle_r = np.array([rng.uniform(0.3, 0.4), rng.uniform(0.28, 0.36), rng.uniform(0.38, 0.5)])
    base, lo, hi = _ellipsoid_base(mantle_c, mantle_r)
    a = Assembly(base, lo, hi)
    add_surface_detail(rng, a, mantle_c + [0.0, 0.0, 0.1], mantle_r * 0.9, (1, 5))
    a.ellipsoid([0.0, 0.0, 0.28], [0.26, 0.26, 0.14], k=0.08)
    a.mark(mantle_c, [0.0, 0.0, 1.0], "extremity")
    for side in (1.0, -1.0):
        eye = np.array([0.22, side * 0.14, 0.42])
        a.limb([eye - [0.05, 0.0, 0.0], eye + [0.04, side * 0.03, 0.0]], [0.055, 0.05], k=0.02)
    phase = rng.uniform(0.0, 2 * np.pi / 8)
    for i in range(8):
        phi = phase + 2 * np.pi * i / 8 + rng.uniform(-0.12, 0.12)
        e_r, e_t = np.array([pm.cos(phi), pm.sin(phi), 0.0]), np.array([-pm.sin(phi), pm.cos(phi), 0.0])
        length = rng.uniform(0.7, 1.1)
        curl = rng.uniform(-1.2, 1.2)
        pts = [0.16 * e_r + [0.0, 0.0, 0.25]]
        heading = unit(e_r + np.array([0.0, 0.0, -0.6]))
        for k in range(5):
            pts.append(pts[-1] + 0.2 * length * heading)
            pts[-1][2] = max(pts[-1][2], 0.05)
            turn = curl * k / 4.0
            heading = unit(pm.cos(turn) * e_r + pm.sin(turn) * e_t + np.array([0.0, 0.0, -0.1 if k < 2 else 0.15]))
        a.limb(pts, np.linspace(0.085, 0.03, len(pts)), k=0.02, root_k=0.06)
        a.mark(pts[1], [0.0, 0.0, 1.0], "junction")  # top of the tentacle where it leaves the mantle
    a.mark([0.0, 0.0, 0.3], [0.0, 0.0, -1.0], "centre")  # mouth, between the tentacles
    if features:  # sized by the real Octopus class (18 landmarks per mesh)
        a.feature(mantle_c - [0.0, 0.0, 0.15], [-1.0, 0.3, -0.4], 0.04)  # siphon
        for front in (1.0, -1.0):
            a.mark([0.0, 0.0, 0.4], [front, 0.0, 0.25], "junction")  # mantle over the head
    return (*a.mesh(spec, genus=0), 0)


def build_bird(rng: np.random.Generator, spec: MeshSpec, *, features: bool = False):
    """Bird standing on two legs, wings spread or half-folded, beak towards +x.
    With features (v3): the eyes (bumps)."""
    body_c, body_r = np.array([0.0, 0.0, 0.5]), np.array([0.38, 0.19, 0.21])
    base, lo, hi = _ellipsoid_base(body_c, body_r)
    a = Assembly(base, lo, hi)
    head_c = np.array([0.42, 0.0, 0.78 + rng.uniform(-0.05, 0.05)])
    a.limb([body_c + [0.25, 0.0, 0.1], head_c], [0.1, 0.08], k=0.06, tip=False)
    a.ellipsoid(head_c, [0.12, 0.1, 0.1], k=0.04)
    a.mark(head_c, [0.0, 0.0, 1.0], "extremity")
    beak = rng.uniform(0.12, 0.25)
    a.limb([head_c + [0.08, 0.0, -0.01], head_c + [0.08 + beak, 0.0, -0.04]], [0.045, 0.025], k=0.02)
    spread = rng.uniform(0.3, 1.0)
    for side in (1.0, -1.0):
        shoulder = body_c + [0.1, side * 0.14, 0.1]
        wrist = shoulder + [-0.15 + 0.1 * spread, side * (0.2 + 0.3 * spread), 0.1 + 0.05 * spread]
        tip = wrist + [-0.35 + 0.2 * spread, side * (0.1 + 0.35 * spread), rng.uniform(-0.1, 0.1)]
        a.limb([shoulder, wrist, tip], [0.06, 0.045, 0.03], k=0.02, root_k=0.05, joints=[1],
               joint_hint=[1.0, 0.0, 0.0])
        a.mark(shoulder, [0.0, 0.0, 1.0], "junction")
        hip = body_c + [0.05, side * 0.08, -0.15]
        knee = np.array([0.1, side * 0.1, 0.2])
        foot = np.array([0.18, side * 0.1, 0.03])
        a.limb([hip, knee, foot], [0.035, 0.028, 0.025], k=0.015, root_k=0.03, joints=[1],
               joint_hint=[-1.0, 0.0, 0.0])
    tail_c = body_c + [-0.45, 0.0, 0.02]
    a.ellipsoid(tail_c, [0.2, 0.11, 0.035], k=0.04, axes=frame([1.0, 0.0, -0.3], [0.0, 0.0, 1.0]))
    a.mark(tail_c, unit([-1.0, 0.0, 0.3]), "extremity")
    if features:
        for side in (1.0, -1.0):
            a.feature(head_c, [0.45, side, 0.3], 0.035)  # eye
        a.mark(tail_c + [0.15, 0.0, 0.0], [0.0, 0.0, 1.0], "junction")  # root of the tail (real Bird: 12 per mesh)
    return (*a.mesh(spec, genus=0), 0)


def build_fish(rng: np.random.Generator, spec: MeshSpec, *, features: bool = False):
    """Fish swimming along +x: a laterally flat body, forked tail, dorsal, pectoral and anal fins.
    With features (v3): the eyes are bumps (v2 marks the spot on a smooth flank)."""
    body_r = np.array([rng.uniform(0.65, 0.9), rng.uniform(0.11, 0.16), rng.uniform(0.22, 0.36)])
    base, lo, hi = _ellipsoid_base(np.zeros(3), body_r)
    a = Assembly(base, lo, hi)
    add_surface_detail(rng, a, np.zeros(3), body_r, (1, 4), size=(0.025, 0.04))
    a.mark(np.zeros(3), [1.0, 0.0, -0.1], "extremity")  # mouth
    stem = np.array([-body_r[0] - 0.22, 0.0, 0.0])
    a.limb([[-0.7 * body_r[0], 0.0, 0.0], stem], [0.09, 0.05], k=0.05, tip=False)
    fork = rng.uniform(0.2, 0.35)
    for up in (1.0, -1.0):
        a.limb([stem, stem + [-0.25, 0.0, up * fork]], [0.05, 0.028], k=0.02)
    a.mark(stem, [-1.0, 0.0, 0.0], "junction")  # the fork of the tail
    a.limb([[0.0, 0.0, 0.7 * body_r[2]], [-0.15, 0.0, body_r[2] + rng.uniform(0.12, 0.25)]], [0.05, 0.028], k=0.03)
    a.limb([[-0.45 * body_r[0], 0.0, -0.7 * body_r[2]], [-0.55 * body_r[0], 0.0, -body_r[2] - 0.14]], [0.045, 0.028],
           k=0.03)
    for side in (1.0, -1.0):
        root = np.array([0.45 * body_r[0], side * 0.6 * body_r[1], -0.3 * body_r[2]])
        a.limb([root, root + [-0.18, side * 0.15, -0.12]], [0.04, 0.026], k=0.02)
        a.mark([0.7 * body_r[0], 0.0, 0.2 * body_r[2]], [0.0, side, 0.0], "centre")  # eye
    if features:
        for side in (1.0, -1.0):
            a.feature([0.7 * body_r[0], 0.0, 0.2 * body_r[2]], [0.0, side, 0.0], 0.035)
            a.feature([0.4 * body_r[0], 0.0, 0.0], [0.0, side, 0.0], 0.035, dent=True)  # gill (real Fish: 11)
    return (*a.mesh(spec, genus=0), 0)


def build_hand(rng: np.random.Generator, spec: MeshSpec):
    """Hand, palm in the x-y plane, fingers along +y, back of the hand +z (canonical, v1's frame)."""
    half = np.array([rng.uniform(0.38, 0.46), rng.uniform(0.42, 0.5), rng.uniform(0.1, 0.12)])
    a = Assembly(lambda p: sd_round_box(p, half, 0.08), -half, half)
    n_fingers = 4
    r_f = rng.uniform(0.07, 0.085)
    xs = np.linspace(-1, 1, n_fingers) * (half[0] - r_f * 1.1)
    r_f = min(r_f, 0.36 * (xs[1] - xs[0]))
    spread = rng.uniform(0.05, 0.25)
    up = np.array([0.0, 0.0, 1.0])
    for x in xs:
        ang = spread * (x / half[0])
        d = np.array([pm.sin(ang), pm.cos(ang), 0.0])
        length = rng.uniform(0.7, 0.95) * (1.0 - 0.25 * abs(x / half[0]))
        pts, rads = [np.array([x, half[1] - 0.05, 0.0])], [r_f]
        for seg in (0.45, 0.3, 0.25):
            d = unit(d * pm.cos(rng.uniform(0.05, 0.4)) - up * pm.sin(rng.uniform(0.05, 0.4)))
            pts.append(pts[-1] + seg * length * d)
            rads.append(rads[-1] * 0.9)
        a.limb(pts, rads, k=0.015, joints=[1, 2], joint_hint=up)
        a.mark(pts[0], up, "joint")  # the knuckle
    side = 1.0 if rng.random() < 0.5 else -1.0
    p0 = np.array([side * (half[0] - 0.1), -0.1 * half[1], -0.02])
    d = unit(np.array([side, rng.uniform(0.6, 1.2), rng.uniform(-0.6, 0.0)]))
    pts, rads = [p0], [r_f * 1.3]
    for seg in (0.3, 0.25, 0.22):
        pts.append(pts[-1] + seg * d)
        rads.append(rads[-1] * 0.85)
        d = unit(d + rng.uniform(0.1, 0.4) * np.array([0.0, 1.0, -0.5]))
    a.limb(pts, rads, k=0.03, joints=[2], joint_hint=up)
    fl, fr = rng.uniform(0.35, 0.7), rng.uniform(0.17, 0.22)
    wrist = np.array([0.0, -half[1] + 0.1, 0.0])
    a.limb([wrist, [0.0, -half[1] - fl, 0.0]], [fr, 0.9 * fr], k=0.12)
    a.mark([0.0, -half[1] + 0.02, 0.0], up, "junction")  # back of the wrist
    a.mark(np.zeros(3), -up, "centre")  # palm
    gap = (xs[1] - xs[0]) - 2 * r_f
    a.h_max = min(a.h_max, r_f / 2.2, gap / 1.6)
    return (*a.mesh(spec, genus=0), 0)
