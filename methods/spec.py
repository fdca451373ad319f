"""`MethodSpec`: one line of the method registry (`methods.registry`), for a built-in method or a
plugin (`methods.plugins`)."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class MethodSpec:
    name: str
    target: str  # "package.module:ClassName"
    description: str
    learned: bool = False
    in_all: bool = True  # part of `--methods all`
    loss: str | None = None  # learned methods: the training target, "region" (heat map) or "bce" (GT vertices)
    architecture: str | None = None  # learned methods: the network, schellingformer | pointnet2 | dgcnn | meshcnn
    floor: str | None = None  # "chance" (random) or "prior" (a shape-agnostic prior every method must beat)
    source: str = "built-in"  # or "plugin: <distribution> <version>" or "module <module>" (methods.plugins)
