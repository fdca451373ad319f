"""The contract checks of tests/method_checks.py, generated for every registered method, and
shown to fail on deliberately broken methods (tests/broken_methods.py).

A method gets every check by its registry line alone. Learned methods run the `tiny` profile,
each fitted once per module on three 162-vertex icospheres; the check meshes are a 642-vertex
noisy ellipsoid (no symmetry, so a permutation or a rotation cannot hide behind one) and a
second one with other noise. Tolerances: see tests/method_checks.py.
"""
from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from geometry.mesh import Mesh
from methods.base import Method
from methods.registry import REGISTRY, MethodSpec, create_method, get_spec, method_names
from tests import method_checks as checks
from tests.broken_methods import BROKEN
from tests.meshes import noisy_ellipsoid, torus

ALL = method_names(include_hidden=True)
pytestmark = pytest.mark.usefixtures("one_thread")  # as the harness's workers run


def check_mesh() -> Mesh:
    mesh = noisy_ellipsoid(3, seed=1)
    return Mesh(mesh.vertices, mesh.faces, name="ellipsoid")


def other_mesh() -> Mesh:
    mesh = noisy_ellipsoid(3, seed=2)
    return Mesh(mesh.vertices, mesh.faces, name="ellipsoid2")


@pytest.fixture(scope="module")
def fitted_once() -> dict:
    """name -> the method fitted with seed 0, made on first use."""
    return {}


@pytest.fixture(params=ALL)
def method(request, fitted_once):
    """A copy of the fitted registered method, so that one check cannot leak into another."""
    name = request.param
    if name not in fitted_once:
        fitted_once[name] = checks.fitted_method(name, seed=0)
    return copy.deepcopy(fitted_once[name])


# -- generated: every check on every registered method ------------------------------------------

def test_registered_under_its_name(method):
    assert isinstance(method, Method)
    assert get_spec(method.name).target == f"{type(method).__module__}:{type(method).__name__}"


def test_config_covers_every_parameter(method):
    checks.check_config_covers_parameters(method)


def test_rebuilt_from_config_predicts_the_same(method):
    checks.check_rebuilt_from_config_predicts_the_same(method, check_mesh())


def test_well_formed_and_repeatable(method):
    for mesh in (check_mesh(), torus(sections=24, rings=12)):
        checks.check_well_formed(method, mesh)


def test_input_mesh_is_not_mutated(method):
    checks.check_input_not_mutated(method, check_mesh())


def test_no_state_kept_across_calls(method):
    checks.check_no_state_across_calls(method, check_mesh(), other_mesh())


def test_pickle_round_trip(method):
    checks.check_pickle_round_trip(method, check_mesh())


def test_constructed_method_pickles(method):
    options = {"profile": "tiny", "device": "cpu"} if method.needs_training else {}
    constructed = create_method(method.name, **options)
    assert pickle.loads(pickle.dumps(constructed)).config() == constructed.config()


def test_vertex_permutation_equivariance(method):
    checks.check_vertex_permutation_equivariance(method, check_mesh())


def test_declared_vertex_order_dependence_is_real(method):
    checks.check_declared_order_dependence(method, check_mesh())


def test_declared_invariances_hold(method):
    checks.check_declared_invariances(method, check_mesh())


@pytest.mark.parametrize("name", ALL)
def test_deterministic_under_seed(name):
    mesh = torus(sections=24, rings=12)
    np.testing.assert_array_equal(checks.fitted_method(name, seed=3).predict(mesh),
                                  checks.fitted_method(name, seed=3).predict(mesh))


# -- the checks catch broken methods ---------------------------------------------------------

@pytest.fixture
def register_broken(monkeypatch):
    """Register one of tests/broken_methods.py for this test; returns it constructed."""
    def register(name: str, **options):
        cls = BROKEN[name]
        monkeypatch.setitem(REGISTRY, name, MethodSpec(name, f"{cls.__module__}:{cls.__name__}", cls.__doc__))
        return create_method(name, **options)

    return register


def test_a_method_that_mutates_its_input_fails(register_broken):
    with pytest.raises(AssertionError, match=r"changed the input mesh's \['vertices'\]"):
        checks.check_input_not_mutated(register_broken("broken-mutates-input"), check_mesh())


def test_a_method_that_keeps_state_across_calls_fails(register_broken):
    with pytest.raises(AssertionError, match="state kept across calls"):
        checks.check_no_state_across_calls(register_broken("broken-keeps-state"), check_mesh(), other_mesh())
    with pytest.raises(AssertionError, match="vertices permuted"):
        checks.check_vertex_permutation_equivariance(register_broken("broken-keeps-state"), check_mesh())


def test_a_method_whose_config_ignores_an_option_fails(register_broken):
    method = register_broken("broken-forgets-option", power=3.0)
    with pytest.raises(AssertionError, match=r"leaves out the parameter\(s\) \['power'\]"):
        checks.check_config_covers_parameters(method)
    with pytest.raises(AssertionError, match="rebuilt from its config, the map differs"):
        checks.check_rebuilt_from_config_predicts_the_same(method, check_mesh())


def test_a_false_invariance_claim_fails(register_broken):
    with pytest.raises(AssertionError, match="declares invariance to rigid"):
        checks.check_declared_invariances(register_broken("broken-claims-rigid"), check_mesh())


def test_a_stale_order_dependence_claim_fails(register_broken):
    with pytest.raises(AssertionError, match="declares it depends on the vertex order"):
        checks.check_declared_order_dependence(register_broken("broken-claims-order"), check_mesh())


def test_the_broken_methods_pass_the_other_checks(register_broken):
    """Each broken method fails only for its bug: the checks above fail for the right reason."""
    mesh = check_mesh()
    checks.check_config_covers_parameters(register_broken("broken-mutates-input"))
    checks.check_input_not_mutated(register_broken("broken-keeps-state"), mesh)
    checks.check_input_not_mutated(register_broken("broken-forgets-option", power=3.0), mesh)
    checks.check_vertex_permutation_equivariance(register_broken("broken-forgets-option", power=3.0), mesh)
    checks.check_vertex_permutation_equivariance(register_broken("broken-claims-rigid"), mesh)


# -- the toolkit an outside method uses: methods.checks.check_method ------------------------------

def test_check_method_passes_a_registered_method_and_says_what_it_skipped():
    from methods.checks import CHECKS, check_method

    outcome = check_method("curvature")
    assert list(outcome) == [name for name, _ in CHECKS]
    assert outcome["declared_order_dependence"].startswith("skipped: curvature declares no vertex-order")
    assert all(v == "passed" for k, v in outcome.items() if k != "declared_order_dependence")


@pytest.mark.parametrize("broken, options, check, message", [
    ("broken-mutates-input", {}, "input_not_mutated", "changed the input mesh's"),
    ("broken-keeps-state", {}, "no_state_across_calls", "state kept across calls"),
    ("broken-forgets-option", {"power": 3.0}, "config_covers_parameters", "leaves out the parameter"),
    ("broken-claims-rigid", {}, "declared_invariances", "declares invariance to rigid"),
    ("broken-claims-order", {}, "declared_order_dependence", "declares it depends on the vertex order"),
])
def test_check_method_names_the_property_a_broken_method_breaks(register_broken, broken, options, check, message):
    from methods.checks import MethodCheckError, check_method

    with pytest.raises(MethodCheckError, match=rf"^{broken}: check {check} failed: .*{message}"):
        check_method(register_broken(broken, **options))
