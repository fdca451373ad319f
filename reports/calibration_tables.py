"""The tables of a `bench calibrate` record (calibration.json), and the block of a Markdown
file they are written into (`bench calibrate --doc FILE`, how docs/calibration.md is made).

- `stage_table`: every cell of the shared stages (the options every network of a loss shares):
  mean and per-network best validation F1, kept or not;
- `step_table`: the step stage, one row per (network, loss): best validation F1 at every
  optimizer and learning rate, with the share of steps the gradient clip shortened;
- `choice_table`: each network at its loss's shared cell and at its own best cell;
- `cost_line`: what the calibration cost, in CPU minutes per cell.
"""
from __future__ import annotations

import re
from pathlib import Path
from statistics import median

from bench.calibrate import STEP_OPTION

BEGIN = "<!-- bench calibrate: begin (generated; edit by running the command above) -->"
END = "<!-- bench calibrate: end -->"


def _f1(result: dict) -> str:
    return "diverged" if result.get("best_val_f1") is None else f"{result['best_val_f1']:.3f}"


def _clipped(result: dict) -> str:
    share = (result.get("gradients") or {}).get("clipped_share")
    return "" if share is None else f" ({100 * share:.0f}%)"


def stage_table(record: dict) -> str:
    """Every cell of the shared stages as a Markdown table."""
    lines = ["| loss | option | value | mean tuning F1 | per network | kept |", "|---|---|---|---:|---|---|"]
    for cell in record["cells"]:
        if cell["option"] == STEP_OPTION:
            continue
        per = ", ".join(f"{r['method']} {_f1(r)}" for r in cell["per_method"])
        label = cell.get("label", cell["value"])
        lines.append(f"| {cell['loss']} | {cell['option']} | {label} | {cell['score']:.4f} | {per} | "
                     f"{'yes' if cell.get('kept') else ''} |")
    return "\n".join(lines)


def step_table(record: dict) -> str:
    """Best validation F1 per (network, loss) at every optimizer step size, the share of its
    steps that were clipped in brackets; the network's best marked in bold, the loss's shared
    choice with a dagger in the header row of its loss."""
    cells = [c for c in record["cells"] if c["option"] == STEP_OPTION]
    if not cells:
        return ""
    labels = list(dict.fromkeys(c["label"] for c in cells))
    lines = ["| network | loss | " + " | ".join(labels) + " |", "|---|---|" + "---:|" * len(labels)]
    for loss in dict.fromkeys(c["loss"] for c in cells):
        mine = [c for c in cells if c["loss"] == loss]
        kept = next((c["label"] for c in mine if c.get("kept")), None)
        methods = list(dict.fromkeys(r["method"] for c in mine for r in c["per_method"]))
        lines.append(f"| *mean* | {loss} | " + " | ".join(
            f"{c['score']:.3f}" + (" †" if c["label"] == kept else "") for c in mine) + " |")
        for method in methods:
            results = [next(r for r in c["per_method"] if r["method"] == method) for c in mine]
            top = max(range(len(results)), key=lambda i: (results[i].get("best_val_f1") or 0.0, -i))
            row = [(f"**{_f1(r)}**" if i == top else _f1(r)) + _clipped(r) for i, r in enumerate(results)]
            lines.append(f"| {method} | {loss} | " + " | ".join(row) + " |")
    return "\n".join(lines)


def _options_text(options: dict) -> str:
    return ", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}" for k, v in options.items())


def choice_table(record: dict) -> str:
    """Each network's best validation F1 at the shared cell of its loss and at its own best cell."""
    per_method = record.get("chosen_per_method") or {}
    lines = ["| network | loss | shared cell: F1 | own best cell | own: F1 |", "|---|---|---:|---|---:|"]
    for loss, methods in record["methods"].items():
        shared = record["chosen"][loss]
        for method in methods:
            at_shared = _result_at(record, method, shared)
            own = per_method.get(method, shared)
            lines.append(f"| {method} | {loss} | {_f1(at_shared) if at_shared else '-'} | "
                         f"{'the shared cell' if own == shared else _cell_text(record, loss, own)} | "
                         f"{_f1(_result_at(record, method, own) or {})} |")
    return "\n".join(lines)


def _cell_text(record: dict, loss: str, options: dict) -> str:
    """A cell by the stage that trained it and that stage's value ("step = adamw lr 0.01"), the
    stage's options standing for every option kept before it; its options as a fallback."""
    for cell in record["cells"]:
        if cell["loss"] == loss and cell["options"] == options:
            return f"{cell['option']} = {cell.get('label', cell['value'])} (stage {cell['stage'] + 1})"
    return _options_text(options)


def _result_at(record: dict, method: str, options: dict) -> dict | None:
    for cell in record["cells"]:
        if cell["options"] == options:
            for result in cell["per_method"]:
                if result["method"] == method:
                    return result
    return None


def cost_line(record: dict) -> str:
    """Trainings, their CPU minutes per cell (median per network) and in all."""
    seen: dict[tuple, float] = {}
    for cell in record["cells"]:
        for result in cell["per_method"]:
            key = (result["method"], repr(sorted(cell["options"].items())))
            if result.get("fit_s") is not None:
                seen.setdefault(key, float(result["fit_s"]))
    by_method: dict[str, list[float]] = {}
    for (method, _), seconds in seen.items():
        by_method.setdefault(method, []).append(seconds)
    parts = ", ".join(f"{m} {median(v) / 60:.1f}" for m, v in by_method.items())
    total = sum(seen.values()) / 60
    return (f"{len(seen)} trainings of {record['steps']} steps, {total:.0f} CPU minutes in all (one thread "
            f"each); CPU minutes per cell, median per network: {parts}.")


def calibration_markdown(record: dict) -> str:
    """Every table of a calibration, with its dataset, profile and budget."""
    parts = [f"{record['dataset']}, profile `{record['profile']}`, {record['steps']} steps per cell, seed "
             f"{record['seed']}, {record['split']['n_fit']} fitted and {record['split']['n_tune']} tuning meshes.",
             "**Shared stages** (every network of a loss at the same options):", stage_table(record)]
    steps = step_table(record)
    if steps:
        parts += ["**Step stage** (best validation F1; in brackets the share of steps whose gradient the clip "
                  "shortened; bold: the network's best; †: the loss's shared choice):", steps]
    parts += ["**Per loss and per network**:", choice_table(record), "**Cost**: " + cost_line(record)]
    return "\n\n".join(parts)


def write_doc_block(path: str | Path, text: str) -> None:
    """Replace what stands between `BEGIN` and `END` in the Markdown file `path` by `text`;
    ValueError naming the file when it has no such block."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"--doc {path}: no such file")
    content = path.read_text()
    pattern = re.compile(re.escape(BEGIN) + r".*?" + re.escape(END), re.S)
    if not pattern.search(content):
        raise ValueError(f"--doc {path}: no block between {BEGIN!r} and {END!r} to write the tables into")
    path.write_text(pattern.sub(lambda _: f"{BEGIN}\n\n{text}\n\n{END}", content, count=1))
