"""Text formats whose header declares how many elements follow (OFF, ASCII PLY): a file that
holds fewer than its header promises was cut short, and a reader must not take what is left as
the whole mesh.

``missing_elements(path)`` compares the declared counts with the data lines present. It is
conservative: anything it cannot read with certainty (binary PLY, which trimesh checks by
length, odd headers, comments in unusual places) returns None, so no valid file is refused.
"""
from __future__ import annotations

from pathlib import Path


def _data_lines(lines: list[str]) -> list[str]:
    return [line for line in lines if line.strip() and not line.lstrip().startswith("#")]


def _off(lines: list[str]) -> tuple[str, int, int] | None:
    data = _data_lines(lines)
    if not data:
        return None
    first = data[0].split()
    if not first or not first[0].upper().endswith("OFF"):
        return None
    header, rest = (first[1:], data[1:]) if len(first) > 1 else (data[1].split() if len(data) > 1 else [], data[2:])
    try:
        n_vertices, n_faces = int(header[0]), int(header[1])
    except (IndexError, ValueError):
        return None
    declared = f"{n_vertices} vertices and {n_faces} faces"
    return declared, n_vertices + n_faces, len(rest)


def _ascii_ply(lines: list[str]) -> tuple[str, int, int] | None:
    if not lines or lines[0].strip() != "ply":
        return None
    counts, end = [], None
    for i, line in enumerate(lines[1:], 1):
        words = line.split()
        if words[:1] == ["format"] and (len(words) < 2 or words[1] != "ascii"):
            return None
        if words[:1] == ["element"] and len(words) >= 3:
            try:
                counts.append((words[1], int(words[2])))
            except ValueError:
                return None
        if words[:1] == ["end_header"]:
            end = i
            break
    if end is None or not counts:
        return None
    declared = " and ".join(f"{n} {name}" for name, n in counts) + " elements"
    present = sum(1 for line in lines[end + 1:] if line.strip())
    return declared, sum(n for _, n in counts), present


def missing_elements(path: Path) -> str | None:
    """A one-line reason when an OFF or ASCII PLY file holds fewer element lines than its header
    declares; None when it holds them all or the check does not apply."""
    suffix = path.suffix.lower()
    if suffix not in (".off", ".ply"):
        return None
    head = path.read_bytes()
    if suffix == ".ply" and b"format ascii" not in head[:512]:
        return None
    try:
        lines = head.decode("utf-8").splitlines()
    except UnicodeDecodeError:
        return None
    found = _off(lines) if suffix == ".off" else _ascii_ply(lines)
    if found is None:
        return None
    declared, expected, present = found
    if present >= expected:
        return None
    return (f"its header declares {declared} ({expected} element lines) but the file holds {present}: "
            f"the file is cut short")
