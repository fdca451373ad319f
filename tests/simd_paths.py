"""Environment settings that make this machine compute through other SIMD code paths.

numpy reads ``NPY_DISABLE_CPU_FEATURES`` at import and then skips the dispatch targets named
there (numpy 2.4 names its x86 targets X86_V3, X86_V4, AVX512_ICL, AVX512_SPR; unknown names are
ignored); OpenBLAS reads ``OPENBLAS_CORETYPE``; torch reads ``ATEN_CPU_CAPABILITY``
(default, avx2, avx512). A child process started with `baseline_environment()` runs numpy
without any dispatched kernel, OpenBLAS's Nehalem kernels and torch's scalar kernels: the
float arithmetic of a CPU without AVX, on this one.
"""
from __future__ import annotations

import os
import platform


def dispatched_targets() -> list[str]:
    """numpy's SIMD dispatch targets that this process uses (empty: baseline only)."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:  # numpy 1.x
        from numpy.core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    return [t for t in __cpu_dispatch__ if __cpu_features__.get(t)]


def baseline_environment() -> dict[str, str]:
    """os.environ with every SIMD path above the baseline switched off for a child process."""
    # keep what this process already disables: numpy re-enables a target the variable leaves out
    disabled = dict.fromkeys(os.environ.get("NPY_DISABLE_CPU_FEATURES", "").replace(",", " ").split() +
                             dispatched_targets())
    env = {**os.environ, "NPY_DISABLE_CPU_FEATURES": " ".join(disabled), "ATEN_CPU_CAPABILITY": "default"}
    if platform.machine() in ("x86_64", "AMD64"):
        env["OPENBLAS_CORETYPE"] = "Nehalem"
    return env
