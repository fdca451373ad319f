"""Any folder of OBJ/OFF/PLY/STL meshes, without ground truth (for `predict` and robustness runs).

A ``<stem>.pid`` file next to a mesh, if present, gives its ground-truth vertex ids.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from geometry.io import SUPPORTED_SUFFIXES
from shapes.chen2012 import carry_points, load_mesh_checked, read_index_file
from shapes.errors import DatasetError
from shapes.sample import Sample


def load_mesh_folder(root: str | Path, *, progress=None) -> list[Sample]:
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(f"{root}: not a folder")
    paths = sorted(p for p in root.iterdir() if p.suffix.lower() in SUPPORTED_SUFFIXES)
    if not paths:
        raise DatasetError(f"{root}: no {'/'.join(SUPPORTED_SUFFIXES)} files")
    samples = []
    for path in (progress(paths, desc="load folder") if progress else paths):
        loaded = load_mesh_checked(path)
        pid = path.with_suffix(".pid")
        points = (carry_points(read_index_file(pid, len(loaded.vertex_map)), loaded.vertex_map, pid)
                  if pid.exists() else np.zeros(0, np.int64))
        samples.append(Sample(mesh_id=path.stem, category=path.parent.name or "mesh", mesh=loaded.mesh,
                              gt_points=points))
    return samples
