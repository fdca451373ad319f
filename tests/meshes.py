"""Test meshes: small analytic and bumpy meshes with known answers, and the optional real
meshes (``SCHELLING_SHARED_MESHES``, default ../shared/meshes beside the project). Plain
functions: a test module imports what it needs from here, fixtures live in conftest.py."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import trimesh

from geometry.mesh import Mesh
from shapes.sample import Sample

REPO = Path(__file__).resolve().parent.parent
SHARED_MESHES = Path(os.environ.get("SCHELLING_SHARED_MESHES", REPO.parent / "shared" / "meshes"))


def icosphere(subdivisions: int = 3, radius: float = 1.0) -> Mesh:
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return Mesh(sphere.vertices, sphere.faces, name=f"icosphere{subdivisions}")


def torus(major: float = 1.0, minor: float = 0.35, sections: int = 48, rings: int = 24) -> Mesh:
    """Genus-1 torus from a regular (u, v) grid."""
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, sections, endpoint=False),
                       np.linspace(0, 2 * np.pi, rings, endpoint=False), indexing="ij")
    vertices = np.stack([(major + minor * np.cos(v)) * np.cos(u), (major + minor * np.cos(v)) * np.sin(u),
                         minor * np.sin(v)], axis=-1).reshape(-1, 3)
    idx = np.arange(sections * rings).reshape(sections, rings)
    a, b = idx, np.roll(idx, -1, axis=0)
    c, d = np.roll(b, -1, axis=1), np.roll(a, -1, axis=1)
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return Mesh(vertices, faces, name="torus")


def double_torus(resolution: int = 64) -> Mesh:
    """Genus-2 surface: marching cubes of a smooth union of two tori (skimage)."""
    from skimage.measure import marching_cubes

    grid = np.linspace(-2.8, 2.8, resolution)
    x, y, z = np.meshgrid(grid, grid, grid, indexing="ij")

    def torus_sdf(cx):
        q = np.sqrt((x - cx) ** 2 + y ** 2) - 1.0
        return np.sqrt(q ** 2 + z ** 2) - 0.35

    field = np.minimum(torus_sdf(-1.2), torus_sdf(1.2))
    verts, faces, _, _ = marching_cubes(field, level=0.0, spacing=(grid[1] - grid[0],) * 3)
    mesh = trimesh.Trimesh(verts, faces, process=True)
    return Mesh(mesh.vertices, mesh.faces, name="double_torus")


def bumpy_sphere(seed: int, subdivisions: int = 2) -> Sample:
    """Icosphere with a few radial bumps; GT = the bump tips."""
    ico = trimesh.creation.icosphere(subdivisions=subdivisions)
    rng = np.random.default_rng(seed)
    v = np.asarray(ico.vertices)
    tips = rng.choice(len(v), 4, replace=False)
    radius = np.ones(len(v))
    for t in tips:
        radius += 0.35 * np.exp(-np.sum((v - v[t]) ** 2, axis=1) / 0.08)
    mesh = Mesh(v * radius[:, None], ico.faces, name=f"bumpy{seed}")
    return Sample(f"bumpy{seed}", "bumpy", mesh, tips)


def bumpy_icosphere_20k(name: str) -> Mesh:
    """The speed benchmarks' mesh: an icosphere of 10,242 vertices and 20,480 faces, each vertex
    moved radially by 2% seeded Gaussian noise."""
    sphere = trimesh.creation.icosphere(subdivisions=5)
    rng = np.random.default_rng(0)
    vertices = sphere.vertices * (1 + 0.02 * rng.standard_normal((len(sphere.vertices), 1)))
    return Mesh(vertices, sphere.faces, name=name)


def noisy_ellipsoid(subdivisions: int = 3, seed: int = 1) -> Mesh:
    """Icosphere with radial noise, stretched to axes (1, 0.7, 0.5): no symmetry left."""
    ico = trimesh.creation.icosphere(subdivisions)
    rng = np.random.default_rng(seed)
    radial = 1.0 + 0.05 * rng.standard_normal((len(ico.vertices), 1))
    return Mesh(np.asarray(ico.vertices) * radial * np.array([1.0, 0.7, 0.5]), ico.faces, name="ellipsoid")


def spiky_sphere(subdivisions: int = 4, height: float = 0.5, width: float = 0.25, seed: int = 0):
    """Unit icosphere with 5 sharp cusps at icosahedron vertices.

    Returns:
        mesh, (5, 3) unit spike directions, (V,) angle of each vertex to its nearest spike.
    """
    ico = trimesh.creation.icosphere(subdivisions)
    unit = np.asarray(ico.vertices) / np.linalg.norm(ico.vertices, axis=1, keepdims=True)
    centres = unit[[0, 3, 5, 8, 10]]
    angle = np.arccos(np.clip(unit @ centres.T, -1.0, 1.0)).min(axis=1)
    vertices = unit * (1.0 + height * np.clip(1.0 - angle / width, 0.0, None) ** 2)[:, None]
    vertices += np.random.default_rng(seed).normal(scale=1e-3, size=vertices.shape)
    return Mesh(vertices, ico.faces, name="spiky"), centres, angle


def rigidly_moved(mesh: Mesh, scale: float = 3.7) -> Mesh:
    from scipy.spatial.transform import Rotation

    rotation = Rotation.from_euler("xyz", [0.3, -1.1, 2.0]).as_matrix()
    return Mesh(scale * mesh.vertices @ rotation.T + np.array([5.0, -2.0, 1.5]), mesh.faces)
