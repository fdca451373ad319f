"""On-disk cache of per-mesh precomputed arrays.

An entry is one ``.npz`` file named by the SHA-256 of a canonical JSON key; the key holds
the operator name, its parameters, the mesh content hash where relevant, and
`CACHE_VERSION`, so a change in any of them is a miss. Files are written atomically
(temporary file + rename) and carry the key inside them: a file that fails to load or
whose stored key differs is treated as corrupt, deleted and recomputed.
"""
from __future__ import annotations

import hashlib
import io
import json
import os
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from bench.store import atomic_write_bytes

CACHE_VERSION = 1
DEFAULT_CACHE_DIR = Path(os.environ.get("SCHELLING_CACHE", Path.home() / ".cache" / "schelling-bench"))


class GeometryCache:
    """Content-addressed cache of dicts of numpy arrays."""

    def __init__(self, root: str | Path = DEFAULT_CACHE_DIR, *, enabled: bool = True) -> None:
        self.root = Path(root)
        self.enabled = enabled
        self.hits = 0
        self.misses = 0

    @staticmethod
    def canonical_key(key: dict) -> str:
        return json.dumps({"cache_version": CACHE_VERSION, **key}, sort_keys=True, default=str)

    def path_for(self, key: dict) -> Path:
        digest = hashlib.sha256(self.canonical_key(key).encode()).hexdigest()
        return self.root / digest[:2] / f"{digest}.npz"

    def _read(self, path: Path, key_text: str) -> dict | None:
        try:
            with np.load(path, allow_pickle=False) as data:
                if str(data["__key__"]) != key_text:
                    raise ValueError("stored key differs")
                return {name: data[name] for name in data.files if name != "__key__"}
        except FileNotFoundError:
            return None
        except Exception as exc:
            warnings.warn(f"{path}: corrupt cache entry ({exc}); recomputing", stacklevel=3)
            path.unlink(missing_ok=True)
            return None

    def get(self, key: dict) -> dict | None:
        """The arrays stored under `key`, or None (a miss; a corrupt entry is deleted and a miss)."""
        return self._read(self.path_for(key), self.canonical_key(key)) if self.enabled else None

    def put(self, key: dict, arrays: dict) -> Path | None:
        """Store `arrays` under `key` unless an entry is already there; returns the entry's path
        (None when the cache is disabled)."""
        if not self.enabled:
            return None
        path = self.path_for(key)
        if not path.exists():
            buffer = io.BytesIO()
            np.savez(buffer, __key__=np.array(self.canonical_key(key)), **arrays)
            atomic_write_bytes(path, buffer.getvalue())
        return path

    def get_or_compute(self, key: dict, compute: Callable[[], dict]) -> dict:
        """The arrays stored under `key`, computing and storing them on a miss."""
        if not self.enabled:
            return compute()
        key_text = self.canonical_key(key)
        path = self.path_for(key)
        hit = self._read(path, key_text)
        if hit is not None:
            self.hits += 1
            return hit
        self.misses += 1
        arrays = compute()
        buffer = io.BytesIO()
        np.savez(buffer, __key__=np.array(key_text), **arrays)
        atomic_write_bytes(path, buffer.getvalue())
        return arrays
