"""Meshes and pure geometric operators (numpy / scipy / libigl / potpourri3d; never torch)."""
from geometry.io import MeshLoadError, load_mesh
from geometry.mesh import Mesh

__all__ = ["Mesh", "MeshLoadError", "load_mesh"]
