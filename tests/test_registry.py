"""The registry: names, lookup, listing without torch. The contracts every registered method
must meet are generated in tests/test_method_contracts.py."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from methods.registry import REGISTRY, UnknownMethodError, get_spec, resolve_method_list
from tests.conftest import REPO, icosphere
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
                                          "schellingformer-bce", "pointnet2", "dgcnn", "pointnet2-sphm", "dgcnn-sphm"]
    hidden = [name for name, spec in REGISTRY.items() if not spec.in_all]
    assert not set(hidden) & set(resolve_method_list("all"))


def test_listing_and_classical_run_do_not_import_torch():
    code = ("import sys; from bench.cli import main; main(['ls']);"
            "from methods.registry import create_method;"
            "[create_method(n) for n in ('random', 'curvature')];"
            "assert 'torch' not in sys.modules, 'torch imported'")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    for name in ALL:
        assert name in out.stdout
