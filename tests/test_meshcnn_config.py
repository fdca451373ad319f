"""MeshCNN's LearnConfig fields: their checks, their profiles, and configs of the other networks
recorded before the fields existed (a checkpoint still resumes, a calibration cell keeps its key)."""
from __future__ import annotations

import pytest

pytest.importorskip("torch")

from bench.calibrate import config_key  # noqa: E402
from methods.learning.checkpoints import incompatible_fields  # noqa: E402
from methods.learning.config import MESHCNN_FIELDS, LearnConfig, resolve_config  # noqa: E402
from methods.learning.network import build_model  # noqa: E402


@pytest.mark.parametrize("field, value, message", [
    ("meshcnn_pool", (0.5, 0.6, 0.2), "must decrease"),
    ("meshcnn_pool", (0.8, 0.6), "one fraction per pool level"),
    ("meshcnn_pool", (1.2, 0.6, 0.2), "must decrease within"),
    ("meshcnn_edges", 2, "at least 3"),
    ("meshcnn_blocks", -1, "at least 0"),
])
def test_out_of_domain_fields_are_refused_by_name(field, value, message):
    with pytest.raises(ValueError, match=message):
        resolve_config("meshcnn", "bce", "quick", **{field: value})


def test_profiles_set_the_network_size():
    widths = {p: build_model(resolve_config("meshcnn", "bce", p)).down[0].first.linear.out_features
              for p in ("paper", "quick", "tiny")}
    assert widths == {"paper": 32, "quick": 16, "tiny": 8}
    assert resolve_config("meshcnn", "bce", "paper").meshcnn_blocks == 3
    assert resolve_config("meshcnn", "region", "tiny").meshcnn_edges == 300


def test_configs_recorded_before_the_meshcnn_fields_still_match():
    assert all(LearnConfig().to_dict()[k] == v for k, v in MESHCNN_FIELDS.items())
    cfg = resolve_config("dgcnn", "bce", "quick")
    recorded = {k: v for k, v in cfg.to_dict().items() if k not in MESHCNN_FIELDS}
    assert incompatible_fields(recorded, cfg) == []
    assert config_key(recorded) == config_key(cfg.to_dict())
    meshcnn = resolve_config("meshcnn", "bce", "quick")
    assert config_key(meshcnn.to_dict()) != config_key({**meshcnn.to_dict(), "meshcnn_edges": 1000})
