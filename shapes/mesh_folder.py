"""Any folder of OBJ/OFF/PLY/STL meshes, without ground truth (for `predict` and robustness runs).

A ``<stem>.pid`` file next to a mesh, if present, gives its ground-truth vertex ids. The mesh id
is the file stem; when two meshes share a stem (``g1.obj`` and ``g1.off``) both are named by
their file name instead and their GT must be ``<file name>.pid`` (``g1.obj.pid``): a shared
``g1.pid`` is refused as ambiguous.
"""
from __future__ import annotations

from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from geometry.io import SUPPORTED_SUFFIXES
from shapes.chen2012 import carry_points, load_mesh_checked, read_index_file
from shapes.errors import DatasetError
from shapes.sample import Sample


def load_mesh_folder(root: str | Path, *, progress=None, mesh_ids=None) -> list[Sample]:
    """Every mesh of the folder as a Sample; only those whose id is in `mesh_ids` when it is
    given (the other files are not read; ids are resolved over the whole folder)."""
    return list(iter_mesh_folder(root, progress=progress, mesh_ids=mesh_ids))


def iter_mesh_folder(root: str | Path, *, progress=None, mesh_ids=None) -> Iterator[Sample]:
    """`load_mesh_folder`'s samples one at a time, each file read when its sample is asked for."""
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(f"{root}: not a folder")
    paths = sorted(p for p in root.iterdir() if p.suffix.lower() in SUPPORTED_SUFFIXES)
    if not paths:
        raise DatasetError(f"{root}: no {'/'.join(SUPPORTED_SUFFIXES)} files")
    stems = Counter(p.stem for p in paths)
    for stem, count in stems.items():
        shared = root / f"{stem}.pid"
        if count > 1 and shared.exists():
            names = ", ".join(p.name for p in paths if p.stem == stem)
            raise DatasetError(f"{shared}: ambiguous, {names} share the stem {stem!r}; name it after one "
                               f"mesh file ({stem}{paths[0].suffix}.pid)")
    if mesh_ids is not None:
        wanted = {str(m) for m in mesh_ids}
        paths = [p for p in paths if (p.stem if stems[p.stem] == 1 else p.name) in wanted]
    for path in (progress(paths, desc="load folder") if progress else paths):
        loaded = load_mesh_checked(path)
        unique = stems[path.stem] == 1
        pid = path.with_suffix(".pid") if unique else path.with_name(path.name + ".pid")
        points = (carry_points(read_index_file(pid, len(loaded.vertex_map)), loaded.vertex_map, pid)
                  if pid.exists() else np.zeros(0, np.int64))
        yield Sample(mesh_id=path.stem if unique else path.name, category=path.parent.name or "mesh",
                     mesh=loaded.mesh, gt_points=points)
