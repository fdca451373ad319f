"""run.json as types: `RunRecord` and its `UnitRecord`s, read by `bench.store.RunStore.read_run`.

run.json stays plain JSON (docs/protocol.md section 5); these classes are how code reads it, so
that a field's name, type and default live in one place instead of in `.get(...)` chains.

- ``schema_version``: `SCHEMA_VERSION`, stamped by every write of the store. A folder written
  before the field existed reads as version 0; its fields are the same.
- Fields this code does not know (a newer suite's, or a tool's) are kept in ``extra`` and
  written back by `RunRecord.to_dict`, so reading and rewriting a record never drops them.
- The deep sections (``config``, ``split``, ``provenance``, a unit's ``training``) stay dicts:
  their own owners (`bench.config.RunConfig`, the trainer's summary) define them.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

SCHEMA_VERSION = 1


@dataclass(frozen=True)
class UnitRecord:
    """One finished unit (a method at a seed) as run.json records it.

    Attributes:
        method: the method's name, options included (``schellingformer[width=0.22]``).
        seed: the training seed (0 for classical methods; None when a record lacks it).
        extraction: the chosen ``top_percent`` and ``min_separation`` on the tuning split, with
            the grid's extensions; ``given_points`` for a unit scored from given points.
        times: seconds per stage (``fit_s``, ``predict_s``, ...).
        method_config: the resolved options the method ran with.
        geodesic_backends_used: the geodesic backends its evaluation used.
        training: a learned unit's training summary (steps, stop reason, gradients, capacity,
            validation), None for classical units.
        extra: fields this code does not know, kept.
    """

    method: str
    seed: int | None
    extraction: dict = field(default_factory=dict)
    times: dict = field(default_factory=dict)
    method_config: dict = field(default_factory=dict)
    geodesic_backends_used: list = field(default_factory=list)
    training: dict | None = None
    extra: dict = field(default_factory=dict)

    @classmethod
    def from_dict(cls, raw: dict) -> UnitRecord:
        known = {"method", "seed", "extraction", "times", "method_config", "geodesic_backends_used", "training"}
        seed = raw.get("seed")
        return cls(method=str(raw.get("method", "")), seed=None if seed is None else int(seed),
                   extraction=dict(raw.get("extraction") or {}), times=dict(raw.get("times") or {}),
                   method_config=dict(raw.get("method_config") or {}),
                   geodesic_backends_used=list(raw.get("geodesic_backends_used") or []),
                   training=raw.get("training"), extra={k: v for k, v in raw.items() if k not in known})

    def to_dict(self) -> dict:
        out: dict[str, Any] = {"method": self.method, "seed": self.seed, "extraction": self.extraction,
                               "times": self.times, "method_config": self.method_config,
                               "geodesic_backends_used": self.geodesic_backends_used}
        if self.training is not None:
            out["training"] = self.training
        return {**out, **self.extra}

    @property
    def top_percent(self) -> float | None:
        """The chosen t (percent of vertices kept as candidates), None for given points."""
        value = self.extraction.get("top_percent")
        return None if value is None else float(value)

    @property
    def min_separation(self) -> float | None:
        """The chosen d (times the normaliser), None for given points."""
        value = self.extraction.get("min_separation")
        return None if value is None else float(value)


@dataclass(frozen=True)
class RunRecord:
    """run.json of a run folder.

    Attributes:
        schema_version: the record's `SCHEMA_VERSION` (0: written before it was recorded).
        status: "running" or "finished" (None when absent).
        config: the resolved run config (`bench.config.RunConfig.as_dict`): dataset, methods,
            seeds, split, ``eval``, calibration.
        split: the split's record (sizes, seeds, tuning ids).
        units: {unit name: `UnitRecord`} of the finished units.
        unit_order: the units in the order the run lists them.
        provenance: git commit and dirty flag, package versions, float kernels, command line,
            start time (and ``resumed_from``).
        history: one entry per command that wrote the folder, oldest first; None for a folder
            written before it was recorded.
        stage_seconds: seconds per stage of the last command.
        jobs: worker processes of the last command.
        robustness: `bench robustness`'s section (perturbations, seed, stage seconds), None when
            not run.
        extra: fields this code does not know (``rescores``, ``rescored``, a newer suite's), kept.
    """

    schema_version: int = SCHEMA_VERSION
    status: str | None = None
    config: dict = field(default_factory=dict)
    split: dict = field(default_factory=dict)
    units: dict[str, UnitRecord] = field(default_factory=dict)
    unit_order: list[str] = field(default_factory=list)
    provenance: dict = field(default_factory=dict)
    history: list[dict] | None = None
    stage_seconds: dict = field(default_factory=dict)
    jobs: int | None = None
    robustness: dict | None = None
    extra: dict = field(default_factory=dict)

    _KNOWN = ("schema_version", "status", "config", "split", "units", "unit_order", "provenance", "history",
              "stage_seconds", "jobs", "robustness")

    @classmethod
    def from_dict(cls, raw: dict) -> RunRecord:
        """The record of a parsed run.json (any schema version; unknown fields kept in `extra`)."""
        units = {name: unit for name, unit in (raw.get("units") or {}).items() if isinstance(unit, dict)}
        return cls(schema_version=int(raw.get("schema_version") or 0), status=raw.get("status"),
                   config=dict(raw.get("config") or {}), split=dict(raw.get("split") or {}),
                   units={name: UnitRecord.from_dict(unit) for name, unit in units.items()},
                   unit_order=list(raw.get("unit_order") or []), provenance=dict(raw.get("provenance") or {}),
                   history=list(raw["history"]) if raw.get("history") is not None else None,
                   stage_seconds=dict(raw.get("stage_seconds") or {}), jobs=raw.get("jobs"),
                   robustness=raw.get("robustness"), extra={k: v for k, v in raw.items() if k not in cls._KNOWN})

    def to_dict(self) -> dict:
        """The JSON form: every field given, the unknown ones included (absent optional sections
        left out, as the writers leave them)."""
        out: dict[str, Any] = {"schema_version": self.schema_version, "status": self.status, "config": self.config,
                               "split": self.split, "units": {n: u.to_dict() for n, u in self.units.items()},
                               "unit_order": self.unit_order, "provenance": self.provenance}
        optional = {"history": self.history, "stage_seconds": self.stage_seconds or None, "jobs": self.jobs,
                    "robustness": self.robustness}
        out.update({k: v for k, v in optional.items() if v is not None})
        return {**out, **self.extra}

    def ordered_units(self) -> list[tuple[str, UnitRecord]]:
        """(name, record) of every finished unit: those of `unit_order` first, in its order, then
        any others in the record's order."""
        names = [u for u in dict.fromkeys([*self.unit_order, *self.units]) if u in self.units]
        return [(name, self.units[name]) for name in names]

    @property
    def dataset(self) -> str | None:
        """The configured dataset's name (options included), None when unrecorded."""
        value = self.config.get("dataset")
        return None if value is None else str(value)

    @property
    def methods(self) -> list[str]:
        """The configured methods, in the run's order."""
        return list(self.config.get("methods") or [])

    @property
    def eval_config(self) -> dict:
        """The metric's recorded settings (config ``eval``)."""
        return dict(self.config.get("eval") or {})

    @property
    def float_kernels(self) -> dict | None:
        """The provenance's float kernels (`bench.provenance.float_kernels`), None when unrecorded."""
        return self.provenance.get("float_kernels")
