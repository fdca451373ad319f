# Two entry points for a fresh clone:  `make bench`  and  `make test`.
# Both create .venv, install torch 2.13.0 (CPU build) first when no torch is there, then the
# project with its extras (learned, dev, distributed), pinned by constraints.txt.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup bench lint test test-fast benchmarks mutants golden clean

$(STAMP): pyproject.toml constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -c "import torch" 2>/dev/null || $(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -c constraints.txt -e ".[learned,dev,distributed]"
	touch $(STAMP)

setup: $(STAMP)

bench: $(STAMP)
	$(VENV)/bin/bench run --methods all --dataset synthetic --out runs/main
	$(VENV)/bin/bench report runs/main

# Lint (ruff: rules, import order, complexity at most 15), the import-layer contracts (docs/architecture.md)
# and a type check of geometry/, metrics/, methods/ and bench/; `make test` runs it first.
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/lint-imports
	$(VENV)/bin/mypy

# The browser test of the report page needs Debian's chromium; without root or a registry it is skipped.
test: lint
	@command -v chromium >/dev/null 2>&1 || (apt-get update -qq && DEBIAN_FRONTEND=noninteractive \
		apt-get install -y -qq chromium >/dev/null 2>&1) || echo "chromium could not be installed: the browser test is skipped"
	$(PY) -m pytest -q

# The inner loop: every test not marked slow (no browser install, no child-process reruns).
test-fast: $(STAMP)
	$(PY) -m pytest -q -m "not slow"

benchmarks: $(STAMP)
	$(PY) -m pytest tests/benchmarks -o addopts="" --benchmark-only -q --benchmark-columns=median,min,max,rounds

# Hand-made mutants of the protocol code (tests/mutants.py): each must make the tests it names fail.
mutants: $(STAMP)
	$(PY) -m pytest -q tests/test_mutants.py

# Explicitly rewrite the golden numbers of tests/test_golden.py (commit the result with a reason).
# from a fresh folder: units finished by older code must not be kept into a new golden file
golden: $(STAMP)
	rm -rf runs/golden-tiny
	$(PY) -m tests.golden_run --out runs/golden-tiny --update

clean:
	rm -rf $(VENV) runs .pytest_cache
