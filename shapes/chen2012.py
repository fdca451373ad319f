"""Chen et al. 2012 Schelling points data (docs/protocol.md section 5).

Layout (as read by public code): ``SchellingData/{Meshes or Meshes_ply}/<id>.{off,ply}``,
``Distributions/<id>.val`` (one float per file vertex), ``Points/<id>.pid`` (0-based vertex
indices, one per line). `root` may be the ``SchellingData`` folder or its parent.
Ids 1..400 in category order, 20 per category.
"""
from __future__ import annotations

import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from geometry.io import MeshLoadError, load_mesh_with_map
from shapes.errors import DatasetError
from shapes.sample import Sample

CATEGORIES = ("Human", "Cup", "Glasses", "Plane", "Ant", "Chair", "Octopus", "Table", "Teddy", "Hand",
              "Plier", "Fish", "Bird", "Spring", "Armadillo", "Bust", "Mech", "Bearing", "Vase", "Fourleg")
MESHES_PER_CATEGORY = 20
MESH_FOLDERS = ("Meshes", "Meshes_ply")
MESH_SUFFIXES = (".off", ".ply")


def category_of(mesh_number: int) -> str:
    """Category of a 1-based SHREC 2007 id (20 consecutive ids per category)."""
    index = (mesh_number - 1) // MESHES_PER_CATEGORY
    if not 0 <= index < len(CATEGORIES):
        raise DatasetError(f"mesh id {mesh_number} is outside 1..{len(CATEGORIES) * MESHES_PER_CATEGORY}")
    return CATEGORIES[index]


def find_root(root: Path, marker: str) -> Path:
    """`root` itself or its `SchellingData` child, whichever holds `marker`."""
    for candidate in (root, root / "SchellingData"):
        if (candidate / marker).is_dir():
            return candidate
    raise DatasetError(f"{root}: no {marker}/ folder here or in {root / 'SchellingData'}")


def mesh_files(root: Path) -> dict[int, Path]:
    """{id: mesh file} over the accepted mesh folders and extensions."""
    found: dict[int, Path] = {}
    for folder in MESH_FOLDERS:
        directory = root / folder
        if not directory.is_dir():
            continue
        for path in sorted(directory.iterdir()):
            if path.suffix.lower() in MESH_SUFFIXES and path.stem.isdigit():
                found.setdefault(int(path.stem), path)
    if not found:
        raise DatasetError(f"{root}: no <id>.off or <id>.ply meshes in {' or '.join(MESH_FOLDERS)}/")
    return found


def read_index_file(path: Path, n_file_vertices: int, *, column: int = 0) -> np.ndarray:
    """0-based vertex ids, one per line (first whitespace-separated field by default)."""
    if not path.exists():
        raise DatasetError(f"{path}: missing ground-truth file")
    lines = [line.split() for line in path.read_text().splitlines() if line.strip()]
    if not lines:
        raise DatasetError(f"{path}: empty ground-truth file")
    ids = []
    for number, fields in enumerate(lines, start=1):
        try:
            value = float(fields[column])
        except (ValueError, IndexError):
            raise DatasetError(f"{path}: line {number}: expected a vertex index, got {' '.join(fields)!r}") from None
        if not np.isfinite(value) or value != int(value):
            raise DatasetError(f"{path}: line {number}: {fields[column]!r} is not a vertex index (an integer)")
        ids.append(int(value))
    ids = np.array(ids, dtype=np.int64)
    bad = (ids < 0) | (ids >= n_file_vertices)
    if bad.any():
        raise DatasetError(f"{path}: vertex index {int(ids[bad][0])} out of range for a mesh of "
                           f"{n_file_vertices} vertices")
    return ids


def read_values(path: Path, n_file_vertices: int) -> np.ndarray:
    """One float per file vertex; the count must match the mesh."""
    if not path.exists():
        raise DatasetError(f"{path}: missing heat-map file")
    try:
        values = np.loadtxt(path, dtype=np.float64, ndmin=1)
    except ValueError as exc:
        raise DatasetError(f"{path}: not one number per line ({exc})") from None
    if values.size == 0:
        raise DatasetError(f"{path}: empty heat-map file")
    values = values.reshape(-1)
    if len(values) != n_file_vertices:
        raise DatasetError(f"{path}: {len(values)} values but the mesh has {n_file_vertices} vertices")
    if not np.all(np.isfinite(values)):
        raise DatasetError(f"{path}: contains NaN or infinite values")
    return values


def carry_points(ids: np.ndarray, vertex_map: np.ndarray, source: Path) -> np.ndarray:
    """File vertex ids -> mesh vertex ids after load repairs; dropped vertices are removed with a warning."""
    mapped = vertex_map[ids]
    if (mapped < 0).any():
        warnings.warn(f"{source}: {int((mapped < 0).sum())} ground-truth points lie on vertices no face "
                      f"uses; they are dropped", stacklevel=2)
    kept = mapped[mapped >= 0]
    unique = np.unique(kept)
    if len(unique) < len(kept):
        warnings.warn(f"{source}: {len(kept) - len(unique)} ground-truth points repeat another one (the same "
                      f"vertex in the file, or vertices merged as duplicates on load); each vertex is counted "
                      f"once", stacklevel=2)
    return unique


def carry_values(values: np.ndarray, vertex_map: np.ndarray, n_vertices: int) -> np.ndarray:
    """Per-file-vertex values -> per-mesh-vertex (max over merged duplicates)."""
    out = np.full(n_vertices, -np.inf)
    keep = vertex_map >= 0
    np.maximum.at(out, vertex_map[keep], values[keep])
    return np.where(np.isfinite(out), out, 0.0)


def load_mesh_checked(path: Path):
    try:
        return load_mesh_with_map(path)
    except MeshLoadError as exc:
        raise DatasetError(str(exc)) from None


def load_chen2012(root: str | Path, *, use_distributions: bool = True, progress=None,
                  mesh_ids=None) -> list[Sample]:
    """All meshes of the Chen 2012 data under `root`, with points and (optionally) heat maps;
    only those whose id is in `mesh_ids` when it is given (the other files are not read)."""
    return list(iter_chen2012(root, use_distributions=use_distributions, progress=progress, mesh_ids=mesh_ids))


def iter_chen2012(root: str | Path, *, use_distributions: bool = True, progress=None,
                  mesh_ids=None) -> Iterator[Sample]:
    """`load_chen2012`'s samples one at a time, each mesh read when its sample is asked for."""
    base = find_root(Path(root), "Points")
    files = mesh_files(base)
    items = sorted(files.items())
    if mesh_ids is not None:
        wanted = {str(m) for m in mesh_ids}
        items = [(number, path) for number, path in items if str(number) in wanted]
    for number, path in (progress(items, desc="load schelling2012") if progress else items):
        loaded = load_mesh_checked(path)
        n_file = len(loaded.vertex_map)
        points = carry_points(read_index_file(base / "Points" / f"{number}.pid", n_file), loaded.vertex_map,
                              base / "Points" / f"{number}.pid")
        heat = None
        if use_distributions:
            raw = read_values(base / "Distributions" / f"{number}.val", n_file)
            heat = carry_values(raw, loaded.vertex_map, loaded.mesh.n_vertices)
            span = heat.max() - heat.min()
            heat = (heat - heat.min()) / span if span > 0 else np.zeros_like(heat)
        yield Sample(mesh_id=str(number), category=category_of(number), mesh=loaded.mesh, gt_points=points,
                     gt_heatmap=heat)
