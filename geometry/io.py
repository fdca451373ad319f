"""Reading meshes from disk with validation and documented repairs.

Repairs (each reported in a warning with a count):
- duplicate vertices (same position up to 1e-9 of the bounding-box diagonal) are merged;
- polygons are triangulated (by trimesh's loaders);
- degenerate faces (repeated vertex or zero area) are dropped;
- duplicate faces (the same three vertices, in any order or orientation) are dropped, the
  first kept (a doubled face would double its area and its curvature);
- vertices no face uses are dropped.
- a mesh whose largest extent lies outside [2^-20, 2^20] is scaled by a power of two to an extent
  in [1, 2) (``SCALE_EXPONENT_RANGE``): exact, and every score of the protocol is scale-invariant,
  while float32 maps and curvature densities would under- or overflow at such scales.
Errors (`MeshLoadError`, naming the file): missing or unreadable file, a folder, a point cloud
(vertices but no faces), a truncated binary STL, an OFF or ASCII PLY file holding fewer elements than
its header declares, bytes that are not the format, NaN, infinite or
overflowing (> 1e150) coordinates, face indices out of range. File names need not be UTF-8.

`load_mesh_with_map` also returns the map from the file's vertex indices to the mesh's, so
that per-vertex ground truth stored against the file's indexing can be carried over.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from geometry.declared_counts import missing_elements
from geometry.measure import bbox_diagonal, face_cross
from geometry.mesh import Mesh

SUPPORTED_SUFFIXES = (".obj", ".off", ".ply", ".stl")
MERGE_TOLERANCE = 1e-9  # relative to the bounding-box diagonal
MAX_COORDINATE = 1e150  # beyond this, squared lengths (areas, distances) overflow float64
# [suite choice] a mesh whose largest extent lies outside [2^-20, 2^20] is scaled by a power of two
# to an extent in [1, 2): exact in floating point, and the protocol is scale-invariant (tolerances
# are fractions of sqrt(area)), but float32 maps and curvature densities under- or overflow there
SCALE_EXPONENT_RANGE = (-20, 20)


class MeshLoadError(ValueError):
    """A mesh file that cannot be used, with the file and the reason in the message."""


class MeshRepairWarning(UserWarning):
    """A documented repair was applied while loading a mesh."""


@dataclass(frozen=True)
class LoadedMesh:
    """A loaded mesh and the map from the file's vertex indices to it.

    Attributes:
        mesh: the cleaned mesh.
        vertex_map: (V_file,) int64, the mesh vertex of each file vertex, -1 if dropped.
        repairs: counts of each repair applied.
    """

    mesh: Mesh
    vertex_map: np.ndarray
    repairs: dict


def _load_trimesh(path: Path, **kwargs):
    """trimesh.load from an open file (a file name that is not valid UTF-8 is still read)."""
    import io

    import trimesh

    data = io.BytesIO(path.read_bytes())  # no file name reaches trimesh
    return trimesh.load(file_obj=data, file_type=path.suffix.lower()[1:], process=False, **kwargs)


def _why_empty(path: Path) -> str:
    """The reason a file gave no triangles: a point cloud, a truncated binary STL, or not the format."""
    try:
        raw = _load_trimesh(path)
        n_points = len(getattr(raw, "vertices", ()))
    except Exception:
        n_points = 0
    if n_points:
        return f"{n_points} vertices but no faces (a point cloud, not a mesh)"
    if path.suffix.lower() == ".stl":
        data = path.read_bytes()
        if len(data) >= 84 and not data[:5].lower().startswith(b"solid"):
            count = int.from_bytes(data[80:84], "little")
            if len(data) != 84 + 50 * count:
                return (f"truncated or damaged binary STL: its header announces {count} triangles "
                        f"({84 + 50 * count} bytes) but the file has {len(data)} bytes")
    return f"no vertices or faces could be read: not a valid {path.suffix.lower()[1:].upper()} file"


def _read_raw(path: Path) -> tuple[np.ndarray, np.ndarray]:
    if not path.exists():
        raise MeshLoadError(f"{path}: file does not exist")
    if path.is_dir():
        raise MeshLoadError(f"{path}: is a folder, not a mesh file")
    if path.stat().st_size == 0:
        raise MeshLoadError(f"{path}: file is empty")
    if path.suffix.lower() not in SUPPORTED_SUFFIXES:
        raise MeshLoadError(f"{path}: unsupported format {path.suffix!r}; use one of {SUPPORTED_SUFFIXES}")
    cut_short = missing_elements(path)
    if cut_short:
        raise MeshLoadError(f"{path}: {cut_short}")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # overflow in trimesh on absurd coordinates
            loaded = _load_trimesh(path, force="mesh", maintain_order=True)
        vertices = np.asarray(loaded.vertices, dtype=np.float64)
        faces = np.asarray(loaded.faces, dtype=np.int64)
    except MeshLoadError:
        raise
    except PermissionError:
        raise MeshLoadError(f"{path}: permission denied") from None
    except Exception as exc:  # trimesh raises many kinds of errors for malformed files
        raise MeshLoadError(f"{path}: cannot be parsed as a mesh ({type(exc).__name__}: {exc})") from None
    if len(vertices) == 0 or faces.size == 0:
        raise MeshLoadError(f"{path}: {_why_empty(path)}")
    return vertices, faces.reshape(-1, 3)


def rescale_exponent(vertices: np.ndarray) -> int:
    """k such that vertices (V, 3) * 2^k has its largest extent in [1, 2), or 0 when the extent is
    already within 2^SCALE_EXPONENT_RANGE (or zero)."""
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    extent = float(np.max(high / 2.0 - low / 2.0)) * 2.0 if np.isfinite(high / 2 - low / 2).all() else np.inf
    if not 0.0 < extent < np.inf:
        return 0
    _, e = np.frexp(extent)  # extent = m * 2^e with m in [0.5, 1)
    if SCALE_EXPONENT_RANGE[0] < e - 1 < SCALE_EXPONENT_RANGE[1]:
        return 0
    return int(1 - e)


def clean_arrays(vertices: np.ndarray, faces: np.ndarray, *, source: str = "mesh"
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """Validate and repair raw arrays.

    Args:
        vertices: (V, 3) float.
        faces: (F, 3) int.
        source: name used in messages.
    Returns:
        vertices (V', 3) float64, faces (F', 3) int64, vertex_map (V,) int64, repair counts.
    Raises:
        MeshLoadError: on empty input, non-finite coordinates or out-of-range indices.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) == 0:
        raise MeshLoadError(f"{source}: no vertices")
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise MeshLoadError(f"{source}: no triangle faces")
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        raise MeshLoadError(f"{source}: {int(bad.sum())} vertices have NaN or infinite coordinates "
                            f"(first: vertex {int(np.argmax(bad))})")
    exponent = rescale_exponent(vertices)
    if exponent:
        vertices = np.ldexp(vertices, exponent)
    largest = float(np.abs(vertices).max())
    if largest > MAX_COORDINATE:
        raise MeshLoadError(f"{source}: coordinates too large (largest |x| = {largest:.3g} > {MAX_COORDINATE:g}): "
                            f"squared lengths overflow float64; rescale the mesh")
    if not np.issubdtype(faces.dtype, np.integer) and not np.all(np.equal(np.mod(faces, 1), 0)):
        raise MeshLoadError(f"{source}: face indices are not integers")
    faces = faces.astype(np.int64)
    out_of_range = (faces < 0) | (faces >= len(vertices))
    if out_of_range.any():
        row = int(np.argmax(out_of_range.any(axis=1)))
        raise MeshLoadError(f"{source}: face {row} has vertex index {faces[row].tolist()} out of range "
                            f"[0, {len(vertices) - 1}]")
    repairs = {"merged_vertices": 0, "degenerate_faces": 0, "duplicate_faces": 0, "unreferenced_vertices": 0,
               "scaled_by_power_of_two": exponent}

    diag = bbox_diagonal(vertices) or 1.0
    keys = np.round((vertices - vertices.min(axis=0)) / (diag * MERGE_TOLERANCE)).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    repairs["merged_vertices"] = int(len(vertices) - len(first))
    # Keep the earliest file vertex of each group as the representative, in file order.
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    merge_map = rank[inverse]
    merged_vertices = vertices[np.sort(first)]
    faces = merge_map[faces]

    doubled_area = np.linalg.norm(face_cross(merged_vertices, faces), axis=1)
    degenerate = ((faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
                  | (doubled_area <= 1e-14 * diag * diag))
    repairs["degenerate_faces"] = int(degenerate.sum())
    faces = faces[~degenerate]
    if len(faces) == 0:
        raise MeshLoadError(f"{source}: every face is degenerate")
    _, first_of_set = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
    repairs["duplicate_faces"] = int(len(faces) - len(first_of_set))
    faces = faces[np.sort(first_of_set)]

    used = np.zeros(len(merged_vertices), dtype=bool)
    used[faces.reshape(-1)] = True
    repairs["unreferenced_vertices"] = int((~used).sum())
    compact = np.full(len(merged_vertices), -1, dtype=np.int64)
    compact[used] = np.arange(int(used.sum()))
    vertex_map = compact[merge_map]
    return merged_vertices[used], compact[faces], vertex_map, repairs


def load_mesh_with_map(path: str | Path) -> LoadedMesh:
    """Load and clean a mesh file, keeping the file-to-mesh vertex map (see module docstring)."""
    path = Path(path)
    vertices, faces = _read_raw(path)
    vertices, faces, vertex_map, repairs = clean_arrays(vertices, faces, source=str(path))
    applied = {k: v for k, v in repairs.items() if v}
    if applied:
        text = ", ".join(f"coordinates scaled by 2^{v} (extent outside 2^{SCALE_EXPONENT_RANGE[0]}.."
                         f"2^{SCALE_EXPONENT_RANGE[1]}; the protocol is scale-invariant)"
                         if k == "scaled_by_power_of_two" else f"{v} {k.replace('_', ' ')}"
                         for k, v in applied.items())
        warnings.warn(f"{path}: repaired on load: {text}", MeshRepairWarning, stacklevel=2)
    return LoadedMesh(mesh=Mesh(vertices, faces, name=path.stem), vertex_map=vertex_map, repairs=repairs)


def file_vertex_ids(loaded: LoadedMesh) -> np.ndarray:
    """(V,) int64: for each vertex of the cleaned mesh, the file's vertex id it came from (the
    lowest one when duplicates were merged onto it), so that ids shown to a user are the file's."""
    vertex_map = np.asarray(loaded.vertex_map, dtype=np.int64)
    kept = np.flatnonzero(vertex_map >= 0)[::-1]  # descending: the lowest file id is written last
    ids = np.full(loaded.mesh.n_vertices, -1, dtype=np.int64)
    ids[vertex_map[kept]] = kept
    return ids


def load_mesh(path: str | Path) -> Mesh:
    """Load an OBJ/OFF/PLY/STL file as a clean `Mesh` (see module docstring for repairs and errors)."""
    return load_mesh_with_map(path).mesh
