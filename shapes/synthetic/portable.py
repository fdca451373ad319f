"""Arithmetic of the synthetic generators that gives the same bits on every x86-64 CPU.

The generators make discrete decisions from floating-point values (a draw rejected or kept,
a triangle collapsed or not by the simplifier), so one unit in the last place can turn a mesh
into another one. Two sources of such noise depend on the CPU rather than on the inputs:

- numpy's float64 ``exp``, ``log``, ``arccos``, ``tanh``... have AVX-512 kernels that round
  differently from the C library used elsewhere (measured here on 200,000 normal draws: 9,287
  of numpy's ``exp`` values and 14,863 of its ``arccos`` values differ from ``math``'s);
- BLAS (``@``, ``np.dot``) picks its kernel, hence its order of summation, by CPU.

The functions here avoid both: transcendental functions go through the C library one value
at a time (``math``; about 0.1 us per value), and products of rows of 3-vectors are written
as three elementwise multiply-adds in a fixed order, which IEEE 754 rounds identically
everywhere. Elementwise ``+ - * /``, ``sqrt`` and comparisons are correctly rounded in numpy
on every path and need no wrapper; ``einsum`` and sums were measured to give the same bits on
numpy's dispatch targets. ``tests/test_synthetic_portable.py`` regenerates meshes on the
baseline path and compares bits (docs/reproducibility.md).
"""
from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np


def _elementwise(fn: Callable[..., float]) -> Callable[..., np.ndarray | float]:
    def apply(*args):
        arrays = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in args))
        shape = arrays[0].shape
        flat = [a.ravel().tolist() for a in arrays]
        out = np.fromiter(map(fn, *flat), dtype=np.float64, count=int(np.prod(shape, dtype=np.int64)))
        return out.reshape(shape) if shape else float(out[0])

    apply.__name__ = fn.__name__
    apply.__doc__ = f"Elementwise C-library ``{fn.__name__}`` of float64 arrays (or a float for scalars)."
    return apply


exp = _elementwise(math.exp)
log = _elementwise(math.log)
cos = _elementwise(math.cos)
sin = _elementwise(math.sin)
arccos = _elementwise(math.acos)
arctan2 = _elementwise(math.atan2)
hypot = _elementwise(math.hypot)


def rows_dot(p: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``p @ m.T`` for rows of 3-vectors, p (N, 3), m (M, 3) -> (N, M), in a fixed order."""
    p, m = np.asarray(p, dtype=np.float64), np.asarray(m, dtype=np.float64)
    return p[:, 0, None] * m[None, :, 0] + p[:, 1, None] * m[None, :, 1] + p[:, 2, None] * m[None, :, 2]


def dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Inner products of 3-vectors along the last axis, broadcast: a (..., 3), b (..., 3) ->
    (...), e.g. ``p @ v`` for p (N, 3) and v (3,), in a fixed order."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def transform(p: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """``p @ matrix.T``: each row of p (N, 3) mapped by the (3, 3) matrix -> (N, 3)."""
    return rows_dot(p, matrix)


def norm(v: np.ndarray, axis: int = -1, keepdims: bool = False) -> np.ndarray | float:
    """Euclidean length of 3-vectors along ``axis`` (of size 3), v (..., 3) -> (...) (or a float
    for one vector); ``np.linalg.norm`` of one vector calls BLAS."""
    v = np.moveaxis(np.asarray(v, dtype=np.float64), axis, -1)
    if v.shape[-1] != 3:
        raise ValueError(f"norm of 3-vectors: last axis has {v.shape[-1]} entries")
    out = np.sqrt(dot3(v, v))
    if keepdims:
        out = np.expand_dims(out, axis)
    return float(out) if np.ndim(out) == 0 else out


def face_normals(vertices: np.ndarray, faces: np.ndarray, unit: bool = True) -> np.ndarray:
    """(F, 3) normals of the triangles ``faces`` (F, 3) of ``vertices`` (V, 3): the cross
    product of two edges (twice the area in length), scaled to unit length when ``unit``."""
    v0 = vertices[faces[:, 0]]
    c = np.cross(vertices[faces[:, 1]] - v0, vertices[faces[:, 2]] - v0)
    return c / np.maximum(norm(c, keepdims=True), 1e-300) if unit else c


def edge_lengths(vertices: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """(E,) lengths of the edges (E, 2) of ``vertices`` (V, 3)."""
    return norm(vertices[edges[:, 1]] - vertices[edges[:, 0]])
