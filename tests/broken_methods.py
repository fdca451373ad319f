"""Deliberately broken methods, each with one bug a contract check of tests/method_checks.py
must catch (tests/test_method_contracts.py registers them for the time of a test).

Each is the centroid-distance floor, (V,) |v - centroid|, with the bug added.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.mesh import Mesh
from methods.base import ClassicalMethod


def centroid_distance(vertices: np.ndarray) -> np.ndarray:
    """(V, 3) -> (V,) distance of each vertex from the vertex mean."""
    return np.linalg.norm(vertices - vertices.mean(axis=0), axis=1)


@dataclass(eq=False)
class MutatesItsInput(ClassicalMethod):
    """Centres the mesh's own position array in place (turning its read-only flag off first)."""

    name = "broken-mutates-input"

    def predict(self, mesh: Mesh) -> np.ndarray:
        vertices = mesh.vertices
        vertices.setflags(write=True)
        vertices -= vertices.mean(axis=0)
        return np.linalg.norm(vertices, axis=1)


@dataclass(eq=False)
class KeepsStateAcrossCalls(ClassicalMethod):
    """Memoises the first map and returns it for every later mesh."""

    name = "broken-keeps-state"

    def __post_init__(self) -> None:
        self._first: np.ndarray | None = None

    def predict(self, mesh: Mesh) -> np.ndarray:
        if self._first is None:
            self._first = centroid_distance(mesh.vertices)
        return self._first.copy()


@dataclass(eq=False)
class ForgetsAnOption(ClassicalMethod):
    """|v - centroid| ** power, with a hand-written config() that leaves `power` out."""

    name = "broken-forgets-option"

    power: float = 1.0

    def config(self) -> dict:
        return {}

    def predict(self, mesh: Mesh) -> np.ndarray:
        return centroid_distance(mesh.vertices) ** self.power


@dataclass(eq=False)
class ClaimsRotationInvariance(ClassicalMethod):
    """The height z of each vertex, declared invariant to rigid motion (it is not)."""

    name = "broken-claims-rigid"
    invariances = ("rigid",)

    def predict(self, mesh: Mesh) -> np.ndarray:
        return np.array(mesh.vertices[:, 2])


@dataclass(eq=False)
class ClaimsOrderDependence(ClassicalMethod):
    """Centroid distance (equivariant), declared to depend on the vertex order (a stale declaration)."""

    name = "broken-claims-order"
    vertex_order_dependence = "it once sampled from vertex 0"

    def predict(self, mesh: Mesh) -> np.ndarray:
        return centroid_distance(mesh.vertices)


BROKEN = {cls.name: cls for cls in (MutatesItsInput, KeepsStateAcrossCalls, ForgetsAnOption,
                                    ClaimsRotationInvariance, ClaimsOrderDependence)}
