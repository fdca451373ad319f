"""Per-mesh evaluation: geodesics + shared extraction + metrics for one sample.

`MeshEvaluator` holds one prefactored geodesic solver per mesh and the GT distance fields,
so tuning over the (t, d) grid and the final scoring reuse them.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from geometry.geodesic import GeodesicSolver
from metrics.detection import DetectionScores, detection_scores, tolerance_curve
from metrics.extraction import extract_for_grid, extract_points
from metrics.matching import match_points
from shapes.sample import Sample

NORMALISERS = ("sqrt_area", "diameter")
TRUNCATION_MARGIN = 1.25  # exact solves reach 25% past the largest threshold the metric compares with


@dataclass(frozen=True)
class EvalParams:
    """Everything that defines the metric (PROTOCOL sections 3-4), recorded with each run."""

    tolerance: float = 0.05
    normalize: str = "sqrt_area"
    geodesic: str = "heat"
    top_percents: tuple = (0.5, 1.0, 2.0, 3.0, 5.0, 10.0)
    separations: tuple = (0.05, 0.08, 0.1, 0.15, 0.2)
    curve_tolerances: tuple = tuple(round(0.01 * i, 2) for i in range(1, 11))
    bootstrap_resamples: int = 2000
    bootstrap_seed: int = 0
    extend_grid: bool = True  # the grid-edge rule of metrics.tuning (False: the grid as given)

    def largest_threshold(self) -> float:
        """The largest normalised distance any comparison of the protocol needs exactly."""
        return max([self.tolerance, *self.separations, *self.curve_tolerances])

    def largest_tolerance(self) -> float:
        """The largest normalised distance a predicted point is compared with a GT point at."""
        return max([self.tolerance, *self.curve_tolerances])


class MeshEvaluator:
    """Scores saliency maps on one sample.

    Args:
        sample: the sample (its gt_points define the GT).
        params: metric parameters.
    """

    def __init__(self, sample: Sample, params: EvalParams) -> None:
        if params.normalize not in NORMALISERS:
            raise ValueError(f"unknown normaliser {params.normalize!r}; choose from {NORMALISERS}")
        self.sample = sample
        self.params = params
        if params.normalize == "sqrt_area":
            self.scale = float(np.sqrt(sample.mesh.area))
        else:
            self.scale = GeodesicSolver(sample.mesh, backend=params.geodesic).diameter()
        self.solver = GeodesicSolver(sample.mesh, backend=params.geodesic,
                                     exact_radius=params.largest_threshold() * self.scale * TRUNCATION_MARGIN)
        self._gt_fields = self.solver.from_sources(
            sample.gt_points, radius=params.largest_tolerance() * self.scale) / self.scale  # (G, V)

    @property
    def gt_fields_nbytes(self) -> int:
        return int(self._gt_fields.nbytes)

    def distance_from(self, vertex: int, within: float | None = None) -> np.ndarray:
        """(V,) normalised geodesic distances from a vertex, exact below `within` (normalised;
        None: below the largest threshold of the protocol) and >= `within` or inf beyond."""
        radius = None if within is None else within * self.scale
        return self.solver.from_source(vertex, radius) / self.scale

    def pred_gt_distances(self, points: np.ndarray) -> np.ndarray:
        """(P, G) normalised distances between predicted and GT points."""
        return self._gt_fields[:, np.asarray(points, dtype=np.int64)].T

    def grid_f1(self, saliency: np.ndarray, *, top_percents=None, separations=None) -> dict[tuple[float, float], float]:
        """{(t, d): F1} over the extraction grid (the run's, or the given axes) at the run's tolerance."""
        grid = extract_for_grid(saliency=saliency, distance_from=self.distance_from,
                                top_percents=self.params.top_percents if top_percents is None else top_percents,
                                min_separations=self.params.separations if separations is None else separations)
        return {cell: detection_scores(distances=self.pred_gt_distances(points), tolerance=self.params.tolerance).f1
                for cell, points in grid.items()}

    def score(self, saliency: np.ndarray, *, top_percent: float, min_separation: float) -> "MeshResult":
        """Extract with frozen (t, d) and score at the tolerance and along the tolerance curve."""
        points = extract_points(saliency=saliency, distance_from=self.distance_from, top_percent=top_percent,
                                min_separation=min_separation)
        return self.score_points(points)

    def score_points(self, points: np.ndarray) -> "MeshResult":
        """Score (P,) predicted vertex ids as given (no extraction)."""
        points = np.asarray(points, dtype=np.int64)
        distances = self.pred_gt_distances(points)
        pred_idx, gt_idx = match_points(distances=distances, tolerance=self.params.tolerance)
        return MeshResult(points=points,
                          scores=detection_scores(distances=distances, tolerance=self.params.tolerance),
                          curve=tolerance_curve(distances=distances, tolerances=self.params.curve_tolerances),
                          geodesic_backend=self.geodesic_backend,
                          matches=tuple(zip(np.asarray(pred_idx).tolist(), np.asarray(gt_idx).tolist())))

    @property
    def geodesic_backend(self) -> str:
        """The backend this mesh's distances came from, as recorded per unit."""
        t_coef = self.solver.t_coef_used
        return self.solver.backend_used if t_coef in (None, 1.0) else f"heat(t_coef={t_coef:g})"


@dataclass(frozen=True)
class MeshResult:
    points: np.ndarray  # (P,) predicted vertex ids
    scores: DetectionScores
    curve: list = field(default_factory=list)
    geodesic_backend: str = "heat"
    matches: tuple = ()  # (index into points, index into the GT) of each matched pair at the tolerance

    def metric_rows(self) -> list[tuple[str, float]]:
        """(metric, value) pairs for the long results table; MDE only when defined."""
        s = self.scores
        rows = [("f1", s.f1), ("tpr", s.tpr), ("fdr", s.fdr), ("n_pred", s.n_pred), ("n_gt", s.n_gt),
                ("tp", s.tp), ("empty_prediction", float(s.empty_prediction))]
        if s.mde is not None:
            rows.append(("mde", s.mde))
        rows += [(f"f1@r={r:.2f}", f1) for r, f1 in self.curve]
        return rows


def point_records(mesh_ids, results: list[MeshResult]) -> dict:
    """The per-mesh points of a unit's record: predicted vertex ids and the matched
    (predicted index, GT index) pairs, keyed by mesh id (what reports draw)."""
    mesh_ids = list(mesh_ids)
    return {"predicted_points": {m: r.points.tolist() for m, r in zip(mesh_ids, results)},
            "matched_pairs": {m: [list(pair) for pair in r.matches] for m, r in zip(mesh_ids, results)}}
