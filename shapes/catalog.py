"""The datasets the suite reads, by name, each with a one-line description."""
from __future__ import annotations

import difflib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from shapes.errors import DatasetError
from shapes.sample import Sample


@dataclass(frozen=True)
class DatasetSpec:
    name: str
    description: str
    needs_root: bool


DATASETS: dict[str, DatasetSpec] = {spec.name: spec for spec in (
    DatasetSpec("synthetic", "embedded default: ~400 generated shapes in 6 categories with landmark GT "
                             "(deterministic from a seed, no download)", False),
    DatasetSpec("schelling2012", "Chen et al. 2012 Schelling points on the SHREC 2007 watertight meshes "
                                 "(--data-root: your SchellingData copy)", True),
    DatasetSpec("shrec07-bim", "SHREC 2007 watertight meshes with BIM feature points "
                               "(--data-root: folder with Meshes/ and Corrs/)", True),
    DatasetSpec("folder", "any folder of OBJ/OFF/PLY/STL meshes; <stem>.pid files give GT if present", True),
)}


def load_samples(name: str, *, data_root: str | Path | None = None, n_shapes: int = 400, seed: int = 0,
                 cache=None, progress: Callable | None = None) -> list[Sample]:
    """All samples of a dataset.

    Args:
        name: a key of DATASETS.
        data_root: folder of the real data (required by datasets with needs_root).
        n_shapes, seed: synthetic dataset size and generator seed.
        cache: optional object with `get_or_compute(key: dict, compute)` (see bench.cache).
        progress: optional tqdm-like wrapper for long loops.
    """
    if name not in DATASETS:
        close = difflib.get_close_matches(name, DATASETS, n=2)
        raise DatasetError(f"unknown dataset {name!r}" + (f"; did you mean {', '.join(close)}?" if close else "")
                           + f" (known: {', '.join(DATASETS)})")
    if DATASETS[name].needs_root and data_root is None:
        raise DatasetError(f"dataset {name!r} needs --data-root DIR")
    if name == "synthetic":
        from shapes.synthetic_dataset import load_synthetic

        return load_synthetic(n_shapes=n_shapes, seed=seed, cache=cache, progress=progress)
    if name == "schelling2012":
        from shapes.chen2012 import load_chen2012

        return load_chen2012(data_root, progress=progress)
    if name == "shrec07-bim":
        from shapes.shrec07_bim import load_shrec07_bim

        return load_shrec07_bim(data_root, progress=progress)
    from shapes.mesh_folder import load_mesh_folder

    return load_mesh_folder(data_root, progress=progress)
