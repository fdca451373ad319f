"""`LearnedMethod`: the registry's learned methods on top of the shared trainer."""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch

from geometry.mesh import Mesh
from methods.learning.checkpoints import atomic_save
from methods.learning.config import config_from_dict, pick_device, resolve_config, torch_threads
from methods.learning.loop import ValidationScore, train_model
from methods.learning.network import build_model, predict_mesh


class LearnedMethod:
    """Shared implementation of the registry's learned methods (see `methods.base.Method`).

    The parameters are `LearnConfig`'s fields (a dataclass, validated once by `resolve_config`).
    Declarations checked by the contract checks (`methods.base.ClassicalMethod` lists them):
    the network sees the points centred on the bounding box and scaled to the unit sphere, so
    translation and uniform scale leave the map unchanged; rotation does not (no rotation
    augmentation, `aug_rotation="none"`), and farthest-point sampling makes it depend on the order
    of the points.
    """

    name: ClassVar[str] = ""
    needs_training: ClassVar[bool] = True
    model_kind: ClassVar[str] = ""  # the spec's architecture
    loss_kind: ClassVar[str] = ""  # the spec's loss
    invariances: ClassVar[tuple[str, ...]] = ("translation", "scale")
    vertex_order_dependence: ClassVar[str] = ("farthest-point sampling (of the input above max_points, and of "
                                              "PointNet++'s and SchellingFormer's levels) starts at the fixed "
                                              "index fps_start of the vertex or face order")
    invariance_tolerance: ClassVar[float] = 1e-9
    permutation_tolerance: ClassVar[float] = 1e-9
    # constructor parameters that only steer how the config is resolved: their whole effect is in
    # the resolved fields config() returns (a method rebuilt from config() alone is the same method)
    resolution_parameters: ClassVar[tuple[str, ...]] = ("calibration",)

    network_target: ClassVar[str | None] = None  # a plugin's own network, "module:callable" (LearnConfig.network)

    def __init_subclass__(cls, *, registered: str | None = None, inputs: str | None = None, loss: str | None = None,
                          network=None, **kwargs) -> None:
        """``class DGCNN(LearnedMethod, registered="dgcnn")``: the name, network and loss come from
        that name's `methods.registry.MethodSpec`, the one place they are written.

        A plugin's own network: ``class Mine(LearnedMethod, inputs="dgcnn", loss="bce",
        network=build)``, where `build(in_channels, cfg) -> torch.nn.Module` is importable at
        module level and its module maps a batch of the `inputs` network's inputs (``batch["x"]``
        (N, in_channels) per point, ``batch["offsets"][0]`` (B + 1,) each mesh's first point)
        to (N,) logits; the loss, budget, augmentation, tuning split, checkpoint rule,
        validation views, resume, DDP and `--device` are the shared trainer's."""
        super().__init_subclass__(**kwargs)
        if network is not None:
            from methods.learning.network import NETWORK_INPUTS

            if inputs not in NETWORK_INPUTS or loss not in ("region", "bce"):
                raise TypeError(f"{cls.__name__}: give inputs= one of {', '.join(NETWORK_INPUTS)} and loss= "
                                f"'region' or 'bce' with network=")
            target = f"{network.__module__}:{network.__qualname__}"
            if "<" in target:
                raise TypeError(f"{cls.__name__}: network={target} must be importable at module level")
            cls.model_kind, cls.loss_kind, cls.network_target = inputs, loss, target
            cls.name = cls.name or f"{cls.__module__}:{cls.__qualname__}"
            return
        if registered is None:
            return
        from methods.registry import get_spec

        spec = get_spec(registered)
        if not spec.learned or spec.architecture is None or spec.loss is None:
            raise TypeError(f"{cls.__name__}: {registered!r} is not registered as a learned method with an "
                            f"architecture and a loss")
        cls.name, cls.model_kind, cls.loss_kind = spec.name, spec.architecture, spec.loss

    def __init__(self, *, profile: str = "quick", device: str = "auto", seed: int = 0, loss: str | None = None,
                 calibration: dict | None = None, **overrides) -> None:
        """`loss` replaces the method's own loss (an ablation, e.g. SchellingFormer on the BCE
        target of the plain baselines); `calibration` the built-in loss options
        (`resolve_config`; {} resolves from the profile alone, as `bench calibrate`'s cells do);
        any other keyword is a `LearnConfig` field."""
        if "network" in overrides:
            raise TypeError(f"{self.name}: 'network' is set by a learned plugin's class (network=...), not as an "
                            f"option")
        if self.network_target is not None:
            overrides = {"network": self.network_target, **overrides}
        self._cfg = resolve_config(self.model_kind, loss or self.loss_kind, profile, calibration, device=device,
                                   seed=seed, **overrides)
        self._model: torch.nn.Module | None = None
        self.training_summary: dict | None = None

    def config(self) -> dict[str, Any]:
        return {"method": self.name, **self._cfg.to_dict()}

    @classmethod
    def option_defaults(cls) -> dict[str, Any]:
        """The LearnConfig fields a caller may set, with their defaults (for option checks)."""
        from dataclasses import MISSING, fields

        from methods.learning.config import LearnConfig

        return {f.name: (None if f.default is MISSING else f.default) for f in fields(LearnConfig)
                if f.name not in ("model", "loss", "profile", "network")}

    def fit(self, train: Sequence, *, seed: int, workdir: Path | None = None, validation: Sequence = (),
            val_score: ValidationScore | None = None) -> None:
        """Train on `train`; `validation` selects the checkpoint and drives the schedule, scored
        by `val_score` (saliency maps of the validation meshes -> higher is better) when given."""
        self._cfg = replace(self._cfg, seed=int(seed))
        self._model, self.training_summary = train_model(self._cfg, train, validation, workdir, name=self.name,
                                                         val_score=val_score)

    def predict(self, mesh: Mesh) -> np.ndarray:
        if self._model is None:
            raise RuntimeError(f"{self.name}: call fit() or load() before predict()")
        with torch_threads(self._cfg.num_threads):
            return predict_mesh(self._cfg, self._model, mesh)

    def weights(self) -> dict[str, torch.Tensor]:
        """The fitted network's state dict, on the CPU."""
        if self._model is None:
            raise RuntimeError(f"{self.name}: no weights, call fit() or load() first")
        return {k: v.detach().cpu() for k, v in self._model.state_dict().items()}

    def load_weights(self, state: dict[str, torch.Tensor]) -> None:
        """Build the network this method's config describes and load `state` (`weights()`) into it."""
        model = build_model(self._cfg)
        model.load_state_dict(state)
        self._model = model.to(pick_device(self._cfg.device)).eval()

    def save(self, path) -> None:
        if self._model is None:
            raise RuntimeError(f"{self.name}: nothing to save, call fit() first")
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_save({"method": self.name, "config": self._cfg.to_dict(), "model": self.weights()}, path)

    @classmethod
    def load(cls, path, *, device: str = "auto") -> LearnedMethod:
        """A ready-to-predict method from `save()`'s file or a trainer checkpoint (best.pt / last.pt)."""
        ck = torch.load(Path(path), map_location="cpu", weights_only=True)
        cfg = replace(config_from_dict(ck["config"]), device=device)
        if cfg.model != cls.model_kind or cfg.network != cls.network_target:
            raise ValueError(f"{path} holds a {cfg.network or cfg.model}/{cfg.loss} model, not {cls.name}")
        method = cls.__new__(cls)
        method._cfg = cfg
        method.training_summary = None
        method.load_weights(ck["model"])
        return method

    def __repr__(self) -> str:
        return f"{type(self).__name__}(profile={self._cfg.profile!r})"
