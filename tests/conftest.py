"""Shared fixtures: small analytic meshes and the optional real meshes of ../shared/meshes."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import trimesh

from geometry.mesh import Mesh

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


@pytest.fixture(scope="session")
def sphere_mesh() -> Mesh:
    return icosphere(3)


@pytest.fixture(scope="session")
def shared_meshes() -> Path:
    if not SHARED_MESHES.is_dir() or not any(SHARED_MESHES.glob("*.obj")):
        pytest.skip(f"real test meshes not found at {SHARED_MESHES}")
    return SHARED_MESHES
