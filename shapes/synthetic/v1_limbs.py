"""Synthetic v1 builders of limbed shapes: star blobs, creatures, hands (random pose applied later)."""
from __future__ import annotations

import numpy as np
import trimesh

from shapes.synthetic import portable as pm
from shapes.synthetic.fields import (
    Blend,
    random_directions,
    rotate_towards,
    sd_ellipsoid,
    sd_round_box,
    separated_directions,
    unit,
)
from shapes.synthetic.meshing import MeshSpec, implicit_mesh


# --------------------------------------------------------------------------------------------
# Category builders. Each takes (rng, MeshSpec) and returns (mesh, GT anchor points
# (K, 3), whether the anchors lie on the surface), in a canonical frame; GT mapping, noise,
# pose and checks are applied by generate_shape.
# --------------------------------------------------------------------------------------------
def build_star(rng: np.random.Generator, spec: MeshSpec) -> tuple[trimesh.Trimesh, np.ndarray, bool]:
    """Star blob: the surface |p| = r(p / |p|). Returns (mesh, tip points (K, 3), True)."""
    # Each term of r: (axis (3,), height, angular width, exponent); r = 1 + sum h exp(-(t/w)^p)
    # with t the angle to the axis, plus three low-frequency waves (amp, freq, phase, direction).
    n_main = int(rng.integers(3, 8))
    axes = separated_directions(rng, n_main, np.deg2rad(45.0))
    n_main = len(axes)
    waves = [
        (rng.uniform(0.0, 0.06), rng.uniform(1.0, 3.0), rng.uniform(0, 2 * np.pi), random_directions(rng, 1)[0])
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
        d = random_directions(rng, 1)[0]
        if (pm.arccos(np.clip(pm.dot3(axes, d), -1.0, 1.0)) < 0.8 * widths + 0.25).any():
            continue
        w = rng.uniform(0.06, 0.12)
        bumps.append((d, w * rng.uniform(0.25, 0.6) * (1.0 if rng.random() < 0.6 else -0.7), w, 2.0))
        placed += 1

    b_dir = np.array([b[0] for b in bumps])  # (B, 3)
    b_h = np.array([b[1] for b in bumps])
    b_w = np.array([b[2] for b in bumps])
    b_blunt = np.array([b[3] == 4.0 for b in bumps])
    b_cut = pm.cos(np.minimum(3.5 * b_w, np.pi))

    def radius(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """r(u) (N,) at unit directions u (N, 3), and a bound (N,) on its angular gradient."""
        r = np.ones(len(u))
        g = np.zeros(len(u))
        for amp, freq, phase, d in waves:
            r += amp * pm.cos(freq * pm.dot3(u, d) + phase)
            g += amp * freq
        # Only (point, bump) pairs within 3.5 widths of the bump axis (the rest add < 1e-5 h).
        rows, cols = np.nonzero(pm.rows_dot(u, b_dir) > b_cut)
        t = pm.arccos(np.clip(np.einsum("ij,ij->i", u[rows], b_dir[cols]), -1.0, 1.0)) / b_w[cols]
        t2 = t * t
        blunt = b_blunt[cols]
        e = pm.exp(-np.where(blunt, t2 * t2, t2))
        r += np.bincount(rows, weights=e * b_h[cols], minlength=len(u))
        slope = e * np.where(blunt, 4.0 * t2 * t, 2.0 * t) * np.abs(b_h[cols]) / b_w[cols]
        g += np.bincount(rows, weights=slope, minlength=len(u))
        return r, g

    def sdf(p: np.ndarray) -> np.ndarray:
        rho = np.maximum(pm.norm(p, axis=1), 1e-9)
        r, g = radius(p / rho[:, None])
        return (rho - r) / np.sqrt(1.0 + (g / rho) ** 2)

    tips = axes * radius(axes)[0][:, None]
    ext = float(np.abs(tips).max()) + 0.3
    lo, hi = np.full(3, -ext), np.full(3, ext)
    mesh, tips = implicit_mesh(sdf, lo, hi, spec, genus=0, h_max=0.06, anchors=tips)
    return mesh, tips, True


def build_creature(rng: np.random.Generator, spec: MeshSpec) -> tuple[trimesh.Trimesh, np.ndarray, bool]:
    """Limbed creature (body along x, up = z), genus 0. Returns (mesh, GT anchors (K, 3), True)."""
    body = np.array([rng.uniform(0.8, 1.25), rng.uniform(0.33, 0.5), rng.uniform(0.3, 0.45)])
    sdf = Blend(lambda p: sd_ellipsoid(p, np.zeros(3), body))
    gt: list[np.ndarray] = []
    r_leg = _creature_legs(rng, sdf, body, gt)
    h_max = _creature_head(rng, sdf, body, gt, min(r_leg * 0.6, 0.05))
    # Tail.
    if rng.random() < 0.6:
        tb = np.array([-0.92 * body[0], 0.0, 0.2 * body[2]])
        td = unit(np.array([-1.0, rng.uniform(-0.4, 0.4), rng.uniform(-0.3, 0.9)]))
        te = tb + rng.uniform(0.4, 0.8) * td
        rt = rng.uniform(0.035, 0.06)
        sdf.cone(tb, te, rt * 1.6, rt, 0.05)
        gt.append(te + rt * td)
        h_max = min(h_max, 1.1 * rt)
    _creature_distractors(rng, sdf, body)
    gt_arr = np.array(gt)
    lo = np.minimum(gt_arr.min(0), -body) - 0.4
    hi = np.maximum(gt_arr.max(0), body) + 0.4
    mesh, gt_arr = implicit_mesh(sdf, lo, hi, spec, genus=0, h_max=h_max, anchors=gt_arr)
    return mesh, gt_arr, True


def _creature_legs(rng: np.random.Generator, sdf: Blend, body: np.ndarray, gt: list[np.ndarray]) -> float:
    """Legs in pairs (or staggered) along the body, hanging down and slightly outwards, each
    foot (or flattened paw) a GT anchor appended to `gt`; returns the leg radius."""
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
        d1 = unit(np.array([rng.uniform(-0.3, 0.3), side * rng.uniform(0.2, 0.7), -1.0]))
        l1 = leg_len * rng.uniform(0.45, 0.55)
        knee = hip + l1 * d1
        d2 = unit(np.array([rng.uniform(-0.5, 0.5), side * rng.uniform(-0.1, 0.3), -1.0]))
        l2 = leg_len * rng.uniform(0.45, 0.6)
        foot = knee + l2 * d2
        r1, r2, r3 = r_leg, r_leg * rng.uniform(0.7, 0.9), r_leg * rng.uniform(0.55, 0.75)
        sdf.cone(hip, knee, r1, r2, 0.08)
        sdf.cone(knee, foot, r2, r3, 0.03)
        if paws:
            radii = np.array([rng.uniform(1.6, 2.2), 1.15, 0.75]) * r3
            centre = foot + np.array([0.5 * r3, 0.0, -0.25 * r3])
            sdf.add(lambda p, c=centre, rr=radii: sd_ellipsoid(p, c, rr), 0.03, centre, 1.5 * radii.max())
            gt.append(centre - np.array([0.0, 0.0, radii[2]]))
        else:
            gt.append(foot + r3 * d2)
    return float(r_leg)


def _creature_head(rng: np.random.Generator, sdf: Blend, body: np.ndarray, gt: list[np.ndarray],
                   h_max: float) -> float:
    """Neck and head at the front (the snout tip a GT anchor), and for half of the creatures
    two small tapered ears on top (their tips GT); returns `h_max` lowered for the ears."""
    neck_base = np.array([0.85 * body[0], 0.0, 0.3 * body[2]])
    nd = unit(np.array([rng.uniform(0.3, 1.0), rng.uniform(-0.2, 0.2), rng.uniform(0.4, 1.0)]))
    neck_len = rng.uniform(0.3, 0.7)
    head_c = neck_base + neck_len * nd
    head_r = np.array([rng.uniform(0.22, 0.34), rng.uniform(0.15, 0.22), rng.uniform(0.15, 0.22)])
    r_neck = rng.uniform(0.1, 0.16)
    sdf.cone(neck_base, head_c, r_neck * 1.2, r_neck, 0.1)
    # Head: ellipsoid elongated along the snout direction (rotated into x by construction).
    snout = unit(np.array([1.0, 0.0, rng.uniform(-0.4, 0.2)]))
    e1 = snout
    e2 = np.array([0.0, 1.0, 0.0])
    e3 = np.cross(e1, e2)
    rot = np.stack([e1, e2, e3])  # rows: local axes

    def head(p: np.ndarray) -> np.ndarray:
        return sd_ellipsoid(pm.transform(p - head_c, rot), np.zeros(3), head_r)

    sdf.add(head, 0.08, head_c, 1.5 * head_r.max())
    gt.append(head_c + head_r[0] * snout)
    if rng.random() < 0.5:
        length, r_ear = rng.uniform(0.12, 0.22), rng.uniform(0.04, 0.055)
        for side in (1.0, -1.0):
            base = head_c - 0.3 * head_r[0] * snout + side * 0.55 * head_r[1] * e2 + 0.75 * head_r[2] * e3
            d = unit(e3 + side * rng.uniform(0.3, 0.8) * e2 - rng.uniform(0.1, 0.5) * snout)
            sdf.cone(base, base + length * d, r_ear, 0.5 * r_ear, 0.03)
            gt.append(base + (length + 0.5 * r_ear) * d)
        h_max = min(h_max, 0.8 * r_ear)
    return h_max


def _creature_distractors(rng: np.random.Generator, sdf: Blend, body: np.ndarray) -> None:
    """Knobs and dents on the upper body (no GT): the false positives a curvature detector finds."""
    for _ in range(int(rng.integers(3, 11))):
        d = unit(rng.normal(size=3) * np.array([1.0, 1.0, 0.6]) + np.array([0, 0, 0.5]))
        rk = rng.uniform(0.04, 0.08)
        sdf.sphere(d / pm.norm(d / body) + rng.uniform(0.0, 0.4) * rk * d, rk, 0.02)
    for _ in range(int(rng.integers(0, 5))):
        d = unit(rng.normal(size=3))
        sdf.sphere(d / pm.norm(d / body) + 0.04 * d, rng.uniform(0.07, 0.11), 0.02, subtract=True)


def build_hand(rng: np.random.Generator, spec: MeshSpec) -> tuple[trimesh.Trimesh, np.ndarray, bool]:
    """Hand: palm in the x-y plane (fingers along +y, back of hand +z).

    Genus 0. Returns (mesh, GT anchors (K, 3), True)."""
    half = np.array([rng.uniform(0.38, 0.48), rng.uniform(0.42, 0.52), rng.uniform(0.1, 0.13)])
    sdf = Blend(lambda p: sd_round_box(p, half, 0.08))
    gt: list[np.ndarray] = []
    n_fingers = 4 if rng.random() < 0.8 else 3
    r_f = rng.uniform(0.07, 0.09)
    xs = np.linspace(-1, 1, n_fingers) * (half[0] - r_f * 1.1)
    r_f = min(r_f, 0.36 * (xs[1] - xs[0]))  # keep a gap of at least 0.28 x spacing between fingers
    spread = rng.uniform(0.05, 0.25)
    up = np.array([0.0, 0.0, 1.0])
    joints_all = []
    for x in xs:
        ang = spread * (x / half[0])
        d = np.array([pm.sin(ang), pm.cos(ang), 0.0])
        length = rng.uniform(0.65, 0.95) * (1.0 - 0.25 * abs(x / half[0]))
        p0 = np.array([x, half[1] - 0.05, 0.0])
        pts, rads = [p0], [r_f]
        for seg in (0.45, 0.3, 0.25):
            d = rotate_towards(d, -up, rng.uniform(0.0, 0.4))
            pts.append(pts[-1] + seg * length * d)
            rads.append(rads[-1] * 0.9)
        for a, b, ra, rb in zip(pts[:-1], pts[1:], rads[:-1], rads[1:], strict=True):
            sdf.cone(a, b, ra, rb, 0.015)
        gt.append(pts[-1] + rads[-1] * d)
        joints_all.append((pts, rads))
    # Thumb from the side of the palm, pointing out and up.
    side = 1.0 if rng.random() < 0.5 else -1.0
    p0 = np.array([side * (half[0] - 0.1), -0.1 * half[1], -0.02])
    d = unit(np.array([side * 1.0, rng.uniform(0.6, 1.2), rng.uniform(-0.6, 0.0)]))
    pts, rads = [p0], [r_f * 1.3]
    for seg in (0.3, 0.25, 0.22):
        pts.append(pts[-1] + seg * d)
        rads.append(rads[-1] * 0.85)
        d = rotate_towards(d, np.array([0.0, 1.0, -0.5]), rng.uniform(0.0, 0.35))
    for a, b, ra, rb in zip(pts[:-1], pts[1:], rads[:-1], rads[1:], strict=True):
        sdf.cone(a, b, ra, rb, 0.03)
    last = unit(pts[-1] - pts[-2])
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
            dj = unit(pts[2] - pts[1])
            dorsal = unit(up - pm.dot3(up, dj) * dj)
            sdf.sphere(pts[1] + 0.75 * rads[1] * dorsal, rng.uniform(0.35, 0.5) * rads[1], 0.015)
    if rng.random() < 0.4:
        yb, rb, tb = b[1] + rng.uniform(0.25, 0.6) * fl, fr * 0.93, rng.uniform(0.025, 0.04)
        def bracelet(p: np.ndarray) -> np.ndarray:
            return pm.hypot(pm.hypot(p[:, 0], p[:, 2]) - rb, p[:, 1] - yb) - tb

        sdf.add(bracelet, 0.01, np.array([0.0, yb, 0.0]), rb + tb)

    gt_arr = np.array(gt)
    lo = np.minimum(gt_arr.min(0), -half) - 0.3
    hi = np.maximum(gt_arr.max(0), half) + 0.3
    gap = (xs[1] - xs[0]) - 2 * r_f if n_fingers > 1 else r_f
    mesh, gt_arr = implicit_mesh(sdf, lo, hi, spec, genus=0, h_max=min(r_f / 2.2, gap / 1.6), anchors=gt_arr)
    return mesh, gt_arr, True


# Per category: builder, range of target face counts (drawn log-uniformly), and the share of
# shapes meshed adaptively (simplified) rather than uniformly. Vases and mugs are always
# uniform: simplification would leave their flat bases (where GT points lie) with a handful of
