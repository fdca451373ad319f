"""RUN_DIR/report/index.html: the page a researcher browses, built from stored results only.

One HTML file holds the page's script, style and data (`reports.html_payload`); beside it in
the report folder lie the figures it shows (the report's PNGs) and plotly.js, written from the
plotly wheel (`plotly-<version>.min.js`, about 4.8 MB, shared by every page of that version).
The page opens from disk with no server and fetches nothing.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from reports.display import RunMeshes
from reports.html_payload import DISPLAY_FACES, mesh_records, per_mesh_scores, shown_seeds, table_payload
from reports.run_history import history, seeds_shown, seeds_text
from reports.table_model import Table

ASSETS = Path(__file__).resolve().parent / "html_assets"


@dataclass(frozen=True)
class PageFigure:
    """A figure of the report folder as the page shows it."""

    src: str  # file name beside index.html
    title: str
    caption: str = ""


def figure_size(path: Path) -> dict:
    """{"width", "height"} in pixels of a figure file, so that the page reserves its box before
    the lazily loaded image arrives (nothing below it moves); {} when the file cannot be read."""
    from matplotlib.image import imread

    try:
        height, width = imread(path).shape[:2]
    except (OSError, ValueError, SyntaxError):
        return {}
    return {"width": int(width), "height": int(height)}


def plotly_script(folder: Path) -> str:
    """Write plotly.js from the installed plotly package into `folder` (once per version);
    returns its file name."""
    import plotly
    from plotly.offline import get_plotlyjs

    name = f"plotly-{plotly.__version__}.min.js"
    target = folder / name
    if not target.exists():
        tmp = target.with_suffix(".tmp")
        tmp.write_text(get_plotlyjs(), encoding="utf-8")
        tmp.replace(target)
    return name


def provenance_payload(data) -> dict:
    """Commit, dirty flag, versions, status and config of the run, and each unit's chosen (t, d)."""
    record, cfg = data.record, data.config
    prov = record.provenance
    git = prov.get("git", {})
    packages = prov.get("packages", {})
    fields = [("commit", git.get("commit") or "n/a"),
              ("dirty working tree", str(git.get("dirty")) if git.get("dirty") is not None else "n/a"),
              ("command", prov.get("command") or "n/a"), ("started (UTC)", prov.get("started_utc") or "n/a"),
              ("resumed from", prov.get("resumed_from") or "–"), ("status", record.status or "n/a"),
              ("python / platform", f"{prov.get('python', 'n/a')} / {prov.get('platform', 'n/a')}"),
              ("dataset", str(data.dataset)), ("profile (learned)", str(cfg.get("profile", "n/a"))),
              ("method seeds (of the rows shown)", seeds_text(seeds_shown(data.results, data.methods))),
              ("versions", ", ".join(f"{k} {v or 'not installed'}" for k, v in packages.items()) or "n/a")]
    fields += [(f"command {i} ({c.kind}, {c.utc})", f"{c.command} [commit {c.commit}; computed: {c.wrote}]")
               for i, c in enumerate(history(record), 1)]
    units = [{"unit": name, "method": unit.method, "seed": unit.seed, "t": unit.top_percent,
              "d": unit.min_separation, "tune_f1": unit.extraction.get("tune_f1")}
             for name, unit in record.ordered_units()]
    return {"fields": fields, "units": units, "config": cfg}


def page_payload(data, tables: list[tuple[Table, list[str]]], figures: list[PageFigure], *, cache_dir=None,
                 log=print, display_faces: int = DISPLAY_FACES, meshes: RunMeshes | None = None) -> dict:
    """Everything the page shows, as one JSON-able dict; the test meshes and their display
    meshes come from `meshes` (the report's, shared with its figures) or are rebuilt here."""
    seeds = shown_seeds(data.results)
    test_ids = sorted(set(data.results["mesh_id"].astype(str)))
    run_meshes = meshes or RunMeshes(data, cache_dir=cache_dir, mesh_ids=test_ids)
    meshes_shown: list = []
    note = ""
    try:
        samples = run_meshes.samples(test_ids)
    except Exception as exc:  # the dataset may be gone (a copied run folder): the rest of the page stands
        samples = {}
        note = f"The test meshes could not be rebuilt from the run's dataset ({type(exc).__name__}: {exc})."
    if samples:
        meshes_shown = mesh_records(data.root, samples, data.methods, seeds, per_mesh_scores(data.results, seeds),
                                    log, display_faces, run_meshes.displays)
    elif not note:
        note = "No test mesh of this run could be rebuilt from its dataset."
    return {"title": f"Report: {data.root.name}",
            "summary": f"Dataset {data.dataset}, {len(test_ids)} test meshes, methods: {', '.join(data.methods)}. "
                       f"Built from the stored results of {data.root} (no method was re-run).",
            "methods": list(data.methods), "seeds": seeds,
            "tables": [table_payload(t, intro, data.methods) for t, intro in tables],
            "figures": [{"src": f.src, "title": f.title, "caption": f.caption,
                         **figure_size(data.root / "report" / f.src)} for f in figures],
            "run": provenance_payload(data), "meshes": meshes_shown, "meshes_note": note,
            "display": {"display_faces": display_faces, "positions": "uint16 per axis over the bounding box",
                        "saliency": "uint8 of the min-max normalised map", "seed": "lowest per method"},
            "display_note": (f"Drag to turn, scroll to zoom. Colour: the method's stored saliency (min-max "
                             f"normalised); circles: GT points, matched (green) or missed (red) at the run's "
                             f"tolerance; diamonds: the method's predicted points at its chosen (t, d), matched, "
                             f"orange squares: unmatched. Meshes above {display_faces:,} faces are simplified for "
                             f"display only; markers sit on the shown surface nearest their exact vertices, lifted "
                             f"slightly along the normal. "
                             f"Each method's lowest seed is shown.")}


def _finite(value):
    """`value` with every non-finite float replaced by None (JSON has no NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def render_page(payload: dict, plotly_name: str) -> str:
    """The HTML text: style, script and data inline; plotly.js and figures by relative path."""
    data = json.dumps(_finite(payload), separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    css = (ASSETS / "page.css").read_text(encoding="utf-8")
    script = (ASSETS / "page.js").read_text(encoding="utf-8")
    title = payload["title"].replace("&", "&amp;").replace("<", "&lt;")
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<style>
{css}
</style>
<script src="{plotly_name}"></script>
</head>
<body>
<header><h1>{title}</h1><p id="summary"></p></header>
<nav><a href="#tables">Tables</a><a href="#figures">Figures</a><a href="#meshes">Mesh browser</a>\
<a href="#provenance">Provenance</a></nav>
<main>
<section id="tables"><h2>Tables</h2><p class="intro">Click a column header to sort; bold: the best measured \
value per column; intervals: 95% bootstrap CIs over test meshes.</p></section>
<section id="figures"><h2>Figures</h2></section>
<section id="meshes"><h2>Mesh browser</h2></section>
<section id="provenance"><h2>Provenance</h2></section>
</main>
<script type="application/json" id="payload">{data}</script>
<script>
{script}
</script>
</body>
</html>
"""


def write_page(data, tables: list[tuple[Table, list[str]]], figures: list[PageFigure], out: Path, *,
               cache_dir=None, log=print, display_faces: int = DISPLAY_FACES, meshes: RunMeshes | None = None) -> Path:
    """Write `out`/index.html (and plotly.js beside it); returns the page's path."""
    payload = page_payload(data, tables, figures, cache_dir=cache_dir, log=log, display_faces=display_faces,
                           meshes=meshes)
    plotly_name = plotly_script(out)
    target = out / "index.html"
    tmp = target.with_suffix(".tmp")
    tmp.write_text(render_page(payload, plotly_name), encoding="utf-8")
    tmp.replace(target)
    return target
