"""Per-mesh evaluation: geodesics + shared extraction + metrics for one sample.

`MeshEvaluator` holds one prefactored geodesic solver per mesh and the GT distance fields,
so tuning over the (t, d) grid and the final scoring reuse them.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from geometry.geodesic import FIELD_CACHE_BYTES, GeodesicSolver
from metrics.detection import DetectionScores, detection_scores, tolerance_curve
from metrics.extraction import extract_for_grid, extract_points, normalise_saliency
from metrics.iou import IOU_THRESHOLDS
from metrics.matching import match_points
from metrics.protocol_rows import detection_protocol_rows, repeatability_rows, saliency_protocol_rows
from metrics.ranked import ranked_true_positives
from shapes.sample import Sample

NORMALISERS = ("sqrt_area", "diameter")
TRUNCATION_MARGIN = 1.25  # exact solves reach 25% past the largest threshold the metric compares with


@dataclass(frozen=True)
class EvalParams:
    """Everything that defines the metric (docs/protocol.md sections 3-4), recorded with each run."""

    tolerance: float = 0.05
    normalize: str = "sqrt_area"
    geodesic: str = "heat"
    top_percents: tuple = (0.5, 1.0, 2.0, 3.0, 5.0, 10.0)
    separations: tuple = (0.05, 0.08, 0.1, 0.15, 0.2)
    curve_tolerances: tuple = tuple(round(0.01 * i, 2) for i in range(1, 11))
    iou_thresholds: tuple = IOU_THRESHOLDS  # the IoU curve of KeypointNet and its successors
    repeat_counts: tuple = (1, 2, 4, 8, 16)  # [suite choice] keypoint counts of the repeatability curve
    # [suite choice] width of the GT distribution that saliency AUC/NSS/CC compare a map with
    # when the dataset ships none: the suite's GT heat map (shapes.heatmap), x sqrt(area)
    distribution_sigma: float = 0.03
    bootstrap_resamples: int = 2000
    bootstrap_seed: int = 0
    extend_grid: bool = True  # the grid-edge rule of metrics.tuning (False: the grid as given)

    def largest_threshold(self) -> float:
        """The largest normalised distance any comparison of the protocol needs exactly."""
        return max([self.tolerance, *self.separations, *self.curve_tolerances])

    def largest_tolerance(self) -> float:
        """The largest normalised distance a predicted point is compared with a GT point at."""
        return max([self.tolerance, *self.curve_tolerances, *self.iou_thresholds])


class MeshEvaluator:
    """Scores saliency maps on one sample.

    Args:
        sample: the sample (its gt_points define the GT).
        params: metric parameters.
        field_cache_bytes: memory for the solver's stored distance fields.
    """

    def __init__(self, sample: Sample, params: EvalParams, *, field_cache_bytes: int = FIELD_CACHE_BYTES) -> None:
        if params.normalize not in NORMALISERS:
            raise ValueError(f"unknown normaliser {params.normalize!r}; choose from {NORMALISERS}")
        self.sample = sample
        self.params = params
        if params.normalize == "sqrt_area":
            self.scale = float(np.sqrt(sample.mesh.area))
        else:
            self.scale = GeodesicSolver(sample.mesh, backend=params.geodesic).diameter()
        self.solver = GeodesicSolver(sample.mesh, backend=params.geodesic, cache_bytes=field_cache_bytes,
                                     exact_radius=params.largest_threshold() * self.scale * TRUNCATION_MARGIN)
        self._gt_fields = self.solver.from_sources(
            sample.gt_points, radius=params.largest_tolerance() * self.scale) / self.scale  # (G, V)

    @property
    def gt_fields(self) -> np.ndarray:
        """(G, V) normalised distances from each GT point, exact up to the largest tolerance."""
        return self._gt_fields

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
        return grid_f1(saliency, distance_from=self.distance_from, pred_gt_distances=self.pred_gt_distances,
                       params=self.params, top_percents=top_percents, separations=separations)

    def score(self, saliency: np.ndarray, *, top_percent: float, min_separation: float,
              clean_points: np.ndarray | None = None) -> MeshResult:
        """Extract with frozen (t, d) and score at the tolerance, along the tolerance curve and
        under the neighbouring protocols (`score_points`)."""
        points = extract_points(saliency=saliency, distance_from=self.distance_from, top_percent=top_percent,
                                min_separation=min_separation)
        return self.score_points(points, saliency=saliency, clean_points=clean_points)

    def score_points(self, points: np.ndarray, *, saliency: np.ndarray | None = None,
                     clean_points: np.ndarray | None = None) -> MeshResult:
        """Score (P,) predicted vertex ids as given (no extraction), most salient first.

        Args:
            points: (P,) vertex ids in rank order (AP reads the order).
            saliency: (V,) the map they came from: adds AUC/NSS/CC against the GT distribution.
            clean_points: (C,) the clean mesh's detections carried onto this (perturbed) mesh,
                -1 for one the perturbation removed: adds the repeatability rows.
        """
        points = np.asarray(points, dtype=np.int64)
        params = self.params
        distances = self.pred_gt_distances(points)
        pred_idx, gt_idx = match_points(distances=distances, tolerance=params.tolerance)
        hits = ranked_true_positives(distances=distances, threshold=params.tolerance)
        extra = detection_protocol_rows(distances=distances, tolerance=params.tolerance, ranked_hits=hits,
                                        iou_thresholds=params.iou_thresholds, votes=self.sample.gt_votes)
        if saliency is not None:
            extra += saliency_protocol_rows(saliency=np.asarray(saliency, np.float64),
                                            gt_points=self.sample.gt_points, distribution=self.gt_distribution)
        if clean_points is not None:
            extra += repeatability_rows(distances=self.carried_distances(clean_points, points),
                                        radii=params.curve_tolerances, radius=params.tolerance,
                                        counts=params.repeat_counts)
        return MeshResult(points=points,
                          scores=detection_scores(distances=distances, tolerance=params.tolerance),
                          curve=tolerance_curve(distances=distances, tolerances=params.curve_tolerances),
                          geodesic_backend=self.geodesic_backend,
                          matches=tuple(zip(np.asarray(pred_idx).tolist(), np.asarray(gt_idx).tolist(), strict=True)),
                          protocol_rows=tuple(extra),
                          detection_scores=() if saliency is None else
                          tuple(normalise_saliency(saliency)[points].tolist()),
                          ranked_hits=tuple(hits.tolist()))

    @cached_property
    def gt_distribution(self) -> np.ndarray:
        """(V,) the distribution saliency agreement is scored against: the dataset's heat map,
        or the suite's GT map max_k exp(-d_k^2 / (2 sigma^2)), sigma = distribution_sigma *
        sqrt(area), cut to 0 past the largest exact distance of the protocol."""
        if self.sample.gt_heatmap is not None:
            return np.asarray(self.sample.gt_heatmap, np.float64)
        if len(self.sample.gt_points) == 0:
            return np.zeros(self.sample.mesh.n_vertices)
        sigma = self.params.distribution_sigma * float(np.sqrt(self.sample.mesh.area)) / self.scale
        fields = self._gt_fields
        kernel = np.exp(-np.square(np.where(fields <= self.params.largest_tolerance(), fields, np.inf))
                        / (2.0 * sigma ** 2))
        return kernel.max(axis=0)

    def carried_distances(self, clean_points: np.ndarray, points: np.ndarray) -> np.ndarray:
        """(C, P) normalised distances from carried clean detections (-1: removed, a row of inf)
        to this mesh's (P,) detections, exact up to the largest tolerance."""
        clean_points = np.asarray(clean_points, dtype=np.int64)
        out = np.full((len(clean_points), len(points)), np.inf)
        alive = np.flatnonzero(clean_points >= 0)
        if len(alive) and len(points):
            fields = self.solver.from_sources(clean_points[alive],
                                              radius=self.params.largest_tolerance() * self.scale) / self.scale
            out[alive] = fields[:, np.asarray(points, dtype=np.int64)]
        return out

    @property
    def geodesic_backend(self) -> str:
        """The backend this mesh's distances came from, as recorded per unit."""
        t_coef = self.solver.t_coef_used
        return self.solver.backend_used if t_coef in (None, 1.0) else f"heat(t_coef={t_coef:g})"


def grid_f1(saliency: np.ndarray, *, distance_from, pred_gt_distances, params: EvalParams, top_percents=None,
            separations=None) -> dict[tuple[float, float], float]:
    """{(t, d): F1} of a (V,) saliency map over the extraction grid (`params`' axes, or the given
    ones) at `params.tolerance`.

    Args:
        distance_from: (vertex, within) -> (V,) normalised geodesic distances (`DistanceField`).
        pred_gt_distances: (P,) vertex ids -> (P, G) normalised distances to the GT points.
    """
    grid = extract_for_grid(saliency=saliency, distance_from=distance_from,
                            top_percents=params.top_percents if top_percents is None else top_percents,
                            min_separations=params.separations if separations is None else separations)
    return {cell: detection_scores(distances=pred_gt_distances(points), tolerance=params.tolerance).f1
            for cell, points in grid.items()}


@dataclass(frozen=True)
class MeshResult:
    points: np.ndarray  # (P,) predicted vertex ids
    scores: DetectionScores
    curve: list = field(default_factory=list)
    geodesic_backend: str = "heat"
    matches: tuple = ()  # (index into points, index into the GT) of each matched pair at the tolerance
    protocol_rows: tuple = ()  # (metric, value) of the neighbouring protocols (metrics.protocol_rows)
    detection_scores: tuple = ()  # min-max normalised saliency at each point (empty for given points)
    ranked_hits: tuple = ()  # each point a true positive under KeypointNet's ranked labelling (metrics.ranked)

    def metric_rows(self) -> list[tuple[str, float]]:
        """(metric, value) pairs for the long results table; MDE only when defined."""
        s = self.scores
        rows = [("f1", s.f1), ("tpr", s.tpr), ("fdr", s.fdr), ("n_pred", s.n_pred), ("n_gt", s.n_gt),
                ("tp", s.tp), ("empty_prediction", float(s.empty_prediction))]
        if s.mde is not None:
            rows.append(("mde", s.mde))
        rows += [(f"f1@r={r:.2f}", f1) for r, f1 in self.curve]
        return rows + list(self.protocol_rows)


def unit_rows(*, method: str, dataset: str, seed: int, samples, results: list[MeshResult], extraction=("", ""),
              perturbation: str = "none", mesh_ids=None) -> list[dict]:
    """The long-format rows (bench.store.RESULT_COLUMNS) of one unit's test meshes.

    Args:
        samples: the scored samples (their categories, and their mesh ids unless `mesh_ids`).
        results: one MeshResult per sample.
        extraction: (t, d) the unit was scored with ("", "" for given points).
        perturbation: "none" or the perturbation's label.
        mesh_ids: the ids the rows carry (a perturbed copy carries its clean mesh's id).
    """
    mesh_ids = [s.mesh_id for s in samples] if mesh_ids is None else list(mesh_ids)
    return [{"method": method, "dataset": dataset, "split": "test", "mesh_id": mesh_id, "category": sample.category,
             "seed": seed, "perturbation": perturbation, "top_percent": extraction[0],
             "min_separation": extraction[1], "metric": metric, "value": float(value)}
            for mesh_id, sample, result in zip(mesh_ids, samples, results, strict=True)
            for metric, value in result.metric_rows()]


def point_records(mesh_ids, results: list[MeshResult]) -> dict:
    """The per-mesh points of a unit's record, keyed by mesh id: predicted vertex ids, the matched
    (predicted index, GT index) pairs (what reports draw), and for points extracted from a map
    their scores and ranked-labelling hits (KeypointNet's class-pooled AP pools them)."""
    mesh_ids = list(mesh_ids)
    return {"predicted_points": {m: r.points.tolist() for m, r in zip(mesh_ids, results, strict=True)},
            "matched_pairs": {m: [list(pair) for pair in r.matches] for m, r in zip(mesh_ids, results, strict=True)},
            "ranked_detections": {m: {"scores": list(r.detection_scores), "hits": list(r.ranked_hits)}
                                  for m, r in zip(mesh_ids, results, strict=True) if r.detection_scores}}
