"""Statistics that say how much a dataset looks like the real Schelling collections.

``describe(samples)`` measures, for any dataset (synthetic or real):
- **GT**: landmarks per mesh (median, range, quartiles);
- **interior GT**: the share of GT points that are *not* extremities, by a geometric rule that
  needs no labels. Extremities are the local maxima of the average geodesic distance (AGD;
  Katz, Leifman and Tal 2005 take feature points as such maxima): a GT vertex is an
  extremity when its AGD is at least ``EXTREMITY_SLACK`` x the largest AGD within geodesic
  radius ``EXTREMITY_RADIUS`` x sqrt(area) of it. The AGD is the mean geodesic distance to
  ``AGD_SOURCES`` farthest-point-sampled vertices;
- **resolution**: faces per mesh (median, range);
- **triangles**: per mesh, the share of faces whose smallest angle is below ``SLIVER_DEGREES``
  (median over meshes, and the share of meshes where it exceeds ``POOR_MESH_SHARE``);
- **topology**: meshes that are not one genus-0 component; meshes with boundary edges (in one
  face) and with non-manifold edges (in more than two): the meshes an edge network such as
  MeshCNN has to repair (``methods.learning.meshcnn_mesh`` zero-pads a boundary edge's missing
  neighbours and drops the faces beyond two of a non-manifold edge);
- **pose consistency**: per category, the mean |cos| between the major principal axes (area
  weighted) of every pair of its meshes, averaged over categories; uniformly random poses give
  0.5, one shared axis 1.

``REAL_COLLECTION`` and ``REAL_PER_CLASS`` hold the real collection's figures for comparison:
this module's own `describe`, run on the 380 SHREC 2007 watertight meshes that carry BIM
feature points (``bench datasets describe shrec07-bim --data-root DIR``, at commit dd48f7f; the
collection itself is kept outside the project). Their GT counts per class are also those the
collection's README publishes.
"""
from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from geometry.extremity import average_geodesic_distance, surface_centroid
from geometry.geodesic import GeodesicSolver
from geometry.measure import unique_edges
from geometry.mesh import Mesh
from geometry.topology import connected_components, euler_characteristic
from shapes.sample import Sample

EXTREMITY_RADIUS = 0.1  # x sqrt(area): the neighbourhood in which an extremity is the AGD maximum
EXTREMITY_SLACK = 0.99  # a GT vertex within 1 % of that maximum counts (GT sits on a vertex near it)
AGD_SOURCES = 32
SLIVER_DEGREES = 10.0
POOR_MESH_SHARE = 0.01  # a mesh is "poorly triangulated" when more than 1 % of its faces are slivers

# `describe` of the real collection (module docstring): the whole-collection rows it printed.
# Its faces range and median sliver share were not kept; they show as absent.
REAL_COLLECTION = {
    "meshes": 380, "categories": 19, "gt_median": 16.0, "gt_range": "2-36", "gt_quartiles": "11-21",
    "interior_gt_share": 0.784, "faces_median": 17434.0, "faces_above_12k": 0.72, "poor_mesh_share": 0.055,
    "not_genus0": "48 of 380", "pose_consistency": 0.626,
}


@dataclass(frozen=True)
class RealClass:
    """One class of the real collection as `describe` measured it: its meshes, GT points per mesh
    (every mesh of a class has the same count), interior GT share and median faces."""

    meshes: int
    gt_per_mesh: int
    interior_share: float
    median_faces: int


REAL_PER_CLASS: dict[str, RealClass] = {
    "Human": RealClass(20, 36, 0.90, 20144), "Cup": RealClass(20, 11, 0.87, 30155),
    "Glasses": RealClass(20, 10, 0.83, 6522), "Plane": RealClass(20, 11, 0.79, 12367),
    "Ant": RealClass(20, 21, 0.64, 15120), "Chair": RealClass(20, 17, 0.61, 20422),
    "Octopus": RealClass(20, 18, 0.65, 17137), "Table": RealClass(20, 18, 0.65, 27165),
    "Teddy": RealClass(20, 24, 0.89, 24996), "Hand": RealClass(20, 17, 0.77, 15179),
    "Plier": RealClass(20, 7, 0.62, 8952), "Fish": RealClass(20, 11, 0.90, 10691),
    "Bird": RealClass(20, 12, 0.78, 9551), "Spring": RealClass(20, 2, 0.45, 19176),
    "Armadillo": RealClass(20, 28, 0.87, 46243), "Bust": RealClass(20, 11, 0.90, 50693),
    "Mech": RealClass(20, 16, 0.54, 29988), "Bearing": RealClass(20, 8, 0.94, 6765),
    "Fourleg": RealClass(20, 21, 0.90, 16485),
}  # Vase: no BIM points

# The real class a synthetic category stands for (the synthetic names are lower case; v2 and v3
# call the real "Plane" an airplane); a category without one (the vase) compares with none.
REAL_CLASS_OF = {"human": "Human", "cup": "Cup", "glasses": "Glasses", "mug": "Cup", "airplane": "Plane", "ant": "Ant",
                 "chair": "Chair", "octopus": "Octopus", "table": "Table", "teddy": "Teddy", "hand": "Hand",
                 "plier": "Plier", "fish": "Fish", "bird": "Bird", "spring": "Spring", "armadillo": "Armadillo",
                 "bust": "Bust", "mech": "Mech", "bearing": "Bearing", "fourleg": "Fourleg"}


def real_class(category: str) -> str | None:
    """The real collection's class name for a dataset's category (its own name for a real one)."""
    if category in REAL_PER_CLASS:
        return category
    return REAL_CLASS_OF.get(category.lower())


def _min_angles_degrees(mesh: Mesh) -> np.ndarray:
    """Smallest interior angle of every face, (F,) in degrees."""
    import trimesh

    return np.degrees(trimesh.triangles.angles(mesh.vertices[mesh.faces]).min(axis=1))


def _genus_and_components(mesh: Mesh) -> tuple[int, int]:
    """(total genus, number of connected components) from the Euler characteristic V - E + F."""
    used = np.unique(mesh.faces)
    n_components = len(np.unique(connected_components(mesh.faces, mesh.n_vertices)[used]))
    euler = euler_characteristic(mesh.faces, mesh.n_vertices)
    return int(round((2 * n_components - euler) / 2)), int(n_components)


def extremity_flags(mesh: Mesh, gt_points: np.ndarray, solver: GeodesicSolver) -> np.ndarray:
    """(K,) bool: is each GT vertex an extremity by the AGD rule (module docstring)."""
    if not len(gt_points):
        return np.zeros(0, dtype=bool)
    agd = average_geodesic_distance(mesh, n_sources=AGD_SOURCES, solver=solver)
    radius = EXTREMITY_RADIUS * np.sqrt(mesh.area)
    flags = []
    for g in gt_points:
        near = solver.from_source(int(g)) <= radius
        flags.append(bool(agd[g] >= EXTREMITY_SLACK * agd[near].max()))
    return np.array(flags)


def edge_face_counts(faces: np.ndarray) -> tuple[int, int]:
    """(boundary edges, non-manifold edges) of faces (F, 3): edges in one face, in three or more."""
    _, corner_edge = unique_edges(np.asarray(faces, dtype=np.int64))
    faces_per_edge = np.bincount(corner_edge)
    return int((faces_per_edge == 1).sum()), int((faces_per_edge > 2).sum())


def _major_axis(mesh: Mesh) -> np.ndarray:
    centroids, areas = mesh.face_centroids, mesh.face_areas
    q = centroids - surface_centroid(mesh)
    cov = (q * areas[:, None]).T @ q
    return np.linalg.eigh(cov)[1][:, -1]


def describe_mesh(sample: Sample) -> dict:
    """Per-mesh statistics (see the module docstring)."""
    mesh = sample.mesh
    genus, components = _genus_and_components(mesh)
    slivers = float((_min_angles_degrees(mesh) < SLIVER_DEGREES).mean())
    flags = extremity_flags(mesh, sample.gt_points, GeodesicSolver(mesh))
    boundary, non_manifold = edge_face_counts(mesh.faces)
    return {"mesh_id": sample.mesh_id, "category": sample.category, "faces": mesh.n_faces,
            "gt": int(len(sample.gt_points)), "gt_extremities": int(flags.sum()), "sliver_share": slivers,
            "genus": genus, "components": components, "boundary_edges": boundary,
            "nonmanifold_edges": non_manifold, "major_axis": _major_axis(mesh).tolist()}


def pose_consistency(rows: Sequence[dict]) -> float:
    """Mean over categories of the mean |cos| between major axes of pairs of its meshes."""
    by_category = defaultdict(list)
    for row in rows:
        by_category[row["category"]].append(row["major_axis"])
    scores = []
    for axes in by_category.values():
        if len(axes) < 2:
            continue
        a = np.array(axes)
        cos = np.abs(a @ a.T)[np.triu_indices(len(a), 1)]
        scores.append(float(cos.mean()))
    return float(np.mean(scores)) if scores else float("nan")


def summarise(rows: Sequence[dict]) -> dict:
    """Dataset-level figures from describe_mesh rows."""
    gt = np.array([r["gt"] for r in rows])
    faces = np.array([r["faces"] for r in rows])
    slivers = np.array([r["sliver_share"] for r in rows])
    n_gt = int(gt.sum())
    return {
        "meshes": len(rows), "categories": len({r["category"] for r in rows}),
        "gt_median": float(np.median(gt)), "gt_range": f"{gt.min()}-{gt.max()}",
        "gt_quartiles": f"{np.percentile(gt, 25):g}-{np.percentile(gt, 75):g}",
        "interior_gt_share": 1.0 - sum(r["gt_extremities"] for r in rows) / n_gt if n_gt else float("nan"),
        "faces_median": float(np.median(faces)), "faces_range": f"{faces.min()}-{faces.max()}",
        "faces_above_12k": float((faces > 12000).mean()),
        "sliver_share_median": float(np.median(slivers)),
        "poor_mesh_share": float((slivers > POOR_MESH_SHARE).mean()),
        "not_genus0": f"{sum(1 for r in rows if r['genus'] != 0 or r['components'] != 1)} of {len(rows)}",
        "with_boundary": f"{sum(1 for r in rows if r['boundary_edges'])} of {len(rows)}",
        "with_nonmanifold_edges": f"{sum(1 for r in rows if r['nonmanifold_edges'])} of {len(rows)}",
        "pose_consistency": pose_consistency(rows),
    }


def per_category(rows: Sequence[dict]) -> dict[str, dict]:
    """{category: {"meshes", "gt_median", "interior_gt_share", "faces_median"}} from describe_mesh
    rows, categories in first-seen order: the per-class figures `REAL_PER_CLASS` gives."""
    by_category: dict[str, list[dict]] = defaultdict(list)
    for row in rows:
        by_category[row["category"]].append(row)
    out = {}
    for category, mine in by_category.items():
        n_gt = sum(r["gt"] for r in mine)
        out[category] = {"meshes": len(mine), "gt_median": float(np.median([r["gt"] for r in mine])),
                         "interior_gt_share": 1.0 - sum(r["gt_extremities"] for r in mine) / n_gt
                         if n_gt else float("nan"),
                         "faces_median": float(np.median([r["faces"] for r in mine]))}
    return out


def describe(samples: Sequence[Sample], progress: Callable | None = None) -> tuple[dict, list[dict]]:
    """(summary, per-mesh rows) of a dataset."""
    items = progress(samples, desc="describing meshes") if progress else samples
    rows = [describe_mesh(s) for s in items]
    return summarise(rows), rows
