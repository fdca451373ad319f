"""A simulated annotation study: landmarks as a panel of people would click them (synthetic v3).

Chen et al. 2012 collected Schelling points by asking people to click the points on a mesh that
they expected other people to click; the points many people agree on are the Schelling points,
and the smoothed density of all clicks is the "Schelling distribution" the data ships per vertex
(``Distributions/*.val``). Dutagaci et al. 2012 built their interest-point ground truth the same
way from 23 subjects: a point is kept when enough subjects marked within a radius of it, and its
vote count is the number of those subjects. This module replays such a study on a generated
shape whose candidate landmarks are known (``assembly.Landmark`` rules and their kinds):

1. every annotator has a diligence (an overall shift of how many points they click) and a
   preference per kind of landmark (some click joints, some never do), both log-odds shifts;
2. an annotator clicks a candidate with probability sigmoid(logit(salience) + diligence +
   preference[kind]), the salience being the candidate's (``v3.SALIENCE``);
3. a click lands near its candidate: a vertex drawn with probability proportional to its area
   times exp(-d^2 / (2 click_sigma^2)), d the geodesic distance to the candidate;
4. every annotator also makes a few stray clicks anywhere (Poisson, area-weighted);
5. consensus, as Dutagaci et al.: in decreasing order of click density, a click and the unclaimed
   clicks within ``consensus_radius`` of it form a cluster; a cluster hit by at least
   ``min_share`` of the panel is a GT point, placed at its densest click, and its vote count is
   the number of distinct annotators in it;
6. the click distribution per vertex is the sum over clicks of exp(-d^2 / (2 sigma^2)),
   normalised to a maximum of 1.

Distances are shortest paths along mesh edges (``scipy.sparse.csgraph.dijkstra``): exact sums
of edge lengths, so the same bits on every CPU, and within a few per cent of geodesic distance
at the radii used here. Every rate and radius is a field of ``StudyParams`` (recorded with the
dataset's options), with its reasoning beside it and in docs/synthetic_v3.md.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from shapes.synthetic import portable as pm
from shapes.synthetic.meshing import Reject


@dataclass(frozen=True)
class StudyParams:
    """The simulated study's parameters [suite choice]; radii are fractions of sqrt(surface area)."""

    n_annotators: int = 24  # Dutagaci et al. 2012: 23 subjects per model
    diligence_sd: float = 0.6  # per annotator, log-odds: some click a few points, some many
    preference_sd: float = 0.8  # per annotator and kind, log-odds: personal taste for joints, centres...
    click_sigma: float = 0.025  # placement noise: people click a tip's cap, not its extremum (docs/synthetic_v3.md)
    stray_rate: float = 0.5  # stray clicks per annotator (Poisson mean): idiosyncratic picks
    consensus_radius: float = 0.05  # clicks this close to a peak count as the same point (2 click_sigma)
    min_share: float = 0.3  # a point needs this share of the panel (7 of 24)
    distribution_sigma: float = 0.02  # Gaussian of the click distribution (Chen's maps are smooth blobs)

    def __post_init__(self) -> None:
        if self.n_annotators < 1 or not 0.0 < self.min_share <= 1.0:
            raise ValueError("a study needs at least one annotator and 0 < min_share <= 1")

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class StudyResult:
    """What the study returns for one mesh.

    gt_points (K,) int64 vertex ids of the consensus points; gt_votes (K,) int64 annotators per
    point; distribution (V,) float64 in [0, 1]; clicks (C, 2) int64 rows (annotator, vertex)."""

    gt_points: np.ndarray
    gt_votes: np.ndarray
    distribution: np.ndarray
    clicks: np.ndarray


def edge_graph(vertices: np.ndarray, faces: np.ndarray) -> sp.csr_matrix:
    """The symmetric (V, V) sparse matrix of edge lengths of a triangle mesh."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    edges = np.unique(np.sort(edges, axis=1), axis=0)
    length = pm.edge_lengths(vertices, edges)
    n = len(vertices)
    graph = sp.coo_matrix((np.concatenate([length, length]), (np.concatenate([edges[:, 0], edges[:, 1]]),
                                                               np.concatenate([edges[:, 1], edges[:, 0]]))),
                          shape=(n, n))
    return graph.tocsr()


def vertex_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V,) one third of the area of the faces around each vertex (with ``portable`` norms, unlike
    ``geometry.measure.face_areas``, so that the study draws the same clicks on every CPU)."""
    face_area = 0.5 * pm.norm(np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]],
                                       vertices[faces[:, 2]] - vertices[faces[:, 0]]), axis=1)
    return np.bincount(faces.ravel(), weights=np.repeat(face_area / 3.0, 3), minlength=len(vertices))


def _draw_index(rng: np.random.Generator, weights: np.ndarray) -> int:
    """An index drawn with probability proportional to weights (a sequential cumsum: portable)."""
    cdf = np.cumsum(weights)
    return int(min(np.searchsorted(cdf, rng.uniform(0.0, 1.0) * cdf[-1], side="right"), len(weights) - 1))


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + pm.exp(-x))


def simulate_study(rng: np.random.Generator, vertices: np.ndarray, faces: np.ndarray, candidates: np.ndarray,
                   kinds: tuple[str, ...], salience: dict[str, float], params: StudyParams) -> StudyResult:
    """Run the study (module docstring) on a mesh with vertices (V, 3), faces (F, 3) and candidate
    landmark vertices (M,) of the given kinds (M,); salience maps a kind to its base click rate.

    Rejects (``meshing.Reject``) a shape on which fewer than 2 points reach consensus."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    graph = edge_graph(vertices, faces)
    area_v = vertex_areas(vertices, faces)
    scale = float(np.sqrt(area_v.sum()))
    kind_names = sorted(salience)
    kind_index = np.array([kind_names.index(k) for k in kinds])
    base = np.array([salience[k] for k in kinds], dtype=np.float64)
    base_logit = pm.log(base) - pm.log(1.0 - base)

    sigma = params.click_sigma * scale
    near = dijkstra(graph, indices=np.asarray(candidates), limit=4.0 * sigma)  # (M, V), inf beyond
    clicks: list[tuple[int, int]] = []
    for annotator in range(params.n_annotators):
        diligence = rng.normal(0.0, params.diligence_sd)
        preference = rng.normal(0.0, params.preference_sd, size=len(kind_names))
        p_click = _sigmoid(base_logit + diligence + preference[kind_index])
        chosen = rng.uniform(size=len(candidates)) < p_click
        for m in np.nonzero(chosen)[0]:
            reach = np.nonzero(np.isfinite(near[m]))[0]
            weights = area_v[reach] * pm.exp(-near[m, reach] ** 2 / (2.0 * sigma ** 2))
            clicks.append((annotator, int(reach[_draw_index(rng, weights)])))
        for _ in range(int(rng.poisson(params.stray_rate))):
            clicks.append((annotator, _draw_index(rng, area_v)))
    if not clicks:
        raise Reject("nobody clicked")
    click_rows = np.array(clicks, dtype=np.int64)
    who, where = click_rows[:, 0], click_rows[:, 1]

    radius = params.consensus_radius * scale
    spread = params.distribution_sigma * scale
    reach_all = dijkstra(graph, indices=where, limit=max(radius, 3.0 * spread))  # (C, V)
    kernel = np.where(np.isfinite(reach_all), pm.exp(-np.where(np.isfinite(reach_all), reach_all, 0.0) ** 2
                                                     / (2.0 * spread ** 2)), 0.0)
    density_at_clicks = kernel[:, where].sum(axis=0)  # (C,)
    order = sorted(range(len(where)), key=lambda c: (-density_at_clicks[c], where[c], c))
    claimed = np.zeros(len(where), dtype=bool)
    needed = int(np.ceil(params.min_share * params.n_annotators - 1e-9))
    points, votes = [], []
    for c in order:
        if claimed[c]:
            continue
        members = np.nonzero(~claimed & (reach_all[c, where] <= radius))[0]
        claimed[members] = True
        n_votes = len(np.unique(who[members]))
        if n_votes >= needed:
            points.append(int(where[c]))
            votes.append(n_votes)
    if len(points) < 2:
        raise Reject("fewer than 2 consensus points")
    distribution = kernel.sum(axis=0)
    distribution = distribution / distribution.max()
    return StudyResult(gt_points=np.array(points, dtype=np.int64), gt_votes=np.array(votes, dtype=np.int64),
                       distribution=distribution, clicks=click_rows)
