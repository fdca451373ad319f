"""The `Method` protocol every saliency method implements.

A method maps a mesh to one saliency value per vertex; the shared extraction of
`metrics.extraction` turns that into points, identically for every method (docs/protocol.md
section 1). Learned methods are fitted on the training split first; the harness hands them
the tuning split as `validation` and a `val_score` callable (saliency maps of the validation
meshes, in order -> the tuned F1 the benchmark reports on them, higher is better) to select
their checkpoint with; the harness's score also offers `per_mesh(index, map)` and
`combine(parts)`, so that data-parallel training scores each rank's share. They must never
see the test split.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, ClassVar, Protocol, Sequence, runtime_checkable

import numpy as np

from geometry.mesh import Mesh
from shapes.sample import Sample


@runtime_checkable
class Method(Protocol):
    """What the harness needs from a method.

    Attributes:
        name: registry name.
        needs_training: whether `fit` must be called before `predict`.
    """

    name: ClassVar[str]
    needs_training: ClassVar[bool]

    def fit(self, train: Sequence[Sample], *, seed: int, workdir: Path | None = None,
            validation: Sequence[Sample] = (), val_score: Callable[[list[np.ndarray]], float] | None = None) -> None:
        """Learn from the training split (no-op for classical methods)."""

    def predict(self, mesh: Mesh) -> np.ndarray:
        """(V,) float64 finite saliency per vertex; larger = more likely a Schelling point."""

    def config(self) -> dict[str, Any]:
        """Every parameter that affects the output, for provenance."""


class ClassicalMethod:
    """Base for methods without training: subclasses implement `predict` and `config`."""

    name: ClassVar[str] = ""
    needs_training: ClassVar[bool] = False

    def fit(self, train: Sequence[Sample], *, seed: int, workdir: Path | None = None,
            validation: Sequence[Sample] = (), val_score: Callable[[list[np.ndarray]], float] | None = None) -> None:
        self.seed = seed

    def config(self) -> dict[str, Any]:
        return {}

    def predict(self, mesh: Mesh) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError
