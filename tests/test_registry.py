"""The registry: names, lookup, listing without torch. The contracts every registered method
must meet are generated in tests/test_method_contracts.py."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from methods.registry import REGISTRY, UnknownMethodError, get_spec, resolve_method_list
from tests.meshes import REPO, icosphere
from tests.method_checks import fitted_method

ALL = sorted(REGISTRY)


def test_random_depends_on_seed():
    mesh = icosphere(2)
    assert not np.array_equal(fitted_method("random", 0).predict(mesh), fitted_method("random", 1).predict(mesh))


def test_unknown_method_suggests_near_match():
    with pytest.raises(UnknownMethodError, match="did you mean curvature"):
        get_spec("curvatur")
    with pytest.raises(UnknownMethodError):
        resolve_method_list("random,nope")


def test_all_expands_to_the_finished_methods_in_table_order():
    assert resolve_method_list("all") == ["random", "centroid", "agd", "curvature", "msg", "sp", "schellingformer",
                                          "schellingformer-bce", "pointnet2", "dgcnn", "pointnet2-sphm", "dgcnn-sphm",
                                          "meshcnn", "meshcnn-sphm"]
    hidden = [name for name, spec in REGISTRY.items() if not spec.in_all]
    assert not set(hidden) & set(resolve_method_list("all"))


def test_the_capacity_group_resizes_each_network_to_the_others_size():
    """`--methods capacity`: the plain networks and the resized ones, whose parameter counts at
    the quick profile are those CAPACITY_METHODS states (within 2% of the other network's)."""
    pytest.importorskip("torch")
    from methods.learning.capacity import parameter_count
    from methods.learning.network import build_model
    from methods.registry import CAPACITY_METHODS, create_method

    names = resolve_method_list("capacity")
    assert names[:8] == ["schellingformer", "schellingformer-bce", "pointnet2", "dgcnn", "pointnet2-sphm",
                         "dgcnn-sphm", "meshcnn", "meshcnn-sphm"] and tuple(names[8:]) == CAPACITY_METHODS
    assert resolve_method_list("all,capacity") == resolve_method_list("all") + list(CAPACITY_METHODS)

    def count(name):
        return parameter_count(build_model(create_method(name, profile="quick")._cfg))

    sizes = {name: count(name) for name in ("schellingformer-bce", "pointnet2", "dgcnn", *CAPACITY_METHODS)}
    assert sizes["schellingformer-bce"] == 1_223_145 and sizes["pointnet2"] == 243_201 and sizes["dgcnn"] == 155_713
    assert abs(sizes["schellingformer-bce[width=0.22]"] / sizes["pointnet2"] - 1) < 0.02
    for widened in ("pointnet2[width=1.13]", "dgcnn[width=1.6,dgcnn_emb=512]"):
        assert abs(sizes[widened] / sizes["schellingformer-bce"] - 1) < 0.02


def test_listing_and_classical_run_do_not_import_torch():
    code = ("import sys; from bench.cli import main; main(['ls']);"
            "from methods.registry import create_method;"
            "[create_method(n) for n in ('random', 'curvature')];"
            "assert 'torch' not in sys.modules, 'torch imported'")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    for name in ALL:
        assert name in out.stdout


def test_each_learned_class_takes_its_name_network_and_loss_from_its_spec():
    from methods.learning.method import LearnedMethod
    from methods.registry import method_class

    for spec in REGISTRY.values():
        if spec.learned:
            cls = method_class(spec.name)
            assert (cls.name, cls.model_kind, cls.loss_kind) == (spec.name, spec.architecture, spec.loss)
    with pytest.raises(TypeError, match="'curvature' is not registered as a learned method"):
        type("NotLearned", (LearnedMethod,), {}, registered="curvature")
