"""Surfaces of revolution: a radius profile along the axis and its approximate distance field."""
from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator

from shapes.synthetic import portable as pm


class RevolutionProfile:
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
            g = a * pm.exp(-0.5 * u * u)
            r = r + g
            dr = dr - np.where(inside, g * u / s, 0.0)
        return r, dr


def revolved_sdf(rho: np.ndarray, r: np.ndarray, slope: np.ndarray) -> np.ndarray:
    """Approximate distance to the surface of revolution rho = r(z): (rho - r) / sqrt(1 + r'^2),
    from the distance to the axis rho (N,), the radius r (N,) and its slope (N,) at the points."""
    return (rho - r) / np.sqrt(1.0 + slope * slope)
