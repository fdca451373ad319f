"""The classes synthetic v3 adds to v2's, in the canonical frame (up +z, front +x).

Four mirror real classes that v2 lacked: bust and teddy, whose landmarks are mostly small features
of the face and body, not extremities; the armadillo, a second humanoid with a snout, long ears, a
tail and a shell; and the bearing, a ring with its rollers. Each builder takes (rng, MeshSpec) and
returns (mesh, candidate anchors (K, 3), kinds (K,), genus).
"""
from __future__ import annotations

import numpy as np

from shapes.synthetic import portable as pm
from shapes.synthetic import v2_creatures as creatures
from shapes.synthetic.assembly import Assembly
from shapes.synthetic.fields import sd_ellipsoid, unit
from shapes.synthetic.meshing import MeshSpec
from shapes.synthetic.v2_creatures import add_surface_detail


def _face(a: Assembly, rng: np.random.Generator, head_c: np.ndarray, head_r: np.ndarray) -> None:
    """Eyes (dents), nose tip, mouth corners (dents) and chin on a head facing +x."""
    for side in (1.0, -1.0):
        a.feature(head_c + [0.0, side * 0.35 * head_r[1], 0.2 * head_r[2]], [1.0, side * 0.4, 0.1],
                  rng.uniform(0.16, 0.2) * head_r[1], dent=True)  # eye
    nose_root = head_c + [0.6 * head_r[0], 0.0, 0.0]
    a.limb([nose_root, nose_root + [0.5 * head_r[0], 0.0, -0.12 * head_r[2]]],
           [0.16 * head_r[1], 0.1 * head_r[1]], k=0.02)  # nose tip
    for side in (1.0, -1.0):
        a.feature(head_c + [0.0, side * 0.25 * head_r[1], -0.45 * head_r[2]], [1.0, side * 0.3, -0.1],
                  0.15 * head_r[1], dent=True)  # mouth corner
    a.mark(head_c + [0.0, 0.0, -0.5 * head_r[2]], [0.6, 0.0, -1.0], "extremity")  # chin


def build_bust(rng: np.random.Generator, spec: MeshSpec):
    """Head and shoulders on a flat cut (the real Bust class). Candidates: top of the head, nose tip,
    chin, ear lobes (extremities); eyes and mouth corners (features); the Adam's apple (centre);
    shoulder tips (corners); the cut's front edge (minor)."""
    shoulders_c = np.array([0.0, 0.0, 0.15])
    shoulders_r = np.array([0.22, rng.uniform(0.45, 0.55), 0.22])
    a = Assembly(lambda p: np.maximum(sd_ellipsoid(p, shoulders_c, shoulders_r), -p[:, 2]),
                 shoulders_c - shoulders_r, shoulders_c + shoulders_r)
    neck_top = np.array([0.02, 0.0, 0.62])
    a.limb([[0.0, 0.0, 0.35], neck_top], [0.11, 0.1], k=0.06, tip=False)
    head_c = neck_top + [0.03, 0.0, 0.22 + rng.uniform(-0.02, 0.02)]
    head_r = np.array([0.2, rng.uniform(0.15, 0.18), 0.24])
    a.ellipsoid(head_c, head_r, k=0.05)
    a.mark(head_c, [0.0, 0.0, 1.0], "extremity")  # top of the head
    _face(a, rng, head_c, head_r)
    for side in (1.0, -1.0):
        ear = head_c + [-0.1 * head_r[0], side * 0.9 * head_r[1], -0.05]
        a.ellipsoid(ear, [0.03, 0.025, 0.06], k=0.015)
        a.mark(ear, [0.0, side * 0.3, -1.0], "extremity")  # ear lobe
        a.mark(shoulders_c + [0.0, side * 0.85 * shoulders_r[1], 0.1], [0.0, side, 0.6], "corner")  # shoulder
    a.mark([0.0, 0.0, 0.5], [1.0, 0.0, 0.0], "centre")  # Adam's apple
    a.mark([0.0, 0.0, 0.2], [1.0, 0.0, -1.0], "minor")  # front edge of the cut
    return (*a.mesh(spec, genus=0), 0)


def build_teddy(rng: np.random.Generator, spec: MeshSpec):
    """Sitting teddy bear (the real Teddy class): round body and head, round ears, stubby limbs.
    Candidates: ear tops, snout, paws (extremities); eyes, nose button, belly button (features);
    top of the head (centre); and those of ``_teddy_body_points``."""
    body_c, body_r = np.array([0.0, 0.0, 0.42]), np.array([0.3, 0.32, rng.uniform(0.36, 0.42)])
    a = Assembly(lambda p: sd_ellipsoid(p, body_c, body_r), body_c - body_r, body_c + body_r)
    head_c = np.array([0.03, 0.0, 0.42 + body_r[2] + 0.2])
    head_r = np.array([0.25, 0.26, 0.24]) * rng.uniform(0.9, 1.1)
    a.ellipsoid(head_c, head_r, k=0.06)
    a.mark(head_c, [0.0, 0.0, 1.0], "centre")  # top of the head
    snout_c = head_c + [0.8 * head_r[0], 0.0, -0.3 * head_r[2]]
    a.ellipsoid(snout_c, [0.1, 0.11, 0.08], k=0.04)
    a.mark(snout_c, [1.0, 0.0, 0.0], "extremity")
    a.feature(snout_c + [0.0, 0.0, 0.02], [1.0, 0.0, 0.6], 0.04)  # nose button
    for side in (1.0, -1.0):
        ear = head_c + [-0.05, side * 0.75 * head_r[1], 0.7 * head_r[2]]
        a.ellipsoid(ear, [0.04, 0.09, 0.09], k=0.03)
        a.mark(ear, [0.0, side * 0.5, 1.0], "extremity")  # ear top
        a.feature(head_c + [0.0, side * 0.35 * head_r[1], 0.2 * head_r[2]], [1.0, side * 0.45, 0.2], 0.03)  # eye
        lift = rng.uniform(-0.3, 0.5)
        shoulder = body_c + [0.05, side * 0.8 * body_r[1], 0.45 * body_r[2]]
        a.limb([shoulder, shoulder + 0.3 * unit([0.5, side * 1.0, lift])], [0.1, 0.085], k=0.05, root_k=0.06)
        hip = body_c + [0.1, side * 0.5 * body_r[1], -0.6 * body_r[2]]
        a.limb([hip, hip + [0.35, side * rng.uniform(0.05, 0.15), -0.05]], [0.12, 0.1], k=0.05, root_k=0.06)
    a.feature(body_c + [0.0, 0.0, -0.1], [1.0, 0.0, 0.0], 0.03, dent=True)  # belly button
    _teddy_body_points(a, head_c, head_r, snout_c, body_c, body_r)
    add_surface_detail(rng, a, body_c, body_r, (1, 4))
    return (*a.mesh(spec, genus=0), 0)


def _teddy_body_points(a: Assembly, head_c, head_r, snout_c, body_c, body_r) -> None:
    """The teddy's mouth, cheeks, shoulders, hips, chest, neck, back and tail: sized by the real
    Teddy class's 24 landmarks per mesh, 0.89 of them away from the extremities."""
    a.feature(snout_c + [0.04, 0.0, -0.06], [1.0, 0.0, -0.5], 0.025, dent=True)  # mouth
    for side in (1.0, -1.0):
        a.mark(head_c, [0.5, side, -0.3], "centre")  # cheek
        shoulder = body_c + [0.05, side * 0.8 * body_r[1], 0.45 * body_r[2]]
        a.mark(shoulder, [0.0, 0.3 * side, 1.0], "junction")  # shoulder
        a.mark(body_c + [0.1, side * 0.5 * body_r[1], -0.6 * body_r[2]], [0.0, side, 0.2], "junction")  # hip
        a.mark(body_c + [0.0, side * 0.5 * body_r[1], 0.0], [-0.3, side, 0.0], "centre")  # flank
    a.mark(body_c + [0.0, 0.0, 0.3], [1.0, 0.0, 0.0], "centre")  # chest
    a.mark(head_c - [0.0, 0.0, head_r[2]], [1.0, 0.0, 0.0], "junction")  # under the chin, where head meets body
    a.mark(body_c + [0.0, 0.0, 0.2], [-1.0, 0.0, 0.0], "centre")  # back
    a.mark(head_c, [-1.0, 0.0, 0.0], "centre")  # back of the head
    a.feature(body_c + [0.0, 0.0, -0.25], [-1.0, 0.0, -0.3], 0.05)  # tail


def build_armadillo(rng: np.random.Generator, spec: MeshSpec, *, poses: creatures.Articulation):
    """The real Armadillo class: a standing humanoid (``v2_creatures.humanoid_assembly`` with its
    v3 candidates) with a long snout, two tall ears, a tail and a ridge of shell plates down the
    back. Candidates: the person's, plus the snout tip, ear tips and tail tip (extremities) and the
    shell plates (features); sized by the real class's 28 landmarks per mesh."""
    a, points = creatures.humanoid_assembly(rng, poses=poses, features=True)
    head_c, torso_c = points["head_c"], points["torso_c"]
    a.limb([head_c + [0.05, 0.0, -0.03], head_c + [0.2, 0.0, -0.07]], [0.045, 0.025], k=0.03)  # snout
    for side in (1.0, -1.0):
        root = head_c + [-0.03, side * 0.05, 0.08]
        a.limb([root, root + [-0.05, side * 0.08, rng.uniform(0.15, 0.22)]], [0.03, 0.018], k=0.02)  # ear
    tail_root = torso_c + [-0.1, 0.0, -0.3]
    droop = rng.uniform(*poses.tail_droop)
    a.limb([tail_root, tail_root + [-0.25, 0.0, 0.15 * droop], tail_root + [-0.45, 0.0, 0.3 * droop - 0.2]],
           [0.05, 0.035, 0.02], k=0.03, root_k=0.05)
    for z in (0.2, 0.0, -0.2):
        a.feature(torso_c + [0.0, 0.0, z], [-1.0, 0.0, 0.0], 0.04)  # shell plate
    return (*a.mesh(spec, genus=0), 0)


def build_bearing(rng: np.random.Generator, spec: MeshSpec):
    """The real Bearing class: a ring (genus 1) with its rollers standing proud of the top face.
    Candidates: the top of every roller (features), 7 to 9 of them (the real class: 8 per mesh)."""
    ring_r, tube_r, height = rng.uniform(0.55, 0.7), rng.uniform(0.16, 0.2), rng.uniform(0.12, 0.18)
    rounding = 0.04

    def ring(p: np.ndarray) -> np.ndarray:
        across = np.abs(pm.hypot(p[:, 0], p[:, 1]) - ring_r) - tube_r + rounding
        up = np.abs(p[:, 2]) - height + rounding
        outside = pm.hypot(np.maximum(across, 0.0), np.maximum(up, 0.0))
        return outside + np.minimum(np.maximum(across, up), 0.0) - rounding

    extent = np.array([ring_r + tube_r, ring_r + tube_r, height])
    a = Assembly(ring, -extent, extent)
    n_rollers = int(rng.integers(7, 10))
    roller_r = min(0.6 * tube_r, 0.8 * ring_r * pm.sin(np.pi / n_rollers))
    phase = rng.uniform(0.0, 2.0 * np.pi)
    for k in range(n_rollers):
        angle = phase + 2.0 * np.pi * k / n_rollers
        centre = np.array([ring_r * pm.cos(angle), ring_r * pm.sin(angle), height - 0.3 * roller_r])
        a.ellipsoid(centre, np.full(3, roller_r), k=0.02)
        a.mark(centre - [0.0, 0.0, 0.5 * roller_r], [0.0, 0.0, 1.0], "feature")  # top of the roller
    return (*a.mesh(spec, genus=1), 1)
