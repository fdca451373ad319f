"""A predicted saliency map written for other tools: a NumPy file in the vertex order of the mesh
file the user gave, and a PLY of the mesh with the map as vertex colour (for MeshLab, polyscope,
Blender) and as a float vertex property ``quality`` (MeshLab's name for per-vertex scalars)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from geometry.mesh import Mesh
from metrics.extraction import normalise_saliency

COLOUR_MAP = "viridis"  # perceptually uniform; low = dark blue, high = yellow


def save_saliency_npy(path: str | Path, saliency: np.ndarray) -> Path:
    """saliency (V_in,) float64 (NaN at vertices dropped on load) -> a .npy file; returns the path."""
    path = Path(path)
    if path.suffix != ".npy":
        raise ValueError(f"--save-saliency {path}: give a .npy file name")
    path.parent.mkdir(parents=True, exist_ok=True)
    np.save(path, np.asarray(saliency, dtype=np.float64))
    return path


def save_saliency_ply(path: str | Path, mesh: Mesh, saliency: np.ndarray, points: np.ndarray) -> Path:
    """The mesh (V, 3)/(F, 3) with saliency (V,) as colour and `quality`, the points (P,) in red."""
    import matplotlib
    import trimesh

    path = Path(path)
    if path.suffix.lower() != ".ply":
        raise ValueError(f"--save-ply {path}: give a .ply file name")
    values = normalise_saliency(saliency)
    colours = (matplotlib.colormaps[COLOUR_MAP](values) * 255).round().astype(np.uint8)
    colours[np.asarray(points, dtype=np.int64)] = (230, 30, 30, 255)
    out = trimesh.Trimesh(mesh.vertices, mesh.faces, vertex_colors=colours, process=False)
    out.vertex_attributes["quality"] = np.asarray(saliency, dtype=np.float32)
    path.parent.mkdir(parents=True, exist_ok=True)
    exported = out.export(file_type="ply", encoding="binary", vertex_normal=False)
    assert isinstance(exported, bytes)  # a binary PLY
    path.write_bytes(exported)
    return path
