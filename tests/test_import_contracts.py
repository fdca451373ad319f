"""The import contracts of pyproject.toml ([tool.importlinter]): the layers of docs/architecture.md,
nothing importing the CLI, no cycle among a package's modules; and proof that they catch a bad import."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).parents[1]
PACKAGES = ("geometry", "shapes", "metrics", "methods", "bench", "reports")
LINT_IMPORTS = Path(sys.executable).parent / "lint-imports"


def lint_imports(cwd: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([str(LINT_IMPORTS), "--no-cache", "--no-logo"], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


def copy_of_the_project(tmp_path: Path) -> tuple[Path, dict]:
    """The six packages and pyproject.toml under tmp_path, and an environment that imports them first."""
    for package in PACKAGES:
        shutil.copytree(ROOT / package, tmp_path / package, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(tmp_path), os.environ.get("PYTHONPATH")]))}
    found = subprocess.run([sys.executable, "-c", "import importlib.util as u; "
                            f"print('\\n'.join(u.find_spec(p).origin for p in {PACKAGES!r}))"],
                           cwd=tmp_path, env=env, capture_output=True, text=True, check=True)
    origins = [Path(line) for line in found.stdout.split()]
    assert origins and all(o.is_relative_to(tmp_path) for o in origins), origins  # the copies, not the checkout
    return tmp_path, env


def append(path: Path, line: str) -> None:
    path.write_text(path.read_text() + f"\n{line}\n")


def test_the_project_keeps_every_import_contract():
    result = lint_imports(ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "0 broken" in result.stdout


def test_an_upward_import_breaks_the_layers(tmp_path):
    copy, env = copy_of_the_project(tmp_path)
    append(copy / "geometry" / "mesh.py", "import bench.store  # deliberate upward import")
    result = lint_imports(copy, env)
    assert result.returncode != 0, result.stdout
    assert "geometry.mesh -> bench.store" in result.stdout, result.stdout
    assert "layers: geometry < shapes" in result.stdout.split("Broken contracts")[-1]


def test_a_cycle_between_sibling_modules_is_caught(tmp_path):
    copy, env = copy_of_the_project(tmp_path)
    assert "from metrics.aggregate import" in (copy / "metrics" / "paired.py").read_text()
    append(copy / "metrics" / "aggregate.py", "import metrics.paired  # deliberate cycle")
    result = lint_imports(copy, env)
    assert result.returncode != 0, result.stdout
    broken = result.stdout.split("Broken contracts")[-1]
    assert "no import cycle among the modules of a package" in broken, result.stdout
    assert "No cycles are allowed in metrics." in broken, result.stdout
    assert ".paired -> .aggregate" in broken or ".aggregate -> .paired" in broken, result.stdout
