"""Synthetic v2 builders of man-made objects, in the canonical pose of their category (up +z).

Same contract as ``v2_creatures``: (rng, MeshSpec) -> (mesh, anchors (K, 3), kinds (K,), genus).
"""
from __future__ import annotations

import numpy as np

from shapes.synthetic import portable as pm
from shapes.synthetic.assembly import Assembly, frame
from shapes.synthetic.fields import sd_ellipsoid, sd_round_box, smax, unit
from shapes.synthetic.meshing import MeshSpec
from shapes.synthetic.revolution import RevolutionProfile, revolved_sdf
from shapes.synthetic.v1_solids import build_vase as build_v1_vase


def build_airplane(rng: np.random.Generator, spec: MeshSpec, *, features: bool = False):
    """Airliner along +x: fuselage, swept wings with engines, stabilisers and a fin.
    With features (v3): the cockpit window (a dent), the wings' trailing roots and the fin's root."""
    length, radius = rng.uniform(0.9, 1.1), rng.uniform(0.09, 0.13)
    fus_r = np.array([length, radius, radius])
    a = Assembly(lambda p: sd_ellipsoid(p, np.zeros(3), fus_r), -fus_r, fus_r)
    a.mark(np.zeros(3), [1.0, 0.0, 0.0], "extremity")  # nose
    a.mark(np.zeros(3), [-1.0, 0.0, 0.0], "extremity")  # tail cone
    sweep = np.deg2rad(rng.uniform(10.0, 35.0))
    span = rng.uniform(0.5, 0.75)
    thickness = 0.04
    for side in (1.0, -1.0):
        axis = np.array([-pm.sin(sweep), side * pm.cos(sweep), 0.0])
        root = np.array([0.05, side * 0.6 * radius, -0.3 * radius])
        centre = root + 0.5 * span * axis
        a.ellipsoid(centre, [0.5 * span + 0.05, 0.16, thickness], k=0.04, axes=frame(axis, [0.0, 0.0, 1.0]))
        a.mark(centre, axis, "extremity")  # wing tip
        a.mark(root + 0.12 * axis, [1.0, 0.0, 0.0], "junction")  # leading edge at the wing root
        engine = root + 0.35 * span * axis + [0.12, 0.0, -0.08]
        a.limb([engine + [-0.16, 0.0, 0.0], engine], [0.05, 0.055], k=0.02, tip=False)
        a.limb([engine, engine + [0.0, 0.0, 0.06]], [0.03, 0.03], k=0.02, tip=False)
        a.mark(engine, [1.0, 0.0, 0.0], "centre")  # engine intake
        stab_axis = np.array([-pm.sin(sweep), side * pm.cos(sweep), 0.05])
        stab_root = np.array([-0.82 * length, side * 0.3 * radius, 0.0])
        stab_c = stab_root + 0.12 * stab_axis
        a.ellipsoid(stab_c, [0.16, 0.07, 0.03], k=0.03, axes=frame(stab_axis, [0.0, 0.0, 1.0]))
        a.mark(stab_c, unit(stab_axis), "extremity")
    fin_c = np.array([-0.8 * length, 0.0, radius + 0.1])
    a.ellipsoid(fin_c, [0.16, 0.13, 0.03], k=0.03, axes=frame([-0.6, 0.0, 1.0], [0.0, 1.0, 0.0]))
    a.mark(fin_c, unit([-0.6, 0.0, 1.0]), "extremity")
    if features:  # sized by the real Plane class (11 landmarks per mesh, 0.79 away from extremities)
        a.feature([0.8 * length, 0.0, 0.0], [0.4, 0.0, 1.0], 0.035, dent=True)  # cockpit window
        for side in (1.0, -1.0):
            a.mark([-0.12, side * 0.6 * radius, -0.3 * radius], [-1.0, side * 0.6, 0.0], "junction")  # trailing root
        a.mark([-0.6 * length, 0.0, 0.5 * radius], [0.0, 0.0, 1.0], "junction")  # fin root
    return (*a.mesh(spec, genus=0), 0)


def build_plier(rng: np.random.Generator, spec: MeshSpec, *, features: bool = False):
    """Pliers lying flat (z up), jaws towards +x, two arms crossing at a pivot at the origin.
    With features (v3): the rivet heads of the pivot (bumps on both faces)."""
    a = Assembly(lambda p: pm.hypot(np.maximum(pm.hypot(p[:, 0], p[:, 1]) - 0.06, 0.0),
                                    np.maximum(np.abs(p[:, 2]) - 0.05, 0.0)) - 0.04,
                 np.array([-0.1, -0.1, -0.09]), np.array([0.1, 0.1, 0.09]))
    a.mark(np.zeros(3), [0.0, 0.0, 1.0], "centre")  # pivot, top
    a.mark(np.zeros(3), [0.0, 0.0, -1.0], "centre")  # pivot, bottom
    jaw = rng.uniform(0.3, 0.5)
    handle = rng.uniform(0.75, 1.0)
    opening = np.deg2rad(rng.uniform(4.0, 12.0))
    for side in (1.0, -1.0):
        jaw_tip = jaw * np.array([pm.cos(opening), side * pm.sin(opening), 0.0])
        bend = np.array([-0.4 * handle, side * rng.uniform(0.07, 0.12), 0.0])
        end = np.array([-handle, side * rng.uniform(0.18, 0.3), 0.0])
        a.limb([end, bend, np.zeros(3), jaw_tip], [0.05, 0.045, 0.055, 0.028], k=0.015, joints=[1],
               joint_hint=[0.0, side, 0.0])
        a.mark(bend + 0.01 * (end - bend), end - bend, "extremity")  # handle end
        if not features:  # v3 leaves the jaw roots out: the real Plier class has 7 landmarks per mesh
            a.mark([0.12, side * 0.02, 0.0], [0.0, side, 0.0], "junction")  # jaw root
    if features:
        for up in (1.0, -1.0):
            a.feature(np.zeros(3), [0.0, 0.0, up], 0.035)
    return (*a.mesh(spec, genus=0), 0)


def build_chair(rng: np.random.Generator, spec: MeshSpec, *, features: bool = False):
    """Four-legged chair facing +x; the back is solid, or a frame with an opening (genus 1).
    With features (v3): where the legs meet the seat, where the back meets it, the seat's front edge."""
    seat_h, half = rng.uniform(0.42, 0.55), np.array([rng.uniform(0.22, 0.3), rng.uniform(0.22, 0.3), 0.035])
    seat_c = np.array([0.0, 0.0, seat_h])
    a = Assembly(lambda p: sd_round_box(p - seat_c, half, 0.02), seat_c - half, seat_c + half)
    a.mark(seat_c, [0.0, 0.0, 1.0], "centre")
    r_leg = rng.uniform(0.025, 0.035)
    splay = rng.uniform(0.0, 0.04)
    for sx in (1.0, -1.0):
        for sy in (1.0, -1.0):
            top = seat_c + [sx * (half[0] - 0.04), sy * (half[1] - 0.04), 0.0]
            a.limb([top, [top[0] + sx * splay, top[1] + sy * splay, r_leg]], [r_leg, r_leg * 0.85], k=0.02,
                   root_k=0.03)
            a.mark(seat_c + [sx * (half[0] - 0.02), sy * (half[1] - 0.02), 0.0], [sx, sy, 0.4], "corner")
    back_h = rng.uniform(0.35, 0.55)
    back_half = np.array([0.025, half[1], 0.5 * back_h])
    back_c = seat_c + [-half[0] + 0.025, 0.0, 0.5 * back_h]
    a.box(back_c, back_half, rounding=0.02, k=0.02)
    top = back_c[2] + back_half[2] - 0.02
    for sy in (1.0, -1.0):
        a.mark([back_c[0], sy * (half[1] - 0.02), top], [0.0, sy, 1.0], "corner")
    genus = 0
    if rng.random() < 0.5:
        hole = np.array([0.1, half[1] - 0.07, 0.5 * back_h - 0.09])
        hole_c = back_c + [0.0, 0.0, 0.02]
        a.subtract(lambda p: sd_round_box(p - hole_c, hole, 0.03), hole_c, float(pm.norm(hole)), k=0.01)
        a.mark([back_c[0], 0.0, top], [0.0, 0.0, 1.0], "centre")  # middle of the top rail
        genus = 1
    else:
        a.mark(back_c, [1.0, 0.0, 0.0], "centre")  # middle of the back rest
    if features:  # sized by the real Chair class (17 landmarks per mesh)
        for sx in (1.0, -1.0):
            for sy in (1.0, -1.0):
                a.mark(seat_c + [sx * (half[0] - 0.04), sy * (half[1] - 0.04), -half[2]], [0.0, 0.0, -1.0],
                       "junction")  # leg under the seat
        for sy in (1.0, -1.0):
            a.mark(seat_c + [-half[0] + 0.05, sy * (half[1] - 0.03), 0.0], [0.3, sy * 0.3, 1.0],
                   "corner")  # where the seat meets the back
        a.mark(seat_c, [1.0, 0.0, 0.3], "centre")  # middle of the seat's front edge
    return (*a.mesh(spec, genus=genus), genus)


def build_table(rng: np.random.Generator, spec: MeshSpec, *, features: bool = False):
    """Table: a rectangular top on four legs. With features (v3): the middles of the top's four
    edges and of its underside."""
    height = rng.uniform(0.6, 0.8)
    half = np.array([rng.uniform(0.5, 0.85), rng.uniform(0.3, 0.5), rng.uniform(0.025, 0.04)])
    top_c = np.array([0.0, 0.0, height])
    a = Assembly(lambda p: sd_round_box(p - top_c, half, 0.015), top_c - half, top_c + half)
    a.mark(top_c, [0.0, 0.0, 1.0], "centre")
    r_leg = rng.uniform(0.03, 0.045)
    inset = rng.uniform(0.05, 0.15)
    for sx in (1.0, -1.0):
        for sy in (1.0, -1.0):
            x, y = sx * (half[0] - inset), sy * (half[1] - min(inset, half[1] - 0.1))
            a.limb([[x, y, height], [x, y, r_leg]], [r_leg, r_leg * 0.9], k=0.02, root_k=0.03)
            a.mark(top_c + [sx * (half[0] - 0.01), sy * (half[1] - 0.01), 0.0], [sx, sy, 0.3], "corner")
            a.mark([x, y, height - half[2] - 2.5 * r_leg], [sx, sy, 0.0], "junction")  # leg under the top
    if features:  # sized by the real Table class (18 landmarks per mesh)
        for axis in (np.array([1.0, 0.0, 0.1]), np.array([-1.0, 0.0, 0.1]), np.array([0.0, 1.0, 0.1]),
                     np.array([0.0, -1.0, 0.1])):
            a.mark(top_c, axis, "centre")  # middle of an edge of the top
        a.mark(top_c, [0.0, 0.0, -1.0], "centre")  # middle of the underside
    return (*a.mesh(spec, genus=0), 0)


def build_glasses(rng: np.random.Generator, spec: MeshSpec, *, features: bool = False):
    """Spectacles facing +x: two lens rims (genus 2), a bridge, temples bent down at the ears.
    With features (v3): the nose pads (bumps on the inner rims)."""
    ry, rz = rng.uniform(0.18, 0.25), rng.uniform(0.12, 0.18)
    tube = rng.uniform(0.028, 0.038)
    centre_y = ry + rng.uniform(0.07, 0.1)
    ell = ry / rz

    def rims(p: np.ndarray) -> np.ndarray:
        out = np.full(len(p), np.inf)
        for cy in (centre_y, -centre_y):
            ring = pm.hypot((p[:, 1] - cy) / ell, p[:, 2]) - rz
            out = np.minimum(out, pm.hypot(ring * np.sqrt(ell), p[:, 0]) - tube)
        return out

    extent = np.array([tube, centre_y + ry + tube, rz + tube])
    a = Assembly(rims, -extent, extent, h_max=0.7 * tube)
    bridge_mid = np.array([0.02, 0.0, 0.5 * rz])
    a.limb([[0.0, centre_y - ry + 0.01, 0.35 * rz], bridge_mid, [0.0, -centre_y + ry - 0.01, 0.35 * rz]],
           [tube, tube * 0.9, tube], k=0.015, tip=False)
    a.mark(bridge_mid, [0.0, 0.0, 1.0], "centre")
    back = rng.uniform(0.8, 1.0)
    for side in (1.0, -1.0):
        hinge = np.array([0.0, side * (centre_y + ry), 0.3 * rz])
        ear = hinge + [-back, side * 0.03, 0.0]
        end = ear + [-0.15, 0.0, -rng.uniform(0.12, 0.2)]
        a.limb([hinge, ear, end], [tube * 0.9, tube * 0.8, tube * 0.8], k=0.015, joints=[1],
               joint_hint=[0.0, 0.0, 1.0])
        a.mark(hinge, [0.5, side, 0.0], "junction")
        a.mark([0.0, side * centre_y, -rz], [0.0, 0.0, -1.0], "corner")  # bottom of the rim
        a.mark([0.0, side * centre_y, rz], [0.0, 0.0, 1.0], "corner")  # top of the rim
    if features:  # the real Glasses class: 10 landmarks per mesh
        for side in (1.0, -1.0):
            a.feature([0.0, side * (centre_y - 0.8 * ry), -0.5 * rz], [-1.0, -side * 0.5, 0.0], 0.8 * tube)  # nose pad
    return (*a.mesh(spec, genus=2), 2)


def build_cup(rng: np.random.Generator, spec: MeshSpec, *, features: bool = False):
    """Cup about +z with one handle towards +y (genus 1). With features (v3): the lip at the
    sides, the base's rim and where the handle meets the wall on the outside."""
    height = rng.uniform(0.8, 1.3)
    r_mid = rng.uniform(0.32, 0.5)
    radii = r_mid + rng.uniform(-0.1, 0.12) * np.linspace(-1, 1, 5) + rng.uniform(-0.03, 0.03, 5)
    profile = RevolutionProfile(rng, height, radii, int(rng.integers(0, 3)))
    wall, floor, k_rim = rng.uniform(0.08, 0.12), rng.uniform(0.1, 0.15), rng.uniform(0.02, 0.04)
    zc, half_h = rng.uniform(0.45, 0.55) * height, rng.uniform(0.25, 0.35) * height
    ell, tube = rng.uniform(0.6, 1.0), rng.uniform(0.055, 0.08)
    r_wall = float(profile(np.linspace(zc - half_h, zc + half_h, 50)).mean())

    def body(p: np.ndarray) -> np.ndarray:
        z, rho = p[:, 2], pm.hypot(p[:, 0], p[:, 1])
        rz, slope = profile.with_slope(z)
        outer = smax(smax(revolved_sdf(rho, rz, slope), -z, k_rim), z - height, k_rim)
        inner = smax(revolved_sdf(rho, rz - wall, slope), floor - z, 0.03)
        return smax(outer, -inner, k_rim)

    def handle(p: np.ndarray) -> np.ndarray:
        z, rho = p[:, 2], pm.hypot(p[:, 0], p[:, 1])
        rz, slope = profile.with_slope(z)
        ring = pm.hypot((p[:, 1] - r_wall) / ell, z - zc) - half_h
        tube_d = pm.hypot(ring * np.sqrt(ell), p[:, 0]) - tube
        return smax(tube_d, -revolved_sdf(rho, rz - 0.5 * wall, slope), 0.01)

    r_top = float(profile(np.array([height]))[0])
    rmax = float(profile(np.linspace(0, height, 200)).max())
    a = Assembly(body, np.array([-rmax, -rmax, 0.0]), np.array([rmax, rmax + ell * half_h + tube, height]),
                 h_max=min(wall / 2.2, tube / 1.4))
    a.field.add(handle, 0.04, np.array([0.0, r_wall, zc]), ell * half_h + half_h + tube + 0.05)
    a.mark([0.0, 0.0, 0.5 * floor], [0.0, 0.0, -1.0], "centre")  # base
    a.mark([0.0, 0.0, 0.5 * floor], [0.0, 0.0, 1.0], "centre")  # cavity floor
    a.mark([0.0, -(r_top - 0.5 * wall), height - 0.02], [0.0, -0.3, 1.0], "corner")  # lip opposite the handle
    a.mark([0.0, r_top - 0.5 * wall, height - 0.02], [0.0, 0.3, 1.0], "corner")  # lip above the handle
    a.mark([0.0, r_wall + ell * half_h, zc], [0.0, 1.0, 0.0], "extremity")  # handle apex
    for sgn in (1.0, -1.0):
        zj = zc + sgn * 0.8 * half_h
        yj = r_wall + ell * half_h * np.sqrt(1.0 - 0.64)
        a.mark([0.0, yj, zj], [0.0, -0.4, sgn], "junction")  # inner side of the handle joins
        if features:
            a.mark([0.0, yj, zj], [0.0, 0.25, sgn], "junction")  # outer side of the handle join
    if features:  # sized by the real Cup class (11 landmarks per mesh, 0.87 away from extremities)
        r_base = float(profile(np.array([0.0]))[0])
        for sx in (1.0, -1.0):
            a.mark([sx * (r_top - 0.5 * wall), 0.0, height - 0.02], [sx * 0.3, 0.0, 1.0], "corner")  # lip at the side
            a.mark([sx * (r_base - 0.05), 0.0, 0.05], [sx, 0.0, -1.0], "corner")  # rim of the base
        a.mark([0.0, -(r_base - 0.05), 0.05], [0.0, -1.0, -1.0], "corner")  # rim of the base, opposite the handle
    return (*a.mesh(spec, genus=1), 1)


def build_vase(rng: np.random.Generator, spec: MeshSpec):
    """v1's vase (already in canonical pose): base centre, top landmark, feet."""
    mesh, anchors, _ = build_v1_vase(rng, spec)
    kinds = ("centre", "extremity") + ("extremity",) * (len(anchors) - 2)
    return mesh, anchors, kinds, 0


def build_spring(rng: np.random.Generator, spec: MeshSpec):
    """Coil spring about +z: a helix of wire with straight tangent ends.

    The helix field is the distance to the helix point at the same angle and the nearest turn
    (an upper bound of the distance, tight near the wire)."""
    turns, coil_r = rng.uniform(3.5, 6.5), rng.uniform(0.25, 0.4)
    wire = rng.uniform(0.045, 0.065)
    pitch = max(rng.uniform(0.16, 0.26), 2.8 * wire)
    t_end = 2 * np.pi * turns

    def helix_point(t: np.ndarray) -> np.ndarray:
        return np.stack([coil_r * pm.cos(t), coil_r * pm.sin(t), pitch * t / (2 * np.pi)], axis=-1)

    def helix(p: np.ndarray) -> np.ndarray:
        theta = np.mod(pm.arctan2(p[:, 1], p[:, 0]), 2 * np.pi)
        turn = np.round((p[:, 2] * 2 * np.pi / pitch - theta) / (2 * np.pi))
        t = np.clip(theta + 2 * np.pi * turn, 0.0, t_end)
        return pm.norm(p - helix_point(t), axis=1) - wire

    ends = helix_point(np.array([0.0, t_end]))
    tangent = helix_point(np.array([1e-3, t_end - 1e-3])) - ends
    r_all = coil_r + wire
    a = Assembly(helix, np.array([-r_all, -r_all, -wire]), np.array([r_all, r_all, ends[1, 2] + wire]),
                 h_max=0.7 * wire)
    for end, inward in zip(ends, tangent, strict=True):
        outward = -unit(inward)
        a.limb([end + 0.02 * unit(inward), end + 0.15 * outward], [wire, wire], k=0.005)
    return (*a.mesh(spec, genus=0), 0)


def build_mech(rng: np.random.Generator, spec: MeshSpec, *, features: bool = False):
    """Machined block: rounded box with a cylindrical boss on top and a through hole (genus 1).
    With features (v3): two blind screw holes (dents) in the top face."""
    half = np.array([rng.uniform(0.45, 0.75), rng.uniform(0.3, 0.45), rng.uniform(0.12, 0.22)])
    a = Assembly(lambda p: sd_round_box(p, half, 0.03), -half, half)
    for sx in (1.0, -1.0):
        for sy in (1.0, -1.0):
            for sz in (1.0, -1.0):
                a.mark(half * [sx, sy, sz] - 0.04 * np.array([sx, sy, sz]), [sx, sy, sz], "corner")
    boss_x = rng.uniform(0.1, 0.3) * half[0]
    boss_r = rng.uniform(0.1, 0.16)
    a.limb([[boss_x, 0.0, half[2] - 0.05], [boss_x, 0.0, half[2] + rng.uniform(0.12, 0.25)]], [boss_r, boss_r],
           k=0.03, tip=False)
    a.mark([boss_x, 0.0, half[2]], [0.0, 0.0, 1.0], "centre")
    hole_c, hole_r = np.array([-0.55 * half[0], 0.0, 0.0]), rng.uniform(0.07, 0.11)
    a.subtract(lambda p: pm.hypot(p[:, 0] - hole_c[0], p[:, 1] - hole_c[1]) - hole_r
               + np.maximum(np.abs(p[:, 2]) - 2.0 * half[2], 0.0), hole_c, hole_r + 2.0 * half[2], k=0.02)
    if features:
        for sy in (1.0, -1.0):
            a.feature([0.7 * half[0], sy * 0.6 * half[1], 0.0], [0.0, 0.0, 1.0], 0.03, dent=True)
            a.feature([0.7 * half[0], sy * 0.6 * half[1], 0.0], [0.0, 0.0, -1.0], 0.03, dent=True)  # underneath
            a.mark([0.0, 0.0, 0.0], [0.0, sy, 0.0], "centre")  # middle of a long side
        for sz in (1.0, -1.0):  # the through hole's rim, on the side towards the block's middle
            a.mark([hole_c[0] + hole_r + 0.03, 0.0, 0.0], [0.0, 0.0, sz], "corner")
    return (*a.mesh(spec, genus=1), 1)

