"""Perturbed copies of Samples for the robustness axis (the perturbations: `geometry.perturb`).

A `Perturbation` is a kind and a strength level, written `kind@level` (the `perturbation`
column of results.csv; clean rows are `none`). `perturb_sample` is deterministic in
(mesh, kind, level, seed) and carries the ground truth across:

- perturbations that keep vertices (noise, refine, remesh, rotate, holes) keep the GT indices
  (through the vertex map; a GT point whose vertex a hole removed is dropped and counted);
- decimate moves each GT point to the closest point of the new surface,
  then to the nearest corner of the face it lies on; points that land on the same vertex are
  merged and counted. The distance moved (normalised by sqrt(area) of the clean mesh) is
  recorded per sample, so the report can state it.

The perturbed mesh is then evaluated like any mesh: its own geodesics, its own area.
"""
from __future__ import annotations

import difflib
import hashlib
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from geometry import perturb as ops
from geometry.mesh import Mesh
from shapes.sample import Sample
from shapes.sample_record import SampleLike

# kind -> (default levels, what the level measures)
KINDS: dict[str, tuple[tuple[float, ...], str]] = {
    "noise": ((0.1, 0.3, 0.5), "sigma along vertex normals / mean edge length"),
    "noise3d": ((0.1, 0.3, 0.5), "isotropic sigma / mean edge length"),
    "decimate": ((0.5, 0.25, 0.1), "fraction of the vertices kept (QSlim)"),
    # up to 4x: the synthetic meshes (about 10k-20k faces) then span the real collection's 18k-56k
    "refine": ((2.0, 3.0, 4.0), "face-count factor (conforming edge bisection)"),
    "remesh": ((0.1, 0.3, 0.6), "anti-Delaunay edge flips / edge count"),
    "rotate": ((30.0, 90.0, 180.0), "degrees about a random axis"),
    "holes": ((1.0, 2.0, 4.0), "geodesic discs of radius 0.1 sqrt(area) removed"),
}
DEFAULT_KINDS = ("noise", "decimate", "refine", "remesh", "rotate", "holes")
SEPARATOR = "~"  # perturbed mesh ids: "<mesh_id>~<kind>@<level>"


class PerturbationError(ValueError):
    """A perturbation spec that names an unknown kind or an impossible level."""


@dataclass(frozen=True, order=True)
class Perturbation:
    kind: str
    level: float

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            near = difflib.get_close_matches(self.kind, KINDS, n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise PerturbationError(f"unknown perturbation {self.kind!r}{hint}; choose from {', '.join(KINDS)}")
        level = float(self.level)
        valid = {"decimate": 0 < level <= 1, "refine": level >= 1,
                 "holes": level >= 0 and level == int(level)}.get(self.kind, level >= 0)
        if not (np.isfinite(level) and valid):
            raise PerturbationError(f"perturbation {self.kind}@{self.level:g}: level out of range "
                                    f"({self.kind}: {KINDS[self.kind][1]})")
        object.__setattr__(self, "level", level)

    @property
    def label(self) -> str:
        return f"{self.kind}@{self.level:g}"

    @classmethod
    def from_label(cls, label: str) -> Perturbation:
        kind, _, level = label.partition("@")
        try:
            return cls(kind, float(level))
        except ValueError as exc:
            if isinstance(exc, PerturbationError):
                raise
            raise PerturbationError(f"perturbation {label!r}: expected kind@level, e.g. noise@0.3") from None


def parse_perturbations(text: str | None) -> list[Perturbation]:
    """'noise,decimate@0.5' -> every default level of noise and decimate@0.5 (None/'all': all kinds)."""
    if text is None or text.strip() in ("", "all"):
        tokens = list(DEFAULT_KINDS)
    else:
        tokens = [t.strip() for t in text.split(",") if t.strip()]
    out: list[Perturbation] = []
    for token in tokens:
        if "@" in token:
            out.append(Perturbation.from_label(token))
        else:
            Perturbation(token, KINDS.get(token, ((1.0,), ""))[0][0])  # validates the name
            out.extend(Perturbation(token, level) for level in KINDS[token][0])
    return list(dict.fromkeys(out))


def _rng(mesh: Mesh, perturbation: Perturbation, seed: int) -> np.random.Generator:
    kind_index = list(KINDS).index(perturbation.kind)
    return np.random.default_rng([int(seed), kind_index, int(round(perturbation.level * 1e6)),
                                  zlib.crc32(mesh.identity_hash.encode())])


def perturb_mesh(mesh: Mesh, perturbation: Perturbation, seed: int = 0) -> ops.Perturbed:
    """The perturbed mesh (and vertex map) of `mesh`, deterministic in (mesh, kind, level, seed)."""
    rng, level = _rng(mesh, perturbation, seed), perturbation.level
    kind = perturbation.kind
    if kind == "noise":
        return ops.normal_noise(mesh, level, rng)
    if kind == "noise3d":
        return ops.isotropic_noise(mesh, level, rng)
    if kind == "decimate":
        return ops.decimate(mesh, level)
    if kind == "refine":
        return ops.refine(mesh, level)
    if kind == "remesh":
        return ops.random_flips(mesh, level, rng)
    if kind == "rotate":
        return ops.rotate(mesh, level, rng)
    return ops.cut_holes(mesh, int(level), rng)


def transfer_points(points: np.ndarray, mesh: Mesh) -> np.ndarray:
    """(K,) vertex ids of `mesh` for (K, 3) positions: the closest surface point, then the
    nearest corner of its face."""
    import igl

    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    _, face, closest = igl.point_mesh_squared_distance(np.ascontiguousarray(points, np.float64),
                                                       mesh.vertices, mesh.faces)
    corners = mesh.faces[np.asarray(face, dtype=np.int64)]
    gaps = np.linalg.norm(mesh.vertices[corners] - np.asarray(closest)[:, None, :], axis=2)
    return corners[np.arange(len(points)), gaps.argmin(axis=1)].astype(np.int64)


@dataclass(frozen=True)
class PerturbedSample:
    """A perturbed test sample and how its GT came across.

    Attributes:
        sample: mesh id "<clean id>~<kind>@<level>", the perturbed mesh and transferred GT (a
            Sample as `perturb_sample` makes it, or its record once stored, `shapes.sample_record`).
        clean_id: the clean sample's mesh id (results rows use it, paired with clean rows).
        perturbation: the `Perturbation`.
        gt_dropped: GT points lost (inside a hole, or merged onto one vertex).
        transfer_max, transfer_mean: distance the GT points moved / sqrt(clean area)
            (0 when vertices are kept).
        vertex_map: (V_clean,) int64, the perturbed vertex that stands for each clean vertex
            (-1: removed), carried like the GT: kept vertices by the perturbation's own map,
            otherwise the nearest corner of the closest perturbed face (`transfer_points`);
            repeatability carries the clean detections with it.
    """

    sample: SampleLike
    clean_id: str
    perturbation: Perturbation
    gt_dropped: int
    transfer_max: float
    transfer_mean: float
    vertex_map: np.ndarray | None = None

    def carry(self, clean_points) -> np.ndarray:
        """(K,) clean vertex ids -> (K,) perturbed vertex ids, -1 where removed."""
        return self.vertex_map[np.asarray(clean_points, dtype=np.int64)]


def _code_fingerprint() -> str:
    root = Path(__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for path in (root / "geometry" / "perturb.py", root / "geometry" / "decimation.py", Path(__file__)):
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _compute(sample: Sample, perturbation: Perturbation, seed: int) -> dict:
    result = perturb_mesh(sample.mesh, perturbation, seed)
    gt = sample.gt_points
    if result.vertex_map is not None:
        vertex_map = np.asarray(result.vertex_map, dtype=np.int64)
        mapped = vertex_map[gt]
        moved = np.zeros(int((mapped >= 0).sum()))
        mapped = mapped[mapped >= 0]
    else:
        vertex_map = transfer_points(sample.mesh.vertices, result.mesh)
        mapped = vertex_map[gt]
        moved = np.linalg.norm(result.mesh.vertices[mapped] - sample.mesh.vertices[gt], axis=1)
        moved = moved / np.sqrt(sample.mesh.area)
    kept = np.unique(mapped)
    return {"vertices": result.mesh.vertices, "faces": result.mesh.faces, "gt_points": kept, "vertex_map": vertex_map,
            "gt_dropped": np.array(len(gt) - len(kept)),
            "transfer": np.array([moved.max() if len(moved) else 0.0, moved.mean() if len(moved) else 0.0])}


def perturb_sample(sample: Sample, perturbation: Perturbation, seed: int = 0, cache=None) -> PerturbedSample:
    """The perturbed copy of a sample (cached by mesh, GT, kind, level, seed and code when
    `cache` has `get_or_compute(key, compute)`)."""
    def compute() -> dict:
        return _compute(sample, perturbation, seed)

    if cache is None:
        arrays = compute()
    else:
        key = {"operator": "perturbation", "kind": perturbation.kind, "level": perturbation.level, "seed": int(seed),
               "mesh": sample.mesh.content_hash, "gt": sample.gt_points.tolist(), "code": _code_fingerprint()}
        arrays = cache.get_or_compute(key, compute)
    mesh_id = f"{sample.mesh_id}{SEPARATOR}{perturbation.label}"
    mesh = Mesh(arrays["vertices"], arrays["faces"], name=mesh_id)
    transfer = np.asarray(arrays["transfer"], dtype=np.float64)
    return PerturbedSample(sample=Sample(mesh_id=mesh_id, category=sample.category, mesh=mesh,
                                         gt_points=np.asarray(arrays["gt_points"], np.int64)),
                           clean_id=sample.mesh_id, perturbation=perturbation,
                           gt_dropped=int(arrays["gt_dropped"]), transfer_max=float(transfer[0]),
                           transfer_mean=float(transfer[1]),
                           vertex_map=np.asarray(arrays["vertex_map"], dtype=np.int64))
