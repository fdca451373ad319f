"""Typed run configuration, written next to the results.

Method profiles ("tiny", "quick", "paper") are named overrides inside each learned method's
own config (see methods/learning); the run records the profile name and each method's
resolved config in run.json.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

from bench.mesh_evaluator import EvalParams
from shapes.catalog import DEFAULT_SYNTHETIC, recorded_dataset


@dataclass(frozen=True)
class RunConfig:
    methods: tuple[str, ...]
    dataset: str = DEFAULT_SYNTHETIC
    data_root: str | None = None
    n_shapes: int = 400  # synthetic only
    data_seed: int = 0  # synthetic generator seed
    split_seed: int = 0
    # [suite choice] share of train carved (stratified, seeded by split_seed) as the tuning split:
    # 48 of 336 meshes on the synthetic default (stratified rounding per category; 52 of 340 on v1)
    tuning_fraction: float = 0.15
    seeds: tuple[int, ...] = (0,)
    profile: str = "quick"
    device: str = "auto"
    limit: int | None = None  # at most this many meshes per split (category-balanced), for smoke runs
    method_options: dict = field(default_factory=dict)  # {method: {option: value}}
    # `bench calibrate`'s choice in use ({"file", "sha256", "dataset", "steps", "chosen": {loss: options},
    # "choice": "per-loss" | "per-network", "chosen_per_method": {method: options}}), None: the
    # built-in `methods.learning.config.CALIBRATED`
    calibration: dict | None = None
    eval: EvalParams = field(default_factory=EvalParams)

    def calibrated_options(self, name: str, loss: str) -> dict:
        """The options this run's calibration gives the learned method `name` of `loss`: its
        loss's shared cell, or with the per-network choice its own best cell (the loss's cell
        for a network the calibration did not train); {} without a calibration file."""
        if not self.calibration:
            return {}
        if self.calibration.get("choice") == "per-network":
            own = self.calibration.get("chosen_per_method", {}).get(name)
            if own is not None:
                return dict(own)
        return dict(self.calibration.get("chosen", {}).get(loss, {}))

    def as_dict(self) -> dict:
        out = asdict(self)
        out["methods"] = list(self.methods)
        out["seeds"] = list(self.seeds)
        return out

    @classmethod
    def from_dict(cls, data: dict) -> RunConfig:
        known = {f.name for f in fields(cls)}
        values = {k: v for k, v in data.items() if k in known}
        values["methods"] = tuple(values["methods"])
        values["dataset"] = recorded_dataset(values.get("dataset", "synthetic"))
        values["seeds"] = tuple(values.get("seeds", (0,)))
        ev = dict(values.get("eval", {}))
        ev.setdefault("extend_grid", False)  # folders written before the grid-edge rule tuned on the grid as given
        for key, value in ev.items():
            if isinstance(value, list):  # JSON gives lists; EvalParams holds tuples
                ev[key] = tuple(value)
        values["eval"] = EvalParams(**ev)
        return cls(**values)

    def comparable(self) -> dict:
        """The part of the config that must match for a run folder to be resumed.

        The method list may grow (new units are added), so it is left out; everything that
        changes a number is in.
        """
        data = self.as_dict()
        data.pop("methods")
        data.pop("seeds")
        if data.get("calibration"):  # the same file moved elsewhere is the same calibration
            data["calibration"] = {k: v for k, v in data["calibration"].items() if k != "file"}
        return data


def flatten_dict(data: dict, prefix: str = "") -> dict:
    """Nested dict -> {"a.b.c": value}; empty dicts stay as values."""
    out = {}
    for key, value in data.items():
        if isinstance(value, dict) and value:
            out.update(flatten_dict(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out
