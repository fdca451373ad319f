"""The report page (reports/html_page.py, reports/html_payload.py): its data payload against
results.csv, and the page itself in headless Chromium (Debian's package, driven by playwright).
"""
from __future__ import annotations

import base64
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.cli import main as bench_main
from reports.display import display_mesh
from reports.html_payload import DISPLAY_FACES, sort_key
from tests.meshes import icosphere
from tests.runs import tiny_run


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    work = tmp_path_factory.mktemp("html")
    out = tiny_run(work, "random,curvature,msg")
    assert bench_main(["report", str(out), "--cache-dir", str(work / "cache")]) == 0
    return out


def payload_of(page: Path) -> dict:
    text = page.read_text(encoding="utf-8")
    match = re.search(r'<script type="application/json" id="payload">(.*?)</script>', text, re.S)
    return json.loads(match.group(1).replace("<\\/", "</"))


def _decode(text: str, dtype: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(text), dtype=np.dtype(dtype))


@pytest.fixture(scope="module")
def payload(run_dir) -> dict:
    return payload_of(run_dir / "report" / "index.html")


@pytest.fixture(scope="module")
def results(run_dir) -> pd.DataFrame:
    table = pd.read_csv(run_dir / "results.csv")
    return table[(table["split"] == "test") & (table["perturbation"] == "none")]


def test_every_method_and_mesh_is_in_the_payload(payload, results):
    assert payload["methods"] == ["random", "curvature", "msg"]
    table1 = next(t for t in payload["tables"] if t["name"] == "table1")
    assert {r["method"] for r in table1["rows"] if r["method"]} == set(payload["methods"])
    assert sorted(m["id"] for m in payload["meshes"]) == sorted(results["mesh_id"].unique())
    for mesh in payload["meshes"]:
        assert set(mesh["methods"]) == set(payload["methods"])


def test_per_mesh_numbers_equal_results_csv(payload, results):
    for mesh in payload["meshes"]:
        for method, entry in mesh["methods"].items():
            rows = results[(results["mesh_id"] == mesh["id"]) & (results["method"] == method)]
            values = dict(zip(rows["metric"], rows["value"], strict=True))
            for metric in ("f1", "tpr", "fdr", "mde"):
                assert entry["scores"].get(metric) == values.get(metric), (mesh["id"], method, metric)
            # the matched markers are the metric's own matching: as many as its true positives
            assert sum(entry["pred_matched"]) == len(entry["gt_matched"]) == int(values["tp"])
            assert len(entry["pred"]) == int(values["n_pred"]) and len(mesh["gt"]) == int(values["n_gt"])


def test_table_cells_are_the_markdown_tables(payload, run_dir, results):
    table1 = next(t for t in payload["tables"] if t["name"] == "table1")
    f1 = table1["columns"].index(next(c for c in table1["columns"] if c.startswith("F1 ")))
    for row in table1["rows"]:
        if row["method"]:
            mean = results[(results["method"] == row["method"]) & (results["metric"] == "f1")]["value"].mean()
            assert row["cells"][f1]["k"] == pytest.approx(round(mean, 3), abs=1e-12)
    best = [r["cells"][f1]["b"] for r in table1["rows"] if r["method"]]
    assert sum(best) == 1  # the best measured F1 is marked once
    markdown = (run_dir / "report" / "table1.md").read_text()
    for row in table1["rows"]:
        assert row["cells"][0]["t"] in markdown


def test_mesh_arrays_decode_to_the_mesh(payload):
    for mesh in payload["meshes"]:
        vertices = _decode(mesh["vertices"], "<u2").reshape(-1, 3)
        faces = _decode(mesh["faces"], mesh["face_type"]).reshape(-1, 3)
        assert len(faces) == mesh["display_faces"] and faces.max() < len(vertices)
        for entry in mesh["methods"].values():
            assert len(_decode(entry["saliency"], "<u1")) == len(vertices)


def test_large_meshes_are_simplified_for_display_only():
    mesh = icosphere(5)  # 20,480 faces
    vertices, faces, origin = display_mesh(mesh, DISPLAY_FACES)
    assert len(faces) <= DISPLAY_FACES and origin.shape == (len(vertices),) and origin.max() < mesh.n_vertices
    # every display vertex shows a nearby original vertex
    assert np.linalg.norm(vertices - mesh.vertices[origin], axis=1).max() < 0.1
    small = icosphere(2)
    assert display_mesh(small, DISPLAY_FACES)[1] is small.faces


def test_sort_keys_read_the_displayed_number():
    assert sort_key("0.593 [0.550, 0.630] †") == 0.593
    assert sort_key("−0.022 [−0.045, +0.001]") == -0.022
    assert sort_key("+0.163") == 0.163
    assert sort_key("n/a") is None and sort_key("–") is None


def test_page_fetches_nothing_and_no_html_skips_it(run_dir, tmp_path):
    page = (run_dir / "report" / "index.html").read_text()
    sources = re.findall(r'<script src="([^"]+)"', page)
    assert sources and all((run_dir / "report" / s).is_file() for s in sources)
    assert "http://" not in page.split('id="payload"')[0] and "https://" not in page.split('id="payload"')[0]
    for image in payload_of(run_dir / "report" / "index.html")["figures"]:
        assert (run_dir / "report" / image["src"]).is_file()
    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy, ignore=shutil.ignore_patterns("report"))
    assert bench_main(["report", str(copy), "--no-html"]) == 0
    assert (copy / "report" / "report.md").exists() and not (copy / "report" / "index.html").exists()


def test_page_without_the_dataset_still_shows_tables(run_dir, tmp_path):
    copy = tmp_path / "moved"
    shutil.copytree(run_dir, copy, ignore=shutil.ignore_patterns("report"))
    info = json.loads((copy / "run.json").read_text())
    info["config"]["dataset"] = "folder"
    info["config"]["data_root"] = str(tmp_path / "gone")
    (copy / "run.json").write_text(json.dumps(info))
    assert bench_main(["report", str(copy)]) == 0
    data = payload_of(copy / "report" / "index.html")
    assert data["tables"] and not data["meshes"] and "could not be rebuilt" in data["meshes_note"]


# ----------------------------------------------------------------------------- in a browser
def _browser():
    """(playwright module, chromium path), or a skip naming what is missing."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("no chromium on PATH (make test installs Debian's chromium where apt-get can)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (pip install -e '.[dev]')")
    return sync_playwright, chromium


def test_page_in_headless_chromium(run_dir, tmp_path):
    sync_playwright, chromium = _browser()
    page_path = run_dir / "report" / "index.html"
    problems = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium,
                                    args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader"])
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: problems.append(str(e)))
        page.goto(page_path.resolve().as_uri())
        page.wait_for_selector("body[data-ready=true]", timeout=30_000)
        page.screenshot(path=str(tmp_path / "page.png"), full_page=True)

        rows = page.eval_on_selector_all("#table-table1 tbody tr[data-method]", "rs => rs.map(r => r.dataset.method)")
        assert sorted(rows) == ["curvature", "msg", "random"]  # a row per method
        # the notes' inline Markdown is rendered, never shown raw
        lines = page.eval_on_selector_all(".table-block p.note, .table-block p.intro",
                                          "ps => ps.map(p => p.textContent)")
        assert lines and not [t for t in lines if "**" in t or "`" in t]
        assert page.eval_on_selector_all(".table-block p strong, .table-block p code", "ns => ns.length") > 0

        def f1_keys():
            return page.eval_on_selector_all(
                "#table-table1 tbody tr[data-method]",
                "rs => rs.map(r => parseFloat(r.cells[1].dataset.key))")

        before = f1_keys()
        page.click("#table-table1 thead th:nth-child(2)")
        descending = f1_keys()
        assert descending == sorted(before, reverse=True) and descending != before
        page.click("#table-table1 thead th:nth-child(2)")
        assert f1_keys() == sorted(before)

        meshes = page.eval_on_selector_all("#mesh-select option", "os => os.map(o => o.value)")
        page.select_option("#mesh-select", meshes[-1])
        page.wait_for_function("document.querySelector('#viewer')._fullData !== undefined")
        drawn = page.evaluate("""() => {
            const gd = document.getElementById('viewer');
            const canvas = gd.querySelector('canvas');
            return {type: gd._fullData[0].type, canvas: !!canvas,
                    webgl: !!(canvas && (canvas.getContext('webgl') || canvas.getContext('webgl2'))),
                    caption: document.getElementById('mesh-caption').textContent};
        }""")
        assert drawn["type"] == "mesh3d" and drawn["canvas"] and drawn["webgl"]
        assert drawn["caption"].startswith(meshes[-1])

        # a drag turns the view, and switching method keeps the camera the user left
        def eye():
            return page.evaluate("document.getElementById('viewer')._fullLayout.scene.camera.eye")

        start = eye()
        page.locator("#viewer").scroll_into_view_if_needed()
        box = page.locator("#viewer").bounding_box()
        cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        page.mouse.move(cx, cy)
        page.mouse.down()
        page.mouse.move(cx + 120, cy + 40, steps=8)
        page.mouse.up()
        page.wait_for_timeout(300)
        turned = eye()
        assert turned != pytest.approx(start)
        page.select_option("#method-select", "msg")
        assert eye() == pytest.approx(turned)
        shown = page.eval_on_selector_all("#mesh-scores tr.shown", "rs => rs.map(r => r.dataset.method)")
        assert shown == ["msg"]

        # the search narrows the mesh list by id or category
        category = page.eval_on_selector("#mesh-select option", "o => o.textContent.split(' · ')[1].trim()")
        page.fill("#mesh-search", category)
        visible = page.eval_on_selector_all("#mesh-select option:not([hidden])", "os => os.map(o => o.textContent)")
        assert visible and all(category in v for v in visible) and len(visible) < len(meshes)
        page.locator("#meshes").screenshot(path=str(tmp_path / "mesh_browser.png"))
        browser.close()
    assert not problems, problems
    assert (tmp_path / "page.png").stat().st_size > 10_000


def test_open_hands_the_page_to_the_default_browser(run_dir, monkeypatch, capsys):
    import webbrowser

    opened = []
    monkeypatch.setattr(webbrowser, "open", lambda url: opened.append(url) or False)
    assert bench_main(["report", str(run_dir), "--open"]) == 0
    assert opened == [(run_dir / "report" / "index.html").resolve().as_uri()]
    assert "no browser found here; open" in capsys.readouterr().err


def test_every_figure_reserves_its_box_before_it_loads(run_dir):
    """Lazily loaded figures carry their pixel size, so the mesh browser below them never moves
    while the reader drags it (a figure arriving late used to shift it by hundreds of pixels)."""
    figures = payload_of(run_dir / "report" / "index.html")["figures"]
    assert figures
    for figure in figures:
        assert figure["width"] > 100 and figure["height"] > 100, figure
