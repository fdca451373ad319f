"""Where a result came from: git commit, dirty flag, package versions, machine and its float kernels."""
from __future__ import annotations

import importlib
import importlib.util
import platform
import subprocess
import sys
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

PACKAGES = ("numpy", "scipy", "trimesh", "libigl", "potpourri3d", "fast-simplification", "pandas",
            "matplotlib", "torch", "schelling-bench")
SOURCE_ROOT = Path(__file__).resolve().parent.parent


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(["git", *args], cwd=SOURCE_ROOT, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def git_state() -> dict:
    commit = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": bool(status) if status is not None else None}


def package_versions() -> dict:
    versions: dict[str, str | None] = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def float_kernels() -> dict:
    """The code paths that decide the last bits of a float result on this machine.

    numpy's SIMD dispatch targets in use (``NPY_DISABLE_CPU_FEATURES`` removes some), the BLAS
    kernel family (``OPENBLAS_CORETYPE`` picks another), torch's CPU capability
    (``ATEN_CPU_CAPABILITY``) and the architecture, and, only when ``SCHELLING_COMPILE`` names
    networks whose training steps are compiled, ``compiled_step`` (those networks, the backend
    and its vector instruction set: `methods.learning.compiled.kernel_record`). Two machines with
    the same value run the same kernels; a trained network is reproduced bit for bit only then
    (docs/reproducibility.md)."""
    import scipy.linalg  # noqa: F401 - loads scipy's BLAS too, so the list is the same whatever ran before
    try:
        umath = importlib.import_module("numpy._core._multiarray_umath")
    except ImportError:  # numpy 1.x
        umath = importlib.import_module("numpy.core._multiarray_umath")
    dispatch, features = umath.__cpu_dispatch__, umath.__cpu_features__
    from threadpoolctl import threadpool_info

    blas = sorted({f"{i.get('internal_api')}:{i.get('architecture')}" for i in threadpool_info()
                   if i.get("user_api") == "blas"})
    torch_capability, compiled_step = None, None
    if importlib.util.find_spec("torch") is not None:
        import torch

        from methods.learning.compiled import kernel_record

        torch_capability = torch.backends.cpu.get_cpu_capability()
        compiled_step = kernel_record()
    kernels = {"machine": platform.machine(), "numpy_dispatch": [t for t in dispatch if features.get(t)],
               "blas": blas, "torch_cpu_capability": torch_capability}
    # absent when nothing is compiled: the records of eager runs are those they always were
    return kernels if compiled_step is None else {**kernels, "compiled_step": compiled_step}


def provenance() -> dict:
    return {
        "git": git_state(),
        "packages": package_versions(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "float_kernels": float_kernels(),
        "command": " ".join(sys.argv),
        "started_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }


def command_entry(kind: str, **details) -> dict:
    """One line of a run folder's history: which subcommand wrote to it, when, from which commit,
    with what (e.g. methods and seeds); ``details`` must be JSON-serialisable."""
    git = git_state()
    return {"kind": kind, "command": " ".join(sys.argv),
            "utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "git_commit": git["commit"], "git_dirty": git["dirty"], **details}
