"""Every document the project cites is in the project.

Source, docs and templates cite the protocol and other docs by repository path
(``docs/<name>.md``); a clone must be able to follow each citation. Documents that live outside
the project (the former design files) must not be cited at all.
"""
from __future__ import annotations

import ast
import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SKIP_DIRS = {".venv", "runs", ".git", "build", "__pycache__", ".cache", ".pytest_cache", ".benchmarks",
             ".hypothesis", "node_modules"}
SUFFIXES = {".py", ".md", ".html", ".tex", ".j2", ".txt", ".js", ".css", ".toml"}
# Files the suite writes into a run folder: docstrings name them, a clone does not hold them.
GENERATED_MD = {"report.md", "profile.md", "protocols.md", "repeatability.md", "paired_differences.md",
                "table1.md", "table2.md", "table3.md"}

DOCS_PATH = re.compile(r"(?<![\w./-])docs/([A-Za-z0-9_.-]+\.md)\b")
MD_PATH = re.compile(r"(?<![\w/.-])((?:[A-Za-z0-9_.-]+/)*[A-Za-z0-9_-][A-Za-z0-9_.-]*\.md)\b")
# Written so that this file does not match itself.
FORBIDDEN = {
    "the external protocol file": re.compile(r"\bPROTOCOL\.md"),
    "the external architecture file": re.compile(r"\bARCHITECTURE\.md"),
    "a section of the external protocol": re.compile(r"\bPROTOCOL[\s#*]+sections?\s+\d"),
    "the external design folder": re.compile(r"shared[/]design"),
}


def project_files() -> list[Path]:
    out = []
    for folder, dirs, names in os.walk(ROOT):
        dirs[:] = [d for d in dirs if d not in SKIP_DIRS and not d.endswith(".egg-info")]
        out += [Path(folder) / n for n in names if Path(n).suffix in SUFFIXES or n == "Makefile"]
    return sorted(out)


FILES = project_files()


def read(path: Path) -> str:
    return path.read_text(encoding="utf-8", errors="replace")


def docstrings(path: Path) -> list[str]:
    """Module, class and function docstrings of a Python file."""
    tree = ast.parse(read(path))
    nodes = [tree] + [n for n in ast.walk(tree)
                      if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))]
    return [doc for doc in (ast.get_docstring(n) for n in nodes) if doc]


def test_the_scan_sees_the_project():
    names = {p.relative_to(ROOT).as_posix() for p in FILES}
    assert {"README.md", "docs/protocol.md", "metrics/extraction.py", "reports/reported.py"} <= names
    assert not any(name.startswith((".venv/", "runs/")) for name in names)


@pytest.mark.parametrize("label", sorted(FORBIDDEN))
def test_no_file_cites_documents_outside_the_project(label):
    pattern = FORBIDDEN[label]
    hits = [f"{path.relative_to(ROOT)}:{read(path)[:m.start()].count(chr(10)) + 1}"
            for path in FILES for m in pattern.finditer(read(path))]
    assert not hits, f"{label} is cited (a clone does not contain it): {', '.join(hits)}"


def test_every_cited_docs_page_exists():
    missing = [f"{path.relative_to(ROOT)}: docs/{name}" for path in FILES
               for name in DOCS_PATH.findall(read(path)) if not (ROOT / "docs" / name).is_file()]
    assert not missing, "cited docs pages that the project lacks: " + ", ".join(missing)


def test_every_markdown_file_a_docstring_cites_exists():
    names = {p.name for p in FILES if p.suffix == ".md"}
    TOP_LEVEL = {p.name for p in ROOT.iterdir() if p.is_dir()}  # noqa: N806
    missing = []
    for path in FILES:
        if path.suffix != ".py":
            continue
        for doc in docstrings(path):
            for cited in MD_PATH.findall(doc):
                if cited.split("/")[0] in TOP_LEVEL:  # a path in the project
                    ok = (ROOT / cited).is_file()
                else:  # a bare name, or a path inside a run folder
                    base = cited.rsplit("/", 1)[-1]
                    ok = base in names or base in GENERATED_MD
                if not ok:
                    missing.append(f"{path.relative_to(ROOT)}: {cited}")
    assert not missing, "docstrings cite Markdown files the project lacks: " + ", ".join(missing)


def test_the_protocol_keeps_the_cited_section_numbers():
    """Citations say "docs/protocol.md section N": every N cited must be a section heading."""
    headings = set(re.findall(r"^## (\d+[a-z]?)\. ", read(ROOT / "docs" / "protocol.md"), flags=re.M))
    assert {"1", "2", "3", "4", "4a", "4b", "5", "6", "7", "8", "9"} <= headings
    cited = set()
    forms = (r"docs/protocol\.md[\s#*]+sections?\s+(\d+[ab]?)(?:\s*(?:-|,|and)\s*(\d+[ab]?))?",
             r"protocol\s+sections?\s+(\d+[ab]?)(?:\s*(?:-|,|and)\s*(\d+[ab]?))?\s+\(docs/protocol\.md\)")
    for path in FILES:
        text = read(path)
        for form in forms:
            for m in re.finditer(form, text):
                cited.update(n for n in m.groups() if n)
    assert cited, "no citation of docs/protocol.md sections found"
    assert cited <= headings, f"cited sections missing from docs/protocol.md: {sorted(cited - headings)}"
