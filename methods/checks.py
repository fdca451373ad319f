"""Contract checks for one saliency method, in the spirit of scikit-learn's `check_estimator`:
run them on a method of your own before you compare it (docs/methods.md, "Your own method").

    from methods.checks import check_method
    check_method("mypackage.saliency:MyMethod")        # or a method object, fitted when learned

Each `check_*` takes a ready-to-predict method (fitted, for a learned one) and a mesh, and
raises AssertionError naming the method and the property that broke; a check that does not
apply to the method (by its own declaration) raises `CheckSkipped` with the declared reason.
`check_method` runs them all (`CHECKS`) and raises `MethodCheckError` naming the first that
fails; `pytest_cases` parametrises a pytest test over them. The suite runs every check on every
registered method (tests/test_method_contracts.py).

Tolerances: maps are compared relative to their range, max |a - b| <= tol * (max a - min a);
tol is the method's `invariance_tolerance` for a declared invariance and its
`permutation_tolerance` for the vertex-permutation equivariance (both 1e-9 unless a method
states more: SP's rounding onto its grid, 4 steps of 2^-19 of the maximum), and 0 (bit-identical) for
everything else (a rebuilt, pickled or reused method, the same mesh).
Invariances are checked on the maps min-max normalised to [0, 1], as the shared
extraction sees them (a scaling multiplies a distance map by the scale; the points stay).
"""
from __future__ import annotations

import copy
import inspect
import pickle
from collections.abc import Callable

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from geometry.mesh import Mesh
from methods.base import INVARIANCES
from methods.registry import create_method, get_spec
from shapes.sample import Sample


class CheckSkipped(Exception):
    """A check that does not apply to the method, by the method's own declaration."""


class MethodCheckError(AssertionError):
    """`check_method`: a check failed; the message names the method, the check and the property."""


ROTATION = Rotation.from_euler("xyz", [0.3, -1.1, 2.0]).as_matrix()
TRANSLATION = np.array([5.0, -2.0, 1.5])
SCALE = 3.7


# -- making methods ---------------------------------------------------------------------------

def tiny_train_set() -> list[Sample]:
    """Three samples on a 162-vertex icosphere: enough for a learned method's `tiny` profile."""
    sphere = trimesh.creation.icosphere(subdivisions=2)
    mesh = Mesh(sphere.vertices, sphere.faces, name="icosphere2")
    return [Sample(f"s{i}", "sphere", mesh, np.array([i, 40 + i])) for i in range(3)]


def fitted_method(name: str, seed: int = 0):
    """The method `name` (registered, or a plugin reference ``package.module:Class``) with its
    defaults (learned: the `tiny` profile on the CPU), fitted on `tiny_train_set` with `seed`."""
    options: dict = {"seed": seed}
    if get_spec(name).learned:
        options.update(profile="tiny", device="cpu")
    method = create_method(name, **options)
    method.fit(tiny_train_set(), seed=seed)
    return method


def noisy_ellipsoid(subdivisions: int = 3, seed: int = 1, name: str = "ellipsoid") -> Mesh:
    """Icosphere with 5% seeded radial noise, stretched to axes (1, 0.7, 0.5): no symmetry left,
    so that a permutation or a rotation cannot hide behind one."""
    ico = trimesh.creation.icosphere(subdivisions)
    rng = np.random.default_rng(seed)
    radial = 1.0 + 0.05 * rng.standard_normal((len(ico.vertices), 1))
    return Mesh(np.asarray(ico.vertices) * radial * np.array([1.0, 0.7, 0.5]), ico.faces, name=name)


def check_mesh() -> Mesh:
    """The checks' mesh: a 642-vertex noisy ellipsoid."""
    return noisy_ellipsoid(3, seed=1, name="ellipsoid")


def other_mesh() -> Mesh:
    """A second check mesh with other noise (the no-state-across-calls check)."""
    return noisy_ellipsoid(3, seed=2, name="ellipsoid2")


def constructor_parameters(cls) -> list[str]:
    """Names of the keyword parameters of `cls`'s constructor (not *args / **kwargs)."""
    parameters = list(inspect.signature(cls.__init__).parameters.values())[1:]
    return [p.name for p in parameters if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]


def accepted_options(cls) -> set[str]:
    """Every keyword `cls(...)` takes: its parameters and the fields it forwards through
    **kwargs (`option_defaults()`, a learned method's LearnConfig fields)."""
    names = set(constructor_parameters(cls))
    if hasattr(cls, "option_defaults"):
        names |= set(cls.option_defaults())
    return names


def rebuilt_from_config(method):
    """A new method of the same class made from `method.config()` alone (keys the constructor
    does not take, such as a learned method's `method` and `model`, are left out); a learned
    one gets `method`'s fitted weights (`load_weights`), or the check is skipped."""
    cls = type(method)
    accepted = accepted_options(cls)
    rebuilt = cls(**{k: v for k, v in method.config().items() if k in accepted})
    if method.needs_training:
        if not hasattr(rebuilt, "load_weights"):
            raise CheckSkipped(f"{method.name}: a rebuilt method cannot take fitted weights (no load_weights)")
        rebuilt.load_weights(method.weights())
    return rebuilt


# -- transformed meshes ----------------------------------------------------------------------

def permuted(mesh: Mesh, seed: int = 0) -> tuple[Mesh, np.ndarray]:
    """The same surface with its vertices in a random order (faces remapped) and its faces
    shuffled. Returns the mesh and the (V,) order p: new vertex i is old vertex p[i]."""
    rng = np.random.default_rng(seed)
    order = rng.permutation(mesh.n_vertices)
    new_index = np.empty_like(order)
    new_index[order] = np.arange(mesh.n_vertices)
    faces = new_index[mesh.faces][rng.permutation(mesh.n_faces)]
    return Mesh(mesh.vertices[order], faces, name=mesh.name), order


def transformed(mesh: Mesh, kind: str) -> Mesh:
    """`mesh` under one of `methods.base.INVARIANCES` (same name, same faces)."""
    vertices = {"rigid": mesh.vertices @ ROTATION.T + TRANSLATION,
                "translation": mesh.vertices + TRANSLATION,
                "scale": SCALE * mesh.vertices}[kind]
    return Mesh(vertices, mesh.faces, name=mesh.name)


def range_normalised(values: np.ndarray) -> np.ndarray:
    """(V,) min-max normalised to [0, 1] (a constant map: zeros)."""
    low, high = float(values.min()), float(values.max())
    return (values - low) / (high - low) if high > low else np.zeros_like(values)


def relative_gap(got: np.ndarray, expected: np.ndarray) -> float:
    """max |got - expected| / (max expected - min expected); inf for a wrong shape."""
    if got.shape != expected.shape:
        return float("inf")
    spread = float(expected.max() - expected.min()) or 1.0
    return float(np.abs(got - expected).max()) / spread


def mesh_arrays(mesh: Mesh) -> dict[str, np.ndarray]:
    """Copies of the mesh's arrays: positions, faces and every derived array it has cached."""
    return {key: np.array(value, copy=True) for key, value in vars(mesh).items() if isinstance(value, np.ndarray)}


# -- the checks -------------------------------------------------------------------------------

def check_config_covers_parameters(method) -> None:
    """config() has a key for every constructor parameter (and every forwarded option), but
    those a class declares as `resolution_parameters` (their effect is in the resolved fields;
    `check_rebuilt_from_config_predicts_the_same` holds them to that)."""
    config = method.config()
    assert isinstance(config, dict), f"{method.name}: config() returned {type(config).__name__}, not a dict"
    missing = sorted(accepted_options(type(method)) - set(config) - set(getattr(method, "resolution_parameters", ())))
    assert not missing, f"{method.name}: config() leaves out the parameter(s) {missing}"


def check_rebuilt_from_config_predicts_the_same(method, mesh: Mesh) -> None:
    """A method made from `config()` has the same config and predicts the same map, bit for bit."""
    rebuilt = rebuilt_from_config(method)
    assert rebuilt.config() == method.config(), (
        f"{method.name}: rebuilt from its config, config() differs: {rebuilt.config()} != {method.config()}")
    expected = method.predict(mesh)
    got = rebuilt.predict(mesh)
    assert np.array_equal(got, expected), (
        f"{method.name}: rebuilt from its config, the map differs by {relative_gap(got, expected):.3g} of its range "
        f"(an option that config() does not record?)")


def check_well_formed(method, mesh: Mesh) -> None:
    """predict gives (V,) finite float64, the same twice."""
    first = method.predict(mesh)
    assert isinstance(first, np.ndarray) and first.shape == (mesh.n_vertices,), (
        f"{method.name}: predict returned shape {np.shape(first)}, not ({mesh.n_vertices},)")
    assert first.dtype == np.float64 and np.isfinite(first).all(), f"{method.name}: not finite float64"
    assert np.array_equal(method.predict(mesh), first), f"{method.name}: two predictions of one mesh differ"


def check_input_not_mutated(method, mesh: Mesh) -> None:
    """predict leaves the mesh's positions, faces and cached arrays as they were."""
    for derived in ("face_areas", "vertex_normals", "vertex_gaussian_curvature"):
        getattr(mesh, derived)  # cached now, so that a write into it shows
    before = mesh_arrays(mesh)
    method.predict(mesh)
    after = mesh_arrays(mesh)
    changed = sorted(key for key, value in before.items() if not np.array_equal(after[key], value))
    assert not changed, f"{method.name}: predict changed the input mesh's {changed}"


def check_no_state_across_calls(method, mesh: Mesh, other: Mesh) -> None:
    """The map of `other` does not depend on what the method predicted before."""
    fresh = copy.deepcopy(method)
    method.predict(mesh)
    got, expected = method.predict(other), fresh.predict(other)
    assert np.array_equal(got, expected), (
        f"{method.name}: after predicting another mesh the map differs by {relative_gap(got, expected):.3g} "
        f"of its range (state kept across calls?)")


def check_pickle_round_trip(method, mesh: Mesh) -> None:
    """A pickled and unpickled method predicts the same map, before and after it was used."""
    expected = pickle.loads(pickle.dumps(method)).predict(mesh)
    assert np.array_equal(method.predict(mesh), expected), f"{method.name}: the unpickled method predicts otherwise"
    used = pickle.loads(pickle.dumps(method))
    assert np.array_equal(used.predict(mesh), expected), (
        f"{method.name}: pickled after a prediction, it predicts otherwise")


def check_vertex_permutation_equivariance(method, mesh: Mesh) -> None:
    """Permuting the vertices (and faces) permutes the map, within `permutation_tolerance` of its range;
    skipped for a method that declares `vertex_order_dependence`."""
    if method.vertex_order_dependence:
        raise CheckSkipped(f"{method.name} depends on the vertex order: {method.vertex_order_dependence}")
    moved, order = permuted(mesh)
    expected = method.predict(mesh)[order]
    gap = relative_gap(method.predict(moved), expected)
    assert gap <= method.permutation_tolerance, (
        f"{method.name}: with the vertices permuted the map moves by {gap:.3g} of its range "
        f"(tolerance {method.permutation_tolerance:g}); declare vertex_order_dependence if that is the method")


def check_declared_order_dependence(method, mesh: Mesh) -> None:
    """A method that declares `vertex_order_dependence` does change its map when the vertices
    are permuted (by more than `permutation_tolerance`): the declaration is not stale."""
    if not method.vertex_order_dependence:
        raise CheckSkipped(f"{method.name} declares no vertex-order dependence")
    moved, order = permuted(mesh)
    gap = relative_gap(method.predict(moved), method.predict(mesh)[order])
    assert gap > method.permutation_tolerance, (
        f"{method.name} declares it depends on the vertex order ({method.vertex_order_dependence}), yet the "
        f"permuted map moves by only {gap:.3g} of its range")


def check_declared_invariances(method, mesh: Mesh) -> None:
    """Every transformation in `invariances` leaves the normalised map unchanged within
    `invariance_tolerance`; skipped for a method that declares none."""
    declared = tuple(method.invariances)
    if not declared:
        raise CheckSkipped(f"{method.name} declares no invariance")
    unknown = sorted(set(declared) - set(INVARIANCES))
    assert not unknown, f"{method.name}: unknown invariance(s) {unknown}; known: {INVARIANCES}"
    expected = range_normalised(method.predict(mesh))
    for kind in declared:
        gap = relative_gap(range_normalised(method.predict(transformed(mesh, kind))), expected)
        assert gap <= method.invariance_tolerance, (
            f"{method.name} declares invariance to {kind}, but the normalised map moves by {gap:.3g} "
            f"(tolerance {method.invariance_tolerance:g})")


# -- all of them ------------------------------------------------------------------------------

def _well_formed_on_both(method, mesh: Mesh, other: Mesh) -> None:
    check_well_formed(method, mesh)
    check_well_formed(method, other)


# (name, check(method, mesh, other)) in the order `check_method` runs them
CHECKS: tuple[tuple[str, Callable], ...] = (
    ("config_covers_parameters", lambda m, mesh, other: check_config_covers_parameters(m)),
    ("input_not_mutated", lambda m, mesh, other: check_input_not_mutated(m, mesh)),
    ("well_formed", _well_formed_on_both),
    ("rebuilt_from_config_predicts_the_same", lambda m, mesh, other: check_rebuilt_from_config_predicts_the_same(
        m, mesh)),
    ("no_state_across_calls", lambda m, mesh, other: check_no_state_across_calls(m, mesh, other)),
    ("pickle_round_trip", lambda m, mesh, other: check_pickle_round_trip(m, mesh)),
    ("vertex_permutation_equivariance", lambda m, mesh, other: check_vertex_permutation_equivariance(m, mesh)),
    ("declared_order_dependence", lambda m, mesh, other: check_declared_order_dependence(m, mesh)),
    ("declared_invariances", lambda m, mesh, other: check_declared_invariances(m, mesh)),
)


def _ready(method):
    """A method object ready to predict: `method` itself, or the method a name or plugin
    reference makes, fitted on `tiny_train_set` when it is learned."""
    return fitted_method(method) if isinstance(method, str) else method


def check_method(method, *, mesh: Mesh | None = None, other: Mesh | None = None) -> dict[str, str]:
    """Run every check of `CHECKS` on `method` (a method object, fitted when learned, or a
    registered name or ``package.module:Class`` reference, fitted here on `tiny_train_set`).

    Returns {check: "passed" | "skipped: <reason>"}; raises `MethodCheckError` naming the method,
    the check and what broke at the first failure. Each check gets its own deep copy of the
    method, so one cannot leak into the next."""
    ready = _ready(method)
    mesh, other = mesh if mesh is not None else check_mesh(), other if other is not None else other_mesh()
    outcome: dict[str, str] = {}
    for name, check in CHECKS:
        try:
            check(copy.deepcopy(ready), mesh, other)
        except CheckSkipped as skipped:
            outcome[name] = f"skipped: {skipped}"
        except AssertionError as failure:
            raise MethodCheckError(f"{getattr(ready, 'name', type(ready).__name__)}: check {name} failed: "
                                   f"{failure}") from None
        else:
            outcome[name] = "passed"
    return outcome


def pytest_cases(method_factory: Callable[[], object]) -> list:
    """``@pytest.mark.parametrize("case", pytest_cases(make))`` over every check: each case is a
    callable that runs one check on a fresh `method_factory()` and turns `CheckSkipped` into a
    pytest skip (pytest is imported only here)."""
    import pytest

    def case(check: Callable) -> Callable[[], None]:
        def run() -> None:
            try:
                check(_ready(method_factory()), check_mesh(), other_mesh())
            except CheckSkipped as skipped:
                pytest.skip(str(skipped))

        return run

    return [pytest.param(case(check), id=name) for name, check in CHECKS]
