"""Display meshes: the test meshes of a run bounded to a face budget for drawing (the saliency
figures and the page's mesh browser), rebuilt from the run's dataset once per report and made
once per (mesh, budget), cached in the run folder.

A display mesh of a mesh with V vertices and F faces, for a budget of B faces:
- F <= B: the mesh itself (its vertices and faces, ``origin`` the identity);
- F > B: the mesh simplified with QSlim (`geometry.decimation.simplify`) to about B / 2 vertices,
  then with smaller targets until it has at most B faces; each of its n vertices carries the
  index of its nearest original vertex (``origin``, (n,)), so a per-vertex field f (V,) shows
  as f[origin] (n,);
- points named by original vertex ids are drawn at the closest point of the display surface to
  their vertex (`DisplayMesh.surface_points`), so they lie on what is drawn (at the vertex itself
  when the mesh is shown whole).

The cache (`RunStore.display_dir`): one ``<mesh id>.f<B>.npz`` per mesh and budget, holding the
three arrays and its key (the mesh's content hash, B, `DISPLAY_VERSION`). A file whose key
differs (the mesh changed) is rebuilt and replaced; a file that cannot be read, or whose arrays
are not a display mesh of that mesh within B faces (shapes, index ranges, finite positions), is
named in a `bench.store.DamagedFileWarning`, rebuilt and replaced. Files are written atomically.
"""
from __future__ import annotations

import io
import json
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.store import DamagedFileWarning, RunStore, atomic_write_bytes

DISPLAY_VERSION = 1  # bump when the simplification or the file layout changes
_ROUNDS = 8  # simplification attempts before the target is forced down to the minimum


@dataclass(frozen=True)
class DisplayMesh:
    """A mesh as drawn: vertices (n, 3) float64, faces (m, 3) int64 with m <= the budget (or the
    whole mesh), and origin (n,) int64, the original vertex each display vertex shows."""

    vertices: np.ndarray
    faces: np.ndarray
    origin: np.ndarray
    whole: bool  # the mesh itself, not simplified

    @property
    def n_faces(self) -> int:
        return int(len(self.faces))

    def field(self, values: np.ndarray) -> np.ndarray:
        """A per-vertex field of the original mesh, (V,), on the display vertices, (n,)."""
        return np.asarray(values)[self.origin]

    def surface_points(self, mesh, vertex_ids) -> np.ndarray:
        """(k, 3) positions of original vertices `vertex_ids` (k,) on the display surface: the
        vertices themselves for a whole mesh, else the closest point of the display surface."""
        ids = np.asarray(vertex_ids, np.int64).reshape(-1)
        points = np.asarray(mesh.vertices, np.float64)[ids]
        if self.whole or len(ids) == 0:
            return points
        from geometry.decimation import barycentric_transfer
        from geometry.mesh import Mesh

        shown = Mesh(self.vertices, self.faces, name="display")
        return np.asarray(barycentric_transfer(points, shown) @ shown.vertices)


def display_mesh(mesh, max_faces: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices (n, 3), faces (m, 3), origin (n,)) of `mesh` within `max_faces` faces (module
    docstring); the mesh's own arrays when it has at most `max_faces` faces."""
    if mesh.n_faces <= max_faces:
        return mesh.vertices, mesh.faces, np.arange(mesh.n_vertices, dtype=np.int64)
    from geometry.decimation import nearest_vertex_map, simplify

    target = max(4, max_faces // 2)
    small = simplify(mesh, target)
    for _ in range(_ROUNDS):
        if small.n_faces <= max_faces or target == 4:
            break
        target = max(4, min(target - 1, int(target * 0.95 * max_faces / small.n_faces)))
        small = simplify(mesh, target)
    if small.n_faces > max_faces:
        raise ValueError(f"{mesh.name or 'mesh'}: could not be simplified to {max_faces} faces "
                         f"({small.n_faces} left)")
    return (np.asarray(small.vertices, np.float64), np.asarray(small.faces, np.int64),
            nearest_vertex_map(small.vertices, mesh))


def shown_mesh(mesh, max_faces: int | None) -> DisplayMesh:
    """The display mesh of `mesh` within `max_faces` faces (None: whole), made anew (no cache)."""
    if max_faces is None or mesh.n_faces <= max_faces:
        return DisplayMesh(np.asarray(mesh.vertices), np.asarray(mesh.faces),
                           np.arange(mesh.n_vertices, dtype=np.int64), whole=True)
    return DisplayMesh(*display_mesh(mesh, max_faces), whole=False)


def _key(mesh, max_faces: int) -> str:
    return json.dumps({"display_version": DISPLAY_VERSION, "mesh": mesh.content_hash, "max_faces": int(max_faces)},
                      sort_keys=True)


def _check(vertices, faces, origin, mesh, max_faces: int) -> None:
    """Raise ValueError unless the arrays are a display mesh of `mesh` within `max_faces`."""
    if vertices.ndim != 2 or vertices.shape[1] != 3 or not len(vertices) or not np.isfinite(vertices).all():
        raise ValueError("vertices are not a finite (n, 3) array")
    if faces.ndim != 2 or faces.shape[1] != 3 or not len(faces) or faces.min() < 0 or faces.max() >= len(vertices):
        raise ValueError("faces are not an (m, 3) array of vertex ids")
    if len(faces) > max_faces:
        raise ValueError(f"{len(faces)} faces, above the budget of {max_faces}")
    if origin.shape != (len(vertices),) or origin.min() < 0 or origin.max() >= mesh.n_vertices:
        raise ValueError("origin is not one original vertex id per display vertex")


def load_meshes(data, mesh_ids, *, cache_dir: str | Path | None = None) -> dict:
    """{mesh_id: Sample} of `mesh_ids` (those the dataset has), rebuilt from the run's dataset
    (`data`: `reports.tables.RunData`); no method is run."""
    from bench.cache import GeometryCache
    from shapes.catalog import load_samples, recorded_dataset

    cfg = data.config
    cache = GeometryCache(cache_dir) if cache_dir else GeometryCache()
    wanted = {str(m) for m in mesh_ids}
    samples = load_samples(recorded_dataset(cfg["dataset"]), data_root=cfg.get("data_root"),
                           n_shapes=cfg.get("n_shapes", 400), seed=cfg.get("data_seed", 0), cache=cache,
                           mesh_ids=wanted)
    return {s.mesh_id: s for s in samples if s.mesh_id in wanted}


class DisplayMeshes:
    """Display meshes of one run folder: from memory, from the folder's cache, or made and stored.

    Args:
        run_root: the run folder (its `RunStore.display_dir` holds the cache).
        cache: read and write the cache; False makes every display mesh anew, in memory only.
    """

    def __init__(self, run_root: str | Path, *, cache: bool = True) -> None:
        self.folder = RunStore(run_root).display_dir
        self.cache = cache
        self.made = 0  # display meshes simplified by this object
        self.reused = 0  # display meshes read from the cache
        self._memo: dict[tuple, DisplayMesh] = {}

    def path(self, mesh_id: str, max_faces: int) -> Path:
        return self.folder / f"{mesh_id}.f{int(max_faces)}.npz"

    def get(self, mesh_id: str, mesh, max_faces: int | None) -> DisplayMesh:
        """The display mesh of `mesh` (named `mesh_id` in the run) within `max_faces` faces; the
        whole mesh when `max_faces` is None or the mesh is within it (never cached)."""
        if max_faces is None or mesh.n_faces <= max_faces:
            return shown_mesh(mesh, max_faces)
        memo = (mesh_id, int(max_faces), mesh.content_hash)
        if memo in self._memo:
            return self._memo[memo]
        key = _key(mesh, max_faces)
        shown = self._read(self.path(mesh_id, max_faces), key, mesh, max_faces) if self.cache else None
        if shown is None:
            shown = shown_mesh(mesh, max_faces)
            self.made += 1
            if self.cache:
                buffer = io.BytesIO()
                np.savez_compressed(buffer, key=np.array(key), vertices=shown.vertices, faces=shown.faces,
                                    origin=shown.origin)
                atomic_write_bytes(self.path(mesh_id, max_faces), buffer.getvalue())
        else:
            self.reused += 1
        self._memo[memo] = shown
        return shown

    def _read(self, path: Path, key: str, mesh, max_faces: int) -> DisplayMesh | None:
        if not path.exists():
            return None
        try:
            with np.load(path, allow_pickle=False) as stored:
                if str(stored["key"]) != key:
                    return None  # made for another mesh or budget: rebuilt
                vertices = np.asarray(stored["vertices"], np.float64)
                faces = np.asarray(stored["faces"], np.int64)
                origin = np.asarray(stored["origin"], np.int64)
            _check(vertices, faces, origin, mesh, max_faces)
        except Exception as exc:  # noqa: BLE001 - any unreadable or inconsistent file is rebuilt
            warnings.warn(f"{path}: damaged display mesh ({type(exc).__name__}: {exc}); rebuilt",
                          DamagedFileWarning, stacklevel=3)
            return None
        return DisplayMesh(vertices, faces, origin, whole=False)


class RunMeshes:
    """The test meshes of a run, rebuilt from its dataset at most once per report, and their
    display meshes (`DisplayMeshes`), shared by the report's figures and page.

    Args:
        data: the run (`reports.tables.RunData`).
        cache_dir: geometry cache for rebuilding the meshes (None: the default cache).
        mesh_ids: the meshes the report will ask for (loaded together on the first request).
        display_cache: keep display meshes in the run folder's cache.
    """

    def __init__(self, data, *, cache_dir=None, mesh_ids=(), display_cache: bool = True) -> None:
        self.data = data
        self.cache_dir = cache_dir
        self.wanted = {str(m) for m in mesh_ids}
        self.displays = DisplayMeshes(data.root, cache=display_cache)
        self._samples: dict = {}
        self._asked: set[str] = set()
        self._error: Exception | None = None

    def samples(self, mesh_ids) -> dict:
        """{mesh_id: Sample} of those of `mesh_ids` that the dataset has; the dataset's error
        when it cannot be read (raised again on every later request)."""
        ids = [str(m) for m in mesh_ids]
        if self._error is not None:
            raise self._error
        missing = set(ids) - self._asked
        if missing:
            batch = missing | (self.wanted - self._asked)
            try:
                self._samples.update(load_meshes(self.data, sorted(batch), cache_dir=self.cache_dir))
            except Exception as exc:
                self._error = exc
                raise
            self._asked |= batch
        return {m: self._samples[m] for m in ids if m in self._samples}

    def display(self, mesh_id: str, mesh, max_faces: int | None) -> DisplayMesh:
        return self.displays.get(mesh_id, mesh, max_faces)
