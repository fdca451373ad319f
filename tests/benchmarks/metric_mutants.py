"""Hand-made mutants of metrics/: every one must make tests/test_metrics.py fail.

    python -m tests.benchmarks.metric_mutants        (or: make mutants)

Each mutant is a small, plausible bug (one line changed). The script copies the source tree into a
temporary folder, applies one mutant, runs the metric tests in the copy and reports whether the tests caught it. Exit status 1 when a mutant survives.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
TESTS = ["tests/test_metrics.py"]

# (file, original text, mutated text, the bug it stands for)
MUTANTS = [
    ("metrics/detection.py", "mde=float(distances[pred_idx, gt_idx].mean()) if tp else None",
     "mde=float(np.where(np.isfinite(distances), distances, np.inf).min(axis=1).mean()) if tp else None",
     "MDE as each prediction's distance to its nearest GT"),
    ("metrics/detection.py", "empty_prediction=n_pred == 0", "empty_prediction=tp == 0",
     "empty_prediction set from tp == 0"),
    ("metrics/matching.py", "    return rows[keep].astype(np.int64), cols[keep].astype(np.int64)",
     "    return rows.astype(np.int64), cols.astype(np.int64)", "assigned pairs beyond the tolerance kept"),
    ("metrics/tuning.py", "best = max(grid, key=lambda cell: (means[cell], -grid.index(cell)))",
     "best = min(grid, key=lambda cell: (means[cell], -grid.index(cell)))", "the worst (t, d) cell chosen"),
    ("metrics/tuning.py", "best = max(grid, key=lambda cell: (means[cell], -grid.index(cell)))",
     "best = max(grid, key=lambda cell: (means[cell], grid.index(cell)))", "ties go to the last cell"),
    ("metrics/detection.py", "f1=2.0 * tp / (n_pred + n_gt) if (n_pred + n_gt) else 0.0",
     "f1=tp / (n_pred + n_gt) if (n_pred + n_gt) else 0.0", "F1 without the factor 2"),
    ("metrics/detection.py", "fdr=(n_pred - tp) / n_pred if n_pred else 0.0",
     "fdr=(n_pred - tp) / n_gt if n_gt else 0.0", "FDR over |GT|"),
    ("metrics/detection.py", "tpr=tp / n_gt if n_gt else 0.0", "tpr=tp / n_pred if n_pred else 0.0",
     "TPR over |pred|"),
    ("metrics/matching.py", "    allowed = distances <= tolerance\n", "    allowed = distances < 2 * tolerance\n",
     "tolerance doubled"),
]


def run_mutant(path: str, original: str, mutated: str) -> bool:
    """True when the tests fail (the mutant is killed)."""
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / "repo"
        shutil.copytree(REPO, copy, ignore=shutil.ignore_patterns(".venv", ".git", "runs", "*.egg-info",
                                                                   "__pycache__", ".pytest_cache"))
        target = copy / path
        text = target.read_text()
        if text.count(original) != 1:
            raise SystemExit(f"{path}: mutant source text not found exactly once: {original!r}")
        target.write_text(text.replace(original, mutated))
        env = {**os.environ, "PYTHONPATH": str(copy)}
        result = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *TESTS],
                                cwd=copy, env=env, capture_output=True, text=True)
        return result.returncode != 0


def main() -> int:
    survived = []
    for path, original, mutated, bug in MUTANTS:
        killed = run_mutant(path, original, mutated)
        print(f"{'killed  ' if killed else 'SURVIVED'}  {path}: {bug}")
        if not killed:
            survived.append(bug)
    print(f"{len(MUTANTS) - len(survived)} of {len(MUTANTS)} mutants killed")
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
