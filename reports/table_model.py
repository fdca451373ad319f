"""The table model of every report table: display cells for Markdown and LaTeX, CSV records
at full precision, and the number formatting they share. No cell ever shows NaN: missing
values are "n/a" (not measured) or "–" (not applicable / not reported)."""
from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

NA = "n/a"  # a value the run does not have
DASH = "–"  # not applicable / not reported


@dataclass
class Cell:
    text: str
    bold: bool = False


@dataclass
class Table:
    """A rendered table: display cells (Markdown / LaTeX) plus machine-readable CSV records."""

    name: str
    title: str
    columns: list[str]
    rows: list[list[Cell]]
    records: list[dict]  # CSV rows (numbers at full precision, "n/a" where missing)
    notes: list[str] = field(default_factory=list)

    def column(self, header: str) -> list[Cell]:
        i = self.columns.index(header)
        return [row[i] for row in self.rows]

    def row_labels(self) -> list[str]:
        return [row[0].text for row in self.rows]

    def to_markdown(self, *, with_notes: bool = True) -> str:
        def md(cell: Cell) -> str:
            text = cell.text.replace("|", "\\|")
            return f"**{text}**" if cell.bold and text not in (NA, DASH) else text

        lines = ["| " + " | ".join(self.columns) + " |",
                 "|" + "|".join(":---" if i == 0 or c == "note" else "---:" for i, c in enumerate(self.columns)) + "|"]
        lines += ["| " + " | ".join(md(c) for c in row) + " |" for row in self.rows]
        if with_notes and self.notes:
            lines.append("")
            lines += [f"{note}  " for note in self.notes]
        return "\n".join(lines) + "\n"

    def to_latex(self) -> str:
        spec = "l" + "c" * (len(self.columns) - 1)
        out = [f"% {self.title}", "% needs \\usepackage{booktabs} (and amssymb for \\checkmark)",
               "\\begin{tabular}{" + spec + "}", "\\toprule",
               " & ".join(latex_escape(c) for c in self.columns) + " \\\\", "\\midrule"]
        for row in self.rows:
            cells = [latex_escape(c.text) for c in row]
            cells = [f"\\textbf{{{t}}}" if c.bold and c.text not in (NA, DASH) else t
                     for c, t in zip(row, cells, strict=True)]
            out.append(" & ".join(cells) + " \\\\")
        out += ["\\bottomrule", "\\end{tabular}"]
        out += [f"% {note}" for note in self.notes]
        return "\n".join(out) + "\n"

    def to_csv(self) -> str:
        keys = list(dict.fromkeys(k for r in self.records for k in r))
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=keys, lineterminator="\n", restval=NA)
        writer.writeheader()
        for record in self.records:
            writer.writerow({k: _csv_value(record.get(k)) for k in keys})
        return buffer.getvalue()

    def write(self, folder: str | Path) -> dict[str, Path]:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        paths = {}
        for ext, text in (("md", f"### {self.title}\n\n" + self.to_markdown()), ("tex", self.to_latex()),
                          ("csv", self.to_csv())):
            path = folder / f"{self.name}.{ext}"
            path.write_text(text)
            paths[ext] = path
        return paths


def _csv_value(v):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return NA
    if isinstance(v, float):
        return repr(float(v))  # a numpy scalar too (its repr names its type)
    return v


_LATEX = {"&": "\\&", "%": "\\%", "_": "\\_", "#": "\\#", "$": "\\$", "{": "\\{", "}": "\\}",
          "↑": "$\\uparrow$", "↓": "$\\downarrow$", "✓": "$\\checkmark$", "–": "--", "−": "$-$",
          "Δ": "$\\Delta$", "±": "$\\pm$", "~": "\\textasciitilde{}", "†": "$^\\dagger$"}


def latex_escape(text: str) -> str:
    return "".join(_LATEX.get(ch, ch) for ch in str(text))


def fmt(v: float | None, digits: int, *, missing: str = NA, signed: bool = False) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return missing
    s = f"{v:+.{digits}f}" if signed else f"{v:.{digits}f}"
    return s.replace("-", "−") if signed else s
