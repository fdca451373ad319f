"""3DTeethLand (MICCAI 2024 challenge): dental landmarks on Teeth3DS intraoral scans.

Layout: scans ``<patient id>_<jaw>.obj`` (jaw = ``upper`` or ``lower``) and landmarks
``<patient id>_<jaw>__kpt.json`` (two underscores, the challenge's naming), anywhere under `root`:
next to each other as in ``<root>/<patient id>/`` or in separate trees as released (Teeth3DS
``<jaw>/<patient id>/<patient id>_<jaw>.obj`` beside ``3DTeethLand_landmarks_train/<jaw>/<patient
id>/<patient id>_<jaw>__kpt.json``). A landmark file takes the scan in its own folder first, else
the one scan of that name under `root` (two are refused as ambiguous). Scans without a landmark
file (most of Teeth3DS) are skipped; Teeth3DS's per-vertex ``<patient id>_<jaw>.json`` labels are
not read.

Landmark file: ``{"version": "1.1", "description": "landmarks", "key": "<id>_<jaw>", "objects":
[{"key": "<uuid>", "class": "Mesial", "coord": [x, y, z], "score": ...}, ...]}``; ``class`` one of
`CLASSES`; an unknown class is an error (silently dropping ground truth would change the task), a
``key`` that does not name the scan only a warning; ``score`` is not read.

Each landmark is a 3D position (mm, the scan's frame); it is carried to the nearest mesh vertex
(a k-d tree over the loaded mesh's vertices) and its carry distance ``|p - vertex| / sqrt(mesh area)``
is recorded with its class (`shapes.keypointnet.carry_record`). Two landmarks on one vertex count
once (a warning and ``duplicates``). Category = jaw; mesh id = ``<patient id>_<jaw>``.

Exactly on the mesh (``teethland[exact=true]``): each landmark's nearest point on the surface
(not only the vertices) is inserted into the scan as a vertex (`geometry.insertion`), so that the
carry distance is the landmark's own distance from the surface; the scan's vertices keep their
ids, new ones are appended (``inserted`` in the carry record).
"""
from __future__ import annotations

import math
import re
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from shapes.chen2012 import load_mesh_checked
from shapes.errors import DatasetError
from shapes.keypointnet import CarryRecord, attach_record, finite_triple, read_json, shorten, unique_vertices
from shapes.sample import Sample

CLASSES = ("Mesial", "Distal", "Cusp", "InnerPoint", "OuterPoint", "FacialPoint")
JAWS = ("upper", "lower")
SUFFIX = "__kpt.json"
_STEM = re.compile(r"^(?P<patient>.+)_(?P<jaw>upper|lower)$")


def read_landmarks(path: Path) -> tuple[np.ndarray, tuple[str, ...]]:
    """(K, 3) positions and their classes from one ``__kpt.json`` file."""
    data = read_json(path)
    if not isinstance(data, dict):
        raise DatasetError(f"{path}: expected a JSON object with 'objects', got a JSON {type(data).__name__}")
    if "objects" not in data:
        raise DatasetError(f"{path}: missing 'objects' (the list of landmarks)")
    objects = data["objects"]
    if not isinstance(objects, list):
        raise DatasetError(f"{path}: 'objects' must be a list, got {shorten(objects)}")
    stem = path.name[:-len(SUFFIX)]
    key = data.get("key")
    if isinstance(key, str) and key.removesuffix(".obj") != stem:
        warnings.warn(f"{path}: 'key' {key!r} does not name the scan {stem!r}", stacklevel=2)
    coords, classes = [], []
    for index, item in enumerate(objects):
        where = f"{path}: objects[{index}]"
        if not isinstance(item, dict):
            raise DatasetError(f"{where}: expected an object, got {shorten(item)}")
        for name in ("class", "coord"):
            if name not in item:
                raise DatasetError(f"{where}: missing '{name}'")
        if item["class"] not in CLASSES:
            raise DatasetError(f"{where}: unknown 'class' {shorten(item['class'])} (known: {', '.join(CLASSES)})")
        coords.append(finite_triple(item["coord"], where, "coord"))
        classes.append(item["class"])
    return np.asarray(coords, dtype=np.float64).reshape(-1, 3), tuple(classes)


def _scan_index(root: Path) -> dict[str, list[Path]]:
    index: dict[str, list[Path]] = {}
    for path in sorted(root.rglob("*")):
        if path.suffix.lower() == ".obj" and _STEM.match(path.stem) and path.is_file():
            index.setdefault(path.stem, []).append(path)
    return index


def _scan_for(kpt: Path, stem: str, index: dict[str, list[Path]], root: Path) -> Path:
    beside = [p for p in index.get(stem, []) if p.parent == kpt.parent]
    if beside:
        return beside[0]
    found = index.get(stem, [])
    if not found:
        raise DatasetError(f"{kpt}: mesh file missing (no {stem}.obj beside it or anywhere under {root})")
    if len(found) > 1:
        raise DatasetError(f"{kpt}: ambiguous mesh, {len(found)} files named {stem}.obj under {root} "
                           f"({found[0]}, {found[1]}); put the right one beside the landmark file")
    return found[0]


def carry_scan(kpt: Path, scan: Path, *, exact: bool = False) -> Sample:
    from scipy.spatial import cKDTree

    coords, classes = read_landmarks(kpt)
    mesh = load_mesh_checked(scan).mesh
    scale = math.sqrt(mesh.area) or 1.0
    extra = {}
    if exact and len(coords):
        mesh, vertices, inserted = _insert_nearest_surface_points(mesh, coords)
        distances = np.linalg.norm(coords - mesh.vertices[vertices], axis=1)
        extra["inserted"] = inserted
    elif len(coords):
        distances, vertices = cKDTree(mesh.vertices).query(coords)
    else:
        distances, vertices = np.zeros(0), np.zeros(0, np.int64)
    vertices = np.asarray(vertices, dtype=np.int64).reshape(-1)
    gt, duplicates = unique_vertices(vertices, kpt)
    stem = kpt.name[:-len(SUFFIX)]
    sample = Sample(mesh_id=stem, category=_STEM.match(stem)["jaw"], mesh=mesh, gt_points=gt)
    return attach_record(sample, CarryRecord(source=str(kpt), vertices=vertices,
                                             distances=np.asarray(distances, np.float64).reshape(-1) / scale,
                                             labels=classes, duplicates=duplicates, extra=extra))


def _insert_nearest_surface_points(mesh, coords: np.ndarray):
    """(mesh with each landmark's nearest surface point as a vertex, (K,) their vertex ids,
    how many vertices were added)."""
    import igl
    import trimesh

    from geometry.insertion import insert_surface_points

    _, faces, nearest = igl.point_mesh_squared_distance(np.asarray(coords, dtype=np.float64),
                                                        np.asarray(mesh.vertices, dtype=np.float64),
                                                        np.asarray(mesh.faces, dtype=np.int64))
    weights = trimesh.triangles.points_to_barycentric(mesh.vertices[mesh.faces[faces]], nearest)
    before = mesh.n_vertices
    out, vertices = insert_surface_points(mesh, faces, weights)
    return out, vertices, out.n_vertices - before


def load_teethland(root: str | Path, *, progress=None, exact: bool = False) -> list[Sample]:
    """Every scan under `root` that has a landmark file (module docstring); `exact` inserts each
    landmark's nearest surface point as a vertex."""
    return list(iter_teethland(root, progress=progress, exact=exact))


def iter_teethland(root: str | Path, *, progress=None, exact: bool = False) -> Iterator[Sample]:
    """`load_teethland`'s samples one at a time, each scan read when its sample is asked for."""
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(f"{root}: not a folder")
    kpts = sorted(p for p in root.rglob(f"*{SUFFIX}") if p.is_file())
    if not kpts:
        raise DatasetError(f"{root}: no <patient id>_<upper|lower>{SUFFIX} landmark files (searched all folders)")
    index = _scan_index(root)
    items, seen = [], {}
    for kpt in kpts:
        stem = kpt.name[:-len(SUFFIX)]
        if not _STEM.match(stem):
            raise DatasetError(f"{kpt}: file name must be <patient id>_<upper|lower>{SUFFIX}")
        if stem in seen:
            raise DatasetError(f"{kpt}: a second landmark file for {stem} (first: {seen[stem]})")
        seen[stem] = kpt
        items.append((kpt, _scan_for(kpt, stem, index, root)))
    for kpt, scan in (progress(items, desc="load teethland") if progress else items):
        yield carry_scan(kpt, scan, exact=exact)
