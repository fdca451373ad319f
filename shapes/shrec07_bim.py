"""SHREC 2007 watertight meshes with the BIM correspondence feature points (docs/protocol.md section 5).

Layout: ``Meshes/<id>.off``; ``Corrs/<id>.vts`` with one feature point per line,
``vertex_id x y z`` (0-based ids); ``Corrs/c<k>.info`` and ``Corrs/<k>.sym.info`` (names and
symmetry orbits, not needed for detection). Meshes without a ``.vts`` file (the Vase
category has none) are skipped; an empty or malformed ``.vts`` is an error.
"""
from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from shapes.chen2012 import carry_points, category_of, load_mesh_checked, mesh_files, read_index_file
from shapes.errors import DatasetError
from shapes.sample import Sample


def load_shrec07_bim(root: str | Path, *, progress=None) -> list[Sample]:
    """Every mesh under `root` that has feature points."""
    return list(iter_shrec07_bim(root, progress=progress))


def iter_shrec07_bim(root: str | Path, *, progress=None) -> Iterator[Sample]:
    """`load_shrec07_bim`'s samples one at a time, each mesh read when its sample is asked for."""
    root = Path(root)
    if not (root / "Corrs").is_dir():
        raise DatasetError(f"{root}: no Corrs/ folder with <id>.vts feature points")
    items = [(n, p) for n, p in sorted(mesh_files(root).items()) if (root / "Corrs" / f"{n}.vts").exists()]
    if not items:
        raise DatasetError(f"{root}: no mesh has a Corrs/<id>.vts file")
    for number, path in (progress(items, desc="load shrec07-bim") if progress else items):
        loaded = load_mesh_checked(path)
        vts = root / "Corrs" / f"{number}.vts"
        points = carry_points(read_index_file(vts, len(loaded.vertex_map)), loaded.vertex_map, vts)
        yield Sample(mesh_id=str(number), category=category_of(number), mesh=loaded.mesh, gt_points=points)
