"""The store a harness may lend a method for its costly intermediate arrays, and content keys.

A method that declares `memoises = True` accepts ``predict(mesh, memo=...)``: `memo` is any
object with ``get_or_compute(key, compute)`` (a JSON-able dict key, a function returning a dict
of arrays; `bench.cache.GeometryCache` is one). The method keys what it stores by the content
of its inputs (`array_digest`) and by the source of the code that computes it
(`source_digest`), so that an entry is reused wherever the same numbers would be computed
again (another mesh with the same intermediate input, another option set that shares the
stage, a later run) and never where they would differ. Without a memo the method computes
everything itself, and the maps are the same.
"""
from __future__ import annotations

import hashlib
import inspect
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Protocol

import numpy as np


class Memo(Protocol):
    """What `predict(mesh, memo=...)` needs from a store."""

    def get_or_compute(self, key: dict, compute: Callable[[], dict]) -> dict:
        """The arrays stored under `key`, computing (and storing) them on a miss."""


def array_digest(*arrays: np.ndarray) -> str:
    """SHA-256 over the dtype, shape and bytes of each array, in order."""
    digest = hashlib.sha256()
    for array in arrays:
        array = np.ascontiguousarray(array)
        digest.update(f"{array.dtype.str}{array.shape}".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()


_SOURCES: dict[str, str] = {}


def source_digest(module: ModuleType) -> str:
    """SHA-256 of a module's source file (read once per process)."""
    if module.__name__ not in _SOURCES:
        path = inspect.getsourcefile(module)
        assert path is not None  # a module of the suite is a .py file
        _SOURCES[module.__name__] = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    return _SOURCES[module.__name__]
