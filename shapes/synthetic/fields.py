"""Signed-distance fields of the synthetic generators: vector helpers, primitives, smooth
Boolean operators and the bounded blend of many primitives (negative inside)."""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from shapes.synthetic import portable as pm


# --------------------------------------------------------------------------------------------
# Small geometric helpers
# --------------------------------------------------------------------------------------------
def unit(v: np.ndarray) -> np.ndarray:
    """Normalise vectors along the last axis. (..., 3) -> (..., 3)."""
    return v / pm.norm(v, axis=-1, keepdims=True)


def random_directions(rng: np.random.Generator, n: int) -> np.ndarray:
    """n uniform random unit vectors, (n, 3)."""
    return unit(rng.normal(size=(n, 3)))


def separated_directions(rng: np.random.Generator, n: int, min_angle: float) -> np.ndarray:
    """Up to n unit vectors pairwise at least ``min_angle`` radians apart (dart throwing), (k, 3)."""
    out: list[np.ndarray] = []
    cos_max = pm.cos(min_angle)
    for _ in range(200 * n):
        d = random_directions(rng, 1)[0]
        if all(pm.dot3(d, o) < cos_max for o in out):
            out.append(d)
            if len(out) == n:
                break
    return np.array(out)


def rotate_towards(d: np.ndarray, towards: np.ndarray, angle: float) -> np.ndarray:
    """Rotate unit vector d (3,) by ``angle`` radians in the plane of d and ``towards`` (3,)."""
    perp = towards - pm.dot3(towards, d) * d
    n = pm.norm(perp)
    if n < 1e-12:
        return d
    return pm.cos(angle) * d + pm.sin(angle) * perp / n


def nearest_vertex(vertices: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Index of the vertex (V, 3) nearest to each point (K, 3) -> (K,) int64."""
    d2 = ((vertices[None, :, :] - points[:, None, :]) ** 2).sum(-1)
    return d2.argmin(axis=1).astype(np.int64)


# --------------------------------------------------------------------------------------------
# Signed distance functions and smooth Boolean operators (negative inside)
# --------------------------------------------------------------------------------------------
SDF = Callable[[np.ndarray], np.ndarray]


def smin(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Polynomial smooth minimum (smooth union) of two fields, blend radius k."""
    if k <= 0:
        return np.minimum(a, b)
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b + (a - b) * h - k * h * (1.0 - h)


def smax(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Smooth maximum (smooth intersection / difference) of two fields, blend radius k."""
    return -smin(-a, -b, k)


def row_norm(v: np.ndarray) -> np.ndarray:
    """Row norms of v (N, 3) -> (N,)."""
    return np.sqrt(np.einsum("ij,ij->i", v, v))


def sd_sphere(p: np.ndarray, c: np.ndarray, r: float) -> np.ndarray:
    """Sphere of centre c (3,) radius r at points p (N, 3) -> (N,)."""
    return row_norm(p - c) - r


def sd_round_cone(p: np.ndarray, a: np.ndarray, b: np.ndarray, ra: float, rb: float) -> np.ndarray:
    """Tapered capsule from a (3,) radius ra to b (3,) radius rb, at p (N, 3) -> (N,).

    The radius is interpolated linearly along the segment (a close bound of the true distance
    for the mild tapers used here)."""
    ab = b - a
    pa = p - a
    t = np.clip(pm.dot3(pa, ab) / float(pm.dot3(ab, ab)), 0.0, 1.0)
    return row_norm(pa - t[:, None] * ab) - (ra + t * (rb - ra))


def sd_ellipsoid(p: np.ndarray, c: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Axis-aligned ellipsoid (centre c (3,), semi-axes radii (3,)) at p (N, 3) -> (N,).

    Uses the first-order bound k0 (k0 - 1) / k1 with k0 = |q / r|, k1 = |q / r^2|."""
    q = p - c
    k0 = pm.norm(q / radii, axis=1)
    k1 = pm.norm(q / radii**2, axis=1)
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-12)


def sd_round_box(p: np.ndarray, half: np.ndarray, r: float) -> np.ndarray:
    """Axis-aligned box of half sizes ``half`` (3,) rounded by r, centred at 0, p (N, 3) -> (N,)."""
    q = np.abs(p) - (half - r)
    outside = pm.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    return outside + inside - r


class Blend:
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
        """Smooth union with a tapered capsule (see ``sd_round_cone``)."""
        bound = 0.5 * pm.norm(b - a) + max(ra, rb)
        self.add(lambda p: sd_round_cone(p, a, b, ra, rb), k, 0.5 * (a + b), bound)

    def sphere(self, c: np.ndarray, r: float, k: float, subtract: bool = False) -> None:
        """Smooth union with (or, subtract=True, smooth difference of) a sphere."""
        self.add(lambda p: sd_sphere(p, c, r), k, c, r, subtract)

    def __call__(self, p: np.ndarray) -> np.ndarray:
        f = np.array(self.base(p), dtype=np.float64)
        if not self.items:
            return f
        centres = np.array([it[2] for it in self.items])  # (M, 3)
        radii = np.array([it[3] for it in self.items])
        # Lower bounds of all primitives at once, (N, M): |p - c| - r.
        d2 = np.einsum("ij,ij->i", p, p)[:, None] - 2.0 * pm.rows_dot(p, centres)
        d2 += np.einsum("ij,ij->i", centres, centres)
        lower = np.sqrt(np.maximum(d2, 0.0)) - radii - 1e-9
        for j, (fn, k, _, _, subtract) in enumerate(self.items):
            # union changes f only where g < f + k; difference smax(f, -g) only where g < k - f
            idx = np.nonzero(lower[:, j] < (k - f if subtract else f + k))[0]
            if len(idx):
                g = fn(p[idx])
                f[idx] = smax(f[idx], -g, k) if subtract else smin(f[idx], g, k)
        return f



def ring_points(n: int, z: float, phase: float = 0.0) -> np.ndarray:
    """n points (n, 3) evenly spaced on the unit circle at height z."""
    a = phase + 2.0 * np.pi * np.arange(n) / n
    return np.stack([pm.cos(a), pm.sin(a), np.full(n, z)], axis=1)
