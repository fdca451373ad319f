"""Synthetic v1 builders of solids: rounded polyhedra, vases, mugs."""
from __future__ import annotations

import numpy as np
import trimesh

from shapes.synthetic import portable as pm
from shapes.synthetic.fields import Blend, ring_points, sd_sphere, smax, smin
from shapes.synthetic.meshing import MeshSpec, Reject, implicit_mesh
from shapes.synthetic.revolution import RevolutionProfile, revolved_sdf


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
        v = np.concatenate([ring_points(3, -0.6), ring_points(3, 0.6)])
    elif kind == "prism5":
        v = np.concatenate([ring_points(5, -0.55), ring_points(5, 0.55)])
    elif kind == "pyramid4":
        v = np.concatenate([ring_points(4, -0.5, phase=np.pi / 4), [[0, 0, 0.9]]])
    elif kind == "pyramid5":
        v = np.concatenate([ring_points(5, -0.5), [[0, 0, 0.9]]])
    else:  # bipyramid3
        v = np.concatenate([ring_points(3, 0.0), [[0, 0, 1.0], [0, 0, -1.0]]])
    v = v * rng.uniform(0.7, 1.3, 3) + rng.normal(scale=0.04, size=v.shape)
    return v - v.mean(0)


def build_polyhedron(rng: np.random.Generator, spec: MeshSpec) -> tuple[trimesh.Trimesh, np.ndarray, bool]:
    """Rounded polyhedron, genus 0. Returns (mesh, sharp corners (K, 3), False): the corners lie
    off the rounded surface, their GT vertex is simply the nearest one."""
    corners = _polyhedron_vertices(rng)
    hull = trimesh.convex.convex_hull(corners)
    if len(hull.vertices) != len(corners):
        raise Reject("a corner is not extreme")
    normals = pm.face_normals(np.asarray(hull.vertices), np.asarray(hull.faces))
    offsets = pm.dot3(normals, hull.triangles[:, 0])
    normals_all = normals
    # Merge (nearly) coplanar hull triangles into one plane each.
    keys = np.round(np.concatenate([normals, offsets[:, None]], 1), 6)
    _, first = np.unique(keys, axis=0, return_index=True)
    normals, offsets = normals[first], offsets[first]
    rho = rng.uniform(0.03, 0.07)

    def planes(p: np.ndarray) -> np.ndarray:
        z = (pm.rows_dot(p, normals) - offsets) / rho
        zmax = z.max(axis=1, keepdims=True)
        return rho * (zmax[:, 0] + pm.log(pm.exp(z - zmax).sum(axis=1)))

    # Distractors on the faces: small dents (or studs), away from the corners.
    sdf = Blend(planes)
    tri_area = hull.area_faces / hull.area_faces.sum()
    for _ in range(int(rng.integers(3, 10))):
        for _try in range(30):
            fi = rng.choice(len(hull.faces), p=tri_area)
            b = rng.dirichlet([2.0, 2.0, 2.0])
            pt = pm.dot3(hull.triangles[fi].T, b)
            if pm.norm(corners - pt, axis=1).min() > 0.3:
                n = normals_all[fi]
                r = rng.uniform(0.04, 0.08)
                dent = rng.random() < 0.7
                depth = rng.uniform(0.4, 0.7) * r  # how deep the pit / how high the stud
                sdf.sphere(pt + n * (r - depth if dent else depth - r), r, 0.02, subtract=dent)
                break

    lo, hi = corners.min(0) - 0.2, corners.max(0) + 0.2
    mesh, corners = implicit_mesh(sdf, lo, hi, spec, genus=0, h_max=0.04, anchors=corners, on_surface=False)
    return mesh, corners, False



def build_vase(rng: np.random.Generator, spec: MeshSpec) -> tuple[trimesh.Trimesh, np.ndarray, bool]:
    """Vase about the z axis, base at z = 0, genus 0. Returns (mesh, GT anchors (K, 3), True)."""
    H = rng.uniform(1.4, 2.4)
    radii = np.concatenate([[rng.uniform(0.3, 0.55)], rng.uniform(0.25, 0.8, 3), [rng.uniform(0.15, 0.5)]])
    r = RevolutionProfile(rng, H, radii, int(rng.integers(1, 5)))
    k_rim = rng.uniform(0.03, 0.08)
    style = rng.choice(["closed", "knob", "open"])
    wall = rng.uniform(0.12, 0.18)
    floor = rng.uniform(0.3, 0.45)  # thick, so base centre and cavity floor are well apart
    knob_r = rng.uniform(0.08, 0.14)
    n_feet = int(rng.choice([3, 4])) if rng.random() < 0.3 else 0
    foot_r = rng.uniform(0.07, 0.11)
    foot_ph = rng.uniform(0, 2 * np.pi)
    r0 = float(r(np.array([0.0]))[0])
    feet = list(0.8 * r0 * ring_points(n_feet, 0.0, phase=foot_ph) * np.array([1.0, 1.0, 0.0])) if n_feet else []
    r_top = float(r(np.array([H]))[0])
    if style == "open" and r_top - wall < 0.12:
        raise Reject("mouth too narrow for an open vase")

    def sdf(p: np.ndarray) -> np.ndarray:
        z = p[:, 2]
        rho = pm.hypot(p[:, 0], p[:, 1])
        rz, slope = r.with_slope(z)
        f = smax(smax(revolved_sdf(rho, rz, slope), -z, k_rim), z - H, k_rim)
        if style == "open":
            inner = smax(revolved_sdf(rho, rz - wall, slope), floor - z, 0.03)
            f = smax(f, -inner, 0.03)
        elif style == "knob":
            f = smin(f, sd_sphere(p, np.array([0.0, 0.0, H + 0.6 * knob_r]), knob_r), 0.04)
        for c in feet:
            f = smin(f, sd_sphere(p, c, foot_r), 0.04)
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
    mesh, gt_arr = implicit_mesh(sdf, lo, hi, spec, genus=0, h_max=h_max, anchors=gt_arr)
    return mesh, gt_arr, True


def build_mug(rng: np.random.Generator, spec: MeshSpec) -> tuple[trimesh.Trimesh, np.ndarray, bool]:
    """Mug with 1 or 2 handles (genus 1 or 2). Returns (mesh, GT anchors (K, 3), True)."""
    H = rng.uniform(0.9, 1.5)
    r_mid = rng.uniform(0.35, 0.55)
    taper = rng.uniform(-0.12, 0.12)
    radii = r_mid + taper * np.linspace(-1, 1, 5) + rng.uniform(-0.03, 0.03, 5)
    r = RevolutionProfile(rng, H, radii, int(rng.integers(0, 3)))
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
        e_r, e_t = np.array([pm.cos(phi), pm.sin(phi), 0.0]), np.array([-pm.sin(phi), pm.cos(phi), 0.0])
        handles.append((e_r, e_t))

    def handle_sdf(p: np.ndarray, e_r: np.ndarray, e_t: np.ndarray, mid_wall: np.ndarray) -> np.ndarray:
        x = pm.dot3(p, e_r) - r_wall  # radial offset from the wall
        y = pm.dot3(p, e_t)  # out of the handle plane
        z = p[:, 2] - zc
        ring = pm.hypot(x / ell, z) - R
        d = pm.hypot(ring * np.sqrt(ell), y) - rt  # approximate tube around an ellipse
        # Keep the part outside the middle of the wall (follows the wall's curvature).
        return smax(d, -mid_wall, 0.01)

    def sdf(p: np.ndarray) -> np.ndarray:
        z = p[:, 2]
        rho = pm.hypot(p[:, 0], p[:, 1])
        rz, slope = r.with_slope(z)
        outer = smax(smax(revolved_sdf(rho, rz, slope), -z, k_rim), z - H, k_rim)
        inner = smax(revolved_sdf(rho, rz - wall, slope), floor - z, 0.03)
        f = smax(outer, -inner, k_rim)
        mid_wall = revolved_sdf(rho, rz - 0.5 * wall, slope)
        for e_r, e_t in handles:
            f = smin(f, handle_sdf(p, e_r, e_t, mid_wall), 0.04)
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
    mesh, gt_arr = implicit_mesh(sdf, lo, hi, spec, genus=n_handles, h_max=h_max, anchors=gt_arr)
    return mesh, gt_arr, True
