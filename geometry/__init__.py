"""Meshes and pure geometric operators (numpy / scipy / libigl / potpourri3d; never torch)."""
from geometry.mesh import Mesh
from geometry.io import MeshLoadError, load_mesh

__all__ = ["Mesh", "MeshLoadError", "load_mesh"]
