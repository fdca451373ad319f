"""The `Method` protocol every saliency method implements.

A method maps a mesh to one saliency value per vertex; the shared extraction of
`metrics.extraction` turns that into points, identically for every method (docs/protocol.md
section 1). Learned methods are fitted on the training split first; the harness hands them
the tuning split as `validation` and a `val_score` callable (saliency maps of the validation
meshes, in order -> the tuned F1 the benchmark reports on them, higher is better) to select
their checkpoint with; the harness's score also offers `per_mesh(index, map)` and
`combine(parts)`, so that data-parallel training scores each rank's share. They must never
see the test split.

A classical method declares its parameters as dataclass fields made with `option` (default,
normalisation, domain); `ClassicalMethod` checks them once and derives `config()` from the
constructor's signature, so no parameter can be left out of the record. A method also declares
what the contract checks (tests/method_checks.py) verify: the transformations of the mesh its
map is invariant to (`invariances`), whether it depends on the vertex order
(`vertex_order_dependence`), and the tolerance of each (`invariance_tolerance`,
`permutation_tolerance`).
"""
from __future__ import annotations

import inspect
from collections.abc import Callable, Collection, Sequence
from dataclasses import Field, field, fields
from pathlib import Path
from typing import Any, ClassVar, Protocol, runtime_checkable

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


# The transformations a method may declare its map invariant to (`invariances`): "rigid" (a
# rotation and a translation), "translation", "scale" (a uniform positive scaling about the origin).
INVARIANCES = ("rigid", "translation", "scale")


def choice(method: str, option: str, value, allowed: Collection) -> None:
    """ValueError (one line, naming the method and the option) unless `value` is in `allowed`."""
    if value not in allowed:
        raise ValueError(f"{method}: {option} must be one of {tuple(allowed)}, got {value!r}")


def at_least(method: str, option: str, value, low) -> None:
    """ValueError (one line, naming the method and the option) when `value` < `low`."""
    if value < low:
        raise ValueError(f"{method}: {option} must be at least {low}, got {value}")


def option(default, convert: Callable[[Any], Any] | None = None, *, choices: Collection | None = None,
           minimum=None):
    """A method parameter: a dataclass field with its default, the normalisation `convert`
    applied to any given value (e.g. `float`, `floats`, `optional(int)`) and its domain
    (`choices`, or a `minimum`), applied by `ClassicalMethod.__post_init__`."""
    return field(default=default, metadata={"convert": convert, "choices": choices, "minimum": minimum})


def floats(values) -> tuple[float, ...]:
    """A sequence of numbers as a tuple of floats."""
    return tuple(float(v) for v in values)


def optional(convert: Callable[[Any], Any]) -> Callable[[Any], Any]:
    """`convert` that lets None through (an option whose None means "off")."""
    def convert_unless_none(value):
        return None if value is None else convert(value)

    return convert_unless_none


class ClassicalMethod:
    """Base for methods without training: subclasses implement `predict`.

    A subclass is a `@dataclass(eq=False)` whose fields are its parameters (`option`); the
    constructor is the dataclass's, `__post_init__` normalises and checks every field, and
    `config()` lists every constructor parameter.

    Declarations checked by the contract checks (tests/method_checks.py):
        invariances: the `INVARIANCES` under which the map, min-max normalised, is unchanged.
        vertex_order_dependence: why the map depends on the order of the vertices and faces
            ("": it does not; permuting them permutes the map).
        invariance_tolerance, permutation_tolerance: how far (relative to the map's range)
            rounding may move the map under a declared invariance, or a permutation.
    """

    name: ClassVar[str] = ""
    needs_training: ClassVar[bool] = False
    invariance_tolerance: ClassVar[float] = 1e-9
    permutation_tolerance: ClassVar[float] = 1e-9
    __dataclass_fields__: ClassVar[dict[str, Field[Any]]]

    @property
    def invariances(self) -> tuple[str, ...]:
        """The declared `INVARIANCES` (none here): a subclass overrides this with a class attribute, or
        with a property where they depend on its options."""
        return ()

    @property
    def vertex_order_dependence(self) -> str:
        """The declared dependence on the vertex order ("" here), overridden like `invariances`."""
        return ""

    def __post_init__(self) -> None:
        """Normalise and check every `option` field (a subclass's own __post_init__ calls this)."""
        for parameter in fields(self):
            convert = parameter.metadata.get("convert")
            if convert is not None:
                setattr(self, parameter.name, convert(getattr(self, parameter.name)))
            value = getattr(self, parameter.name)
            if parameter.metadata.get("choices") is not None:
                choice(self.name, parameter.name, value, parameter.metadata["choices"])
            if parameter.metadata.get("minimum") is not None:
                at_least(self.name, parameter.name, value, parameter.metadata["minimum"])

    def fit(self, train: Sequence[Sample], *, seed: int, workdir: Path | None = None,
            validation: Sequence[Sample] = (), val_score: Callable[[list[np.ndarray]], float] | None = None) -> None:
        self.seed = seed

    def config(self) -> dict[str, Any]:
        """{parameter: value} for every constructor parameter, in signature order, tuples as
        lists (as JSON stores them)."""
        parameters = list(inspect.signature(type(self).__init__).parameters.values())[1:]
        values = {p.name: getattr(self, p.name) for p in parameters if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)}
        return {name: list(value) if isinstance(value, tuple) else value for name, value in values.items()}

    def predict(self, mesh: Mesh) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError
