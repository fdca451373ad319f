"""Speed of per-mesh geometry preprocessing on a 20k-face mesh (run with `make benchmarks`).

Each optimised operator is timed next to a naive reference on the same input, so the
ratio can be read from one run.
"""
from __future__ import annotations

from collections import defaultdict

import numpy as np
import pytest

from geometry.affinity import AffinityParams, knn_gaussian_affinity
from geometry.curvature import face_features
from geometry.geodesic import GeodesicSolver
from geometry.mesh import Mesh
from geometry.topology import face_adjacency
from tests.meshes import bumpy_icosphere_20k


@pytest.fixture(scope="module")
def mesh20k() -> Mesh:
    return bumpy_icosphere_20k("bumpy-icosphere-20k")  # 10,242 vertices, 20,480 faces


def preprocess(mesh: Mesh):
    """Everything SchellingFormer needs per mesh: features, kNN affinity, geodesic factorisation."""
    adjacency = face_adjacency(mesh.faces)
    features = face_features(mesh.vertices, mesh.faces, adjacency)
    affinity = knn_gaussian_affinity(mesh.vertices[mesh.faces].mean(axis=1), AffinityParams(k=16))
    solver = GeodesicSolver(mesh, guard=False)
    return features, affinity, solver


def naive_face_adjacency(faces: np.ndarray) -> np.ndarray:
    edge_faces = defaultdict(list)
    for f, tri in enumerate(faces.tolist()):
        for e in range(3):
            edge_faces[frozenset((tri[e], tri[(e + 1) % 3]))].append(f)
    out = np.full(faces.shape, -1)
    for f, tri in enumerate(faces.tolist()):
        for e in range(3):
            others = [g for g in edge_faces[frozenset((tri[e], tri[(e + 1) % 3]))] if g != f]
            out[f, e] = min(others) if others else -1
    return out


def naive_knn(points: np.ndarray, k: int) -> np.ndarray:
    out = np.empty((len(points), k), dtype=np.int64)
    for start in range(0, len(points), 1024):
        block = points[start:start + 1024]
        dist = ((block[:, None, :] - points[None, :, :]) ** 2).sum(-1)
        part = np.argpartition(dist, k, axis=1)[:, :k]
        order = np.take_along_axis(dist, part, axis=1).argsort(axis=1)
        out[start:start + 1024] = np.take_along_axis(part, order, axis=1)
    return out


def test_preprocess_20k(benchmark, mesh20k):
    benchmark.group = "preprocess-20k-faces"
    features, (neighbours, _, _), _ = benchmark(preprocess, mesh20k)
    assert features.shape == (20480, 2) and neighbours.shape == (20480, 16)


def test_face_adjacency_vectorised(benchmark, mesh20k):
    benchmark.group = "face-adjacency-20k"
    out = benchmark(face_adjacency, mesh20k.faces)
    assert np.array_equal(out, naive_face_adjacency(mesh20k.faces))


def test_face_adjacency_naive(benchmark, mesh20k):
    benchmark.group = "face-adjacency-20k"
    benchmark.pedantic(naive_face_adjacency, args=(mesh20k.faces,), rounds=3)


def test_knn_kdtree(benchmark, mesh20k):
    benchmark.group = "knn-16-20k"
    centroids = mesh20k.face_centroids
    neighbours, _, _ = benchmark(knn_gaussian_affinity, centroids, AffinityParams(k=16))
    reference = naive_knn(centroids, 16)
    assert (np.sort(neighbours, axis=1) == np.sort(reference, axis=1)).all(axis=1).mean() > 0.999  # ties aside


def test_knn_brute_force(benchmark, mesh20k):
    benchmark.group = "knn-16-20k"
    benchmark.pedantic(naive_knn, args=(mesh20k.face_centroids, 16), rounds=2)


def test_geodesic_factorisation(benchmark, mesh20k):
    benchmark.group = "geodesic-20k"
    solver = benchmark(GeodesicSolver, mesh20k, guard=False)
    assert np.isfinite(solver.from_source(0)).all()


def test_geodesic_one_source_after_factorisation(benchmark, mesh20k):
    benchmark.group = "geodesic-20k"
    solver = GeodesicSolver(mesh20k, guard=False)
    benchmark(solver._compute, 123)
