"""KeypointNet (You et al., CVPR 2020; github.com/qq456cvb/KeypointNet): human keypoints on ShapeNet models.

Layout (the published release; `root` may be the folder holding ``annotations/`` or its parent, as
the release unzips to ``KeypointNet/KeypointNet/annotations`` beside ``KeypointNet/ShapeNetCore.v2.ply``):

- ``annotations/<category>.json`` (``chair.json``, ``airplane.json``, ...): a JSON list of models,
  ``{"class_id": "03001627", "model_id": "<hash>", "keypoints": [{"xyz": [x, y, z],
  "semantic_id": 0, "mesh_info": {"face_index": 456, "face_uv": [u, v, w]}, ...}, ...]}``.
  The per-category files are read and ``annotations/all.json`` is then ignored; when ``all.json``
  is the only file, the category is named from ``class_id`` (`CATEGORY_NAMES`, the 16 WordNet ids
  of the release; an unknown id names itself).
- meshes: ``ShapeNetCore.v2.ply/<class_id>/<model_id>.ply`` (the PLY meshes KeypointNet ships),
  else ``ShapeNetCore.v2/<class_id>/<model_id>/models/model_normalized.obj`` (ShapeNet's own), looked
  for beside ``annotations/``, one folder up, and in `root`.
- ``splits/{train,val,test}.txt``, one ``<class_id>-<model_id>`` a line: read when present and
  offered (`published_splits`, and each sample's `CarryRecord.split`); runs use the suite's own
  stratified split.

Keypoint -> vertex. ``face_index`` indexes the mesh file's faces in file order (as Open3D reads
them; the same indices serve the PLY and the OBJ) and ``face_uv`` holds the barycentric weights of
that face's three corners in the face's own vertex order: the keypoint is
``P = u * V[f[0]] + v * V[f[1]] + w * V[f[2]]`` with ``f = faces[face_index]`` (the release's
``examples/visualize.py`` computes ``vertices[faces[face_index]].T @ face_uv``). The weights must be
finite, at least -1e-3 each and sum to 1 within 1e-3. The keypoint is carried to the nearest of the
face's three corners (ties: the first in the face's order), so that it stays on the annotated
surface sheet (the nearest vertex overall may sit across a thin part). Its carry distance
``|P - chosen vertex| / sqrt(mesh area)`` is recorded per keypoint, with its ``semantic_id`` and
the gap ``|P - xyz| / sqrt(area)`` to the published ``xyz`` (NaN without ``xyz``; whether ``xyz`` is
``P`` itself or a nearby point-cloud point was not checked on the release, but a gap far above the
others says the file's faces are not in the order the annotation used). Faces are read in file
order by this module (trimesh
regroups an OBJ's faces by material), the mesh itself through `geometry.io` with its repairs; a
corner is matched to the loaded mesh by position. Two keypoints on one vertex count once (a
warning, and `CarryRecord.duplicates`).

Exactly on the mesh (``keypointnet[exact=true]``, `load_keypointnet(exact=True)`): instead of
moving each keypoint to a corner, the keypoint is inserted into the loaded mesh as a vertex
(`geometry.insertion`: its face split in three, or its edge and the face across split when it
lies on one, or the corner itself when it is one), so that the GT carries no distance (0, or at
most 1e-9 sqrt(area) on an edge). The file's vertices keep their ids; new ones are appended;
the carry record says how many (``inserted``). A keypoint whose face the repairs removed (a
degenerate face) falls back to its nearest corner, with a warning.

The per-keypoint records are kept beside the samples, not in them: `carry_record(sample)` and
`carry_records(samples)` (also for `shapes.teethland`).
"""
from __future__ import annotations

import io
import json
import math
import warnings
import weakref
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from shapes.chen2012 import load_mesh_checked
from shapes.errors import DatasetError
from shapes.sample import Sample

CATEGORY_NAMES = {
    "02691156": "airplane", "02808440": "bathtub", "02818832": "bed", "02876657": "bottle",
    "02954340": "cap", "02958343": "car", "03001627": "chair", "03467517": "guitar",
    "03513137": "helmet", "03624134": "knife", "03642806": "laptop", "03790512": "motorcycle",
    "03797390": "mug", "04225987": "skateboard", "04379243": "table", "04530566": "vessel",
}
SPLITS = ("train", "val", "test")
UV_TOLERANCE = 1e-3  # barycentric weights: each >= -tol, sum within tol of 1
ALL_FILE = "all.json"


@dataclass(frozen=True, eq=False)
class CarryRecord:
    """How a sample's annotated points were carried to mesh vertices (one entry per annotated point,
    in the annotation's order, before duplicates are merged).

    Attributes:
        source: the annotation file.
        vertices: (K,) int64 mesh vertex of each point.
        distances: (K,) float64 carry distance, Euclidean, divided by sqrt(mesh area).
        labels: (K,) the point's label: KeypointNet ``semantic_id`` (int, None when absent) or the
            3DTeethLand class name.
        duplicates: points that landed on a vertex an earlier point took (kept once in gt_points).
        split: the published split that lists the sample ("train", "val", "test"), or None.
        extra: other per-point arrays, e.g. ``xyz_gap`` (KeypointNet, see the module docstring).
    """

    source: str
    vertices: np.ndarray
    distances: np.ndarray
    labels: tuple
    duplicates: int = 0
    split: str | None = None
    extra: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """JSON-ready form."""
        d = self.distances
        return {"source": self.source, "vertices": self.vertices.tolist(), "distances": d.tolist(),
                "labels": list(self.labels), "duplicates": self.duplicates, "split": self.split,
                "max_distance": float(d.max()) if len(d) else None,
                "median_distance": float(np.median(d)) if len(d) else None,
                **{k: [None if isinstance(x, float) and not math.isfinite(x) else x
                       for x in np.asarray(v, dtype=object).tolist()] for k, v in self.extra.items()}}


_RECORDS: weakref.WeakKeyDictionary[Sample, CarryRecord] = weakref.WeakKeyDictionary()


def attach_record(sample: Sample, record: CarryRecord) -> Sample:
    _RECORDS[sample] = record
    return sample


def carry_record(sample: Sample) -> CarryRecord | None:
    """The carry record of a sample loaded by this module or `shapes.teethland` (None otherwise,
    or for a copy made elsewhere, e.g. one pickled into a worker process)."""
    return _RECORDS.get(sample)


def carry_records(samples) -> dict[str, dict]:
    """{mesh_id: CarryRecord.as_dict()} for the samples that have a record."""
    return {s.mesh_id: r.as_dict() for s in samples if (r := carry_record(s)) is not None}


def unique_vertices(vertices: np.ndarray, source: Path | str) -> tuple[np.ndarray, int]:
    """Sorted distinct vertices and how many points repeated an earlier one (with a warning)."""
    unique = np.unique(vertices)
    duplicates = int(len(vertices) - len(unique))
    if duplicates:
        warnings.warn(f"{source}: {duplicates} points were carried to a vertex another point already "
                      f"took; each vertex is counted once", stacklevel=3)
    return unique.astype(np.int64), duplicates


def finite_triple(value, where: str, field_name: str) -> np.ndarray:
    """A list of three finite numbers, or DatasetError naming `where` and the field."""
    if (not isinstance(value, (list, tuple)) or len(value) != 3
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value)):
        raise DatasetError(f"{where}: '{field_name}' must be a list of 3 numbers, got {shorten(value)}")
    out = np.asarray(value, dtype=np.float64)
    if not np.isfinite(out).all():
        raise DatasetError(f"{where}: '{field_name}' has NaN or infinite values: {shorten(value)}")
    return out


def read_json(path: Path):
    try:
        return json.loads(path.read_bytes())
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno})") from None
    except UnicodeDecodeError as exc:
        raise DatasetError(f"{path}: not valid JSON (not UTF-8 text: {exc.reason})") from None
    except OSError as exc:
        raise DatasetError(f"{path}: cannot be read ({exc.strerror})") from None


def shorten(value, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


# ---- layout -------------------------------------------------------------------------------------

def find_base(root: Path) -> Path:
    """The folder holding ``annotations/``: `root` or ``root/KeypointNet``."""
    if not root.is_dir():
        raise DatasetError(f"{root}: not a folder")
    for candidate in (root, root / "KeypointNet"):
        if (candidate / "annotations").is_dir():
            return candidate
    raise DatasetError(f"{root}: no annotations/ folder here or in {root / 'KeypointNet'}")


def annotation_files(base: Path) -> list[Path]:
    """The per-category files, or all.json alone when it is the only one."""
    files = sorted(p for p in (base / "annotations").iterdir() if p.suffix.lower() == ".json" and p.is_file())
    per_category = [p for p in files if p.name.lower() != ALL_FILE]
    if per_category:
        return per_category
    if files:
        return files
    raise DatasetError(f"{base / 'annotations'}: no <category>.json annotation files")


def _mesh_dirs(base: Path, root: Path) -> list[Path]:
    out = []
    for d in (base, base.parent, root):
        if d not in out:
            out.append(d)
    return out


def mesh_candidates(dirs: list[Path], class_id: str, model_id: str) -> list[Path]:
    return [p for d in dirs for p in (d / "ShapeNetCore.v2.ply" / class_id / f"{model_id}.ply",
                                      d / "ShapeNetCore.v2" / class_id / model_id / "models" / "model_normalized.obj")]


def published_splits(root: str | Path) -> dict[str, list[str]] | None:
    """{"train"|"val"|"test": [mesh ids]} from ``splits/*.txt`` beside ``annotations/`` (or in `root`),
    None when there is no ``splits/`` folder. A model in two splits keeps the first (a warning)."""
    root = Path(root)
    base = find_base(root)
    folder = next((d / "splits" for d in _mesh_dirs(base, root) if (d / "splits").is_dir()), None)
    if folder is None:
        return None
    out, seen = {}, {}
    for name in SPLITS:
        path = folder / f"{name}.txt"
        if not path.exists():
            continue
        ids = []
        for number, line in enumerate(path.read_text(errors="replace").splitlines(), start=1):
            line = line.strip()
            if not line:
                continue
            class_id, sep, model_id = line.partition("-")
            if not sep or not class_id or not model_id or any(c.isspace() for c in line):
                raise DatasetError(f"{path}: line {number}: expected <class_id>-<model_id>, got {shorten(line)}")
            if line in seen:
                warnings.warn(f"{path}: line {number}: {line} is already in the {seen[line]} split; kept there",
                              stacklevel=2)
                continue
            seen[line] = name
            ids.append(line)
        out[name] = ids
    return out


# ---- file faces ---------------------------------------------------------------------------------

def _obj_triangles(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertex positions and triangles of an OBJ in file order (polygons fanned from their first corner)."""
    vertices, faces = [], []
    for number, raw in enumerate(path.read_bytes().decode("utf-8", errors="replace").splitlines(), start=1):
        parts = raw.split()
        if not parts:
            continue
        try:
            if parts[0] == "v":
                vertices.append([float(x) for x in parts[1:4]])
            elif parts[0] == "f":
                corners = []
                for token in parts[1:]:
                    index = int(token.split("/")[0])
                    corners.append(index - 1 if index > 0 else len(vertices) + index)
                faces.extend([corners[0], corners[i], corners[i + 1]] for i in range(1, len(corners) - 1))
        except (ValueError, IndexError):
            raise DatasetError(f"{path}: line {number}: cannot read {shorten(raw.strip())}") from None
    return np.asarray(vertices, dtype=np.float64).reshape(-1, 3), np.asarray(faces, dtype=np.int64).reshape(-1, 3)


def file_triangles(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) positions and (F, 3) faces in the file's own order, the order ``face_index`` refers to."""
    if path.suffix.lower() == ".obj":
        vertices, faces = _obj_triangles(path)
    else:
        import trimesh

        loaded = trimesh.load(file_obj=io.BytesIO(path.read_bytes()), file_type=path.suffix.lower()[1:],
                              process=False, maintain_order=True, force="mesh")
        vertices = np.asarray(loaded.vertices, dtype=np.float64)
        faces = np.asarray(loaded.faces, dtype=np.int64).reshape(-1, 3)
    bad = (faces < 0) | (faces >= len(vertices))
    if bad.any():
        raise DatasetError(f"{path}: face {int(np.argmax(bad.any(axis=1)))} has a vertex index out of range")
    return vertices, faces


# ---- reading ------------------------------------------------------------------------------------

@dataclass
class _Model:
    annotation: Path
    index: int
    class_id: str
    model_id: str
    category: str
    keypoints: list

    @property
    def mesh_id(self) -> str:
        return f"{self.class_id}-{self.model_id}"

    @property
    def where(self) -> str:
        return f"{self.annotation}: model {self.index} ({self.mesh_id})"


def read_annotation(path: Path) -> list[_Model]:
    data = read_json(path)
    if not isinstance(data, list):
        raise DatasetError(f"{path}: expected a JSON list of models, got a JSON {type(data).__name__}")
    by_name = path.name.lower() != ALL_FILE
    models = []
    for index, entry in enumerate(data):
        if not isinstance(entry, dict):
            raise DatasetError(f"{path}: model {index}: expected an object, got {shorten(entry)}")
        for key in ("class_id", "model_id", "keypoints"):
            if key not in entry:
                raise DatasetError(f"{path}: model {index}: missing '{key}'")
        class_id, model_id = entry["class_id"], entry["model_id"]
        for key, value in (("class_id", class_id), ("model_id", model_id)):
            if not isinstance(value, str) or not value or "/" in value or "\\" in value or value != value.strip():
                raise DatasetError(f"{path}: model {index}: '{key}' must be a non-empty id, got {shorten(value)}")
        if not isinstance(entry["keypoints"], list):
            raise DatasetError(f"{path}: model {index} ({class_id}-{model_id}): 'keypoints' must be a list")
        category = path.stem if by_name else CATEGORY_NAMES.get(class_id, class_id)
        models.append(_Model(path, index, class_id, model_id, category, entry["keypoints"]))
    return models


def _keypoint_fields(model: _Model, k: int, keypoint, n_faces: int, mesh_path: Path):
    where = f"{model.where}: keypoint {k}"
    if not isinstance(keypoint, dict):
        raise DatasetError(f"{where}: expected an object, got {shorten(keypoint)}")
    info = keypoint.get("mesh_info")
    if info is None:
        raise DatasetError(f"{where}: missing 'mesh_info'")
    if not isinstance(info, dict):
        raise DatasetError(f"{where}: 'mesh_info' must be an object, got {shorten(info)}")
    for key in ("face_index", "face_uv"):
        if key not in info:
            raise DatasetError(f"{where}: missing 'mesh_info.{key}'")
    face = info["face_index"]
    if isinstance(face, float) and face.is_integer():
        face = int(face)
    if not isinstance(face, int) or isinstance(face, bool):
        raise DatasetError(f"{where}: 'mesh_info.face_index' must be an integer, got {shorten(info['face_index'])}")
    if not 0 <= face < n_faces:
        raise DatasetError(f"{where}: 'mesh_info.face_index' {face} out of range for {mesh_path} ({n_faces} faces)")
    uv = finite_triple(info["face_uv"], where, "mesh_info.face_uv")
    if uv.min() < -UV_TOLERANCE or abs(uv.sum() - 1.0) > UV_TOLERANCE:
        raise DatasetError(f"{where}: 'mesh_info.face_uv' {uv.tolist()} are not barycentric weights "
                           f"(each >= 0, sum {uv.sum():.6g} should be 1)")
    semantic = keypoint.get("semantic_id")
    if semantic is not None and (not isinstance(semantic, int) or isinstance(semantic, bool)):
        raise DatasetError(f"{where}: 'semantic_id' must be an integer, got {shorten(semantic)}")
    xyz = keypoint.get("xyz")
    xyz = None if xyz is None else finite_triple(xyz, where, "xyz")
    return face, uv, semantic, xyz


def carry_model(model: _Model, mesh_path: Path, split: str | None, *, exact: bool = False) -> Sample:
    """Load the model's mesh and carry its keypoints to corners, or insert them as vertices
    (`exact`; module docstring)."""
    from scipy.spatial import cKDTree

    mesh = load_mesh_checked(mesh_path).mesh
    file_vertices, file_faces = file_triangles(mesh_path)
    scale = math.sqrt(mesh.area) or 1.0
    tree = cKDTree(mesh.vertices)
    face_of = {tuple(sorted(f)): i for i, f in enumerate(mesh.faces.tolist())} if exact else {}
    chosen, labels, gaps, points = [], [], [], []
    inside: list[tuple[int, int, np.ndarray]] = []  # (keypoint, loaded face, weights in its corner order)
    for k, keypoint in enumerate(model.keypoints):
        face, uv, semantic, xyz = _keypoint_fields(model, k, keypoint, len(file_faces), mesh_path)
        corners = file_vertices[file_faces[face]]
        point = uv @ corners
        ids = [int(i) for i in tree.query(corners)[1]]
        loaded = face_of.get(tuple(sorted(ids)))
        if exact and loaded is None:
            warnings.warn(f"{model.where}: keypoint {k}: its face {face} is not in the repaired mesh; carried to "
                          f"its nearest corner", stacklevel=2)
        if loaded is not None and len(set(ids)) == 3:
            inside.append((k, loaded, np.array([uv[ids.index(v)] for v in mesh.faces[loaded]])))
        chosen.append(ids[int(np.argmin(np.linalg.norm(corners - point, axis=1)))])
        points.append(point)
        labels.append(semantic)
        gaps.append(float(np.linalg.norm(point - xyz)) / scale if xyz is not None else float("nan"))
    extra: dict = {"xyz_gap": np.asarray(gaps)}
    if exact:
        from geometry.insertion import insert_surface_points

        before = mesh.n_vertices
        mesh, inserted = insert_surface_points(mesh, [f for _, f, _ in inside], [w for _, _, w in inside])
        for (k, _, _), vertex in zip(inside, inserted, strict=True):
            chosen[k] = int(vertex)
        extra["inserted"] = mesh.n_vertices - before
    vertices = np.asarray(chosen, dtype=np.int64)
    distances = np.linalg.norm(np.asarray(points).reshape(-1, 3) - mesh.vertices[vertices], axis=1) / scale
    gt, duplicates = unique_vertices(vertices, model.where)
    sample = Sample(mesh_id=model.mesh_id, category=model.category, mesh=mesh, gt_points=gt)
    record = CarryRecord(source=str(model.annotation), vertices=vertices, distances=distances,
                         labels=tuple(labels), duplicates=duplicates, split=split, extra=extra)
    return attach_record(sample, record)


def load_keypointnet(root: str | Path, *, categories=None, progress=None, exact: bool = False) -> list[Sample]:
    """Every annotated model under `root` (module docstring), optionally only some categories
    (names as in the annotation file names, e.g. ``{"chair", "table"}``); `exact` inserts every
    keypoint as a vertex instead of moving it to a corner."""
    return list(iter_keypointnet(root, categories=categories, progress=progress, exact=exact))


def iter_keypointnet(root: str | Path, *, categories=None, progress=None, exact: bool = False) -> Iterator[Sample]:
    """`load_keypointnet`'s samples one at a time: the annotations are read first, each mesh when
    its sample is asked for."""
    root = Path(root)
    base = find_base(root)
    models = [m for path in annotation_files(base) for m in read_annotation(path)]
    if categories:
        wanted = {c.strip().lower() for c in categories if c.strip()}
        known = sorted({m.category.lower() for m in models})
        unknown = sorted(wanted - set(known))
        if unknown:
            raise DatasetError(f"{base / 'annotations'}: no category {', '.join(unknown)} "
                               f"(known: {', '.join(known)})")
        models = [m for m in models if m.category.lower() in wanted]
    unique, first = [], {}
    for model in models:
        if model.mesh_id in first:
            warnings.warn(f"{model.where}: already annotated in {first[model.mesh_id]}; the first is kept",
                          stacklevel=2)
            continue
        first[model.mesh_id] = model.where
        unique.append(model)
    splits = published_splits(root) or {}
    split_of = {mesh_id: name for name, ids in splits.items() for mesh_id in ids}
    dirs = _mesh_dirs(base, root)
    items = []
    for model in unique:
        candidates = mesh_candidates(dirs, model.class_id, model.model_id)
        path = next((p for p in candidates if p.is_file()), None)
        if path is None:
            raise DatasetError(f"{model.where}: mesh file missing (no ShapeNetCore.v2.ply/{model.class_id}/"
                               f"{model.model_id}.ply or ShapeNetCore.v2/{model.class_id}/{model.model_id}/models/"
                               f"model_normalized.obj in {', '.join(map(str, dirs))})")
        items.append((model, path))
    for model, path in (progress(items, desc="load keypointnet") if progress else items):
        yield carry_model(model, path, split_of.get(model.mesh_id), exact=exact)
