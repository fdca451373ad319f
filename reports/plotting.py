"""Drawing shared by every figure module of the reports: the Agg backend, the report's PNG
resolution (`save_figure`), one colour per method across figures (`method_colours`) and a mesh
panel with its saliency, GT and predicted points in the mesh's PCA frame (`draw_shown`)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

DPI = 120
VIEW = {"elev": 22.0, "azim": -60.0}


def save_figure(fig, out_path) -> Path:
    """Write a figure as PNG at the report's resolution and close it."""
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_path, dpi=DPI)
    plt.close(fig)
    return out_path

def method_colours(methods: list[str]) -> dict:
    """{method: RGBA colour} in the given order, so a method keeps its colour across figures:
    tab10 for up to 10 methods, tab10 then tab20's lighter shades beyond (`--methods all` has 12),
    so no two methods share a colour below 20."""
    methods = list(dict.fromkeys(methods))
    palette = [plt.get_cmap("tab10")(i) for i in range(10)] + [plt.get_cmap("tab20")(2 * i + 1) for i in range(10)]
    return {m: palette[i % len(palette)] for i, m in enumerate(methods)}


def pca_view(vertices: np.ndarray):
    """The view frame of a mesh from its vertices (V, 3): a function taking points (k, 3) to
    (k, 3) in the mesh's PCA frame, largest spread on z (up), second on x, smallest on y
    (towards the camera), each axis signed so that its heaviest tail is positive."""
    vertices = np.asarray(vertices, np.float64)
    centre = vertices.mean(axis=0)
    centred = vertices - centre
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    signs = np.sign(((centred @ vt.T) ** 3).sum(axis=0))
    signs[signs == 0] = 1
    rotation = (vt.T * signs)[:, [1, 2, 0]]
    return lambda points: (np.asarray(points, np.float64).reshape(-1, 3) - centre) @ rotation


def draw_shown(ax, sample_mesh, shown, saliency, gt, pred, cmap) -> None:
    """Draw display mesh `shown` (`reports.display.DisplayMesh` of `sample_mesh`) in the mesh's
    PCA frame: `saliency` (V,) min-max normalised per original vertex, GT and predicted original
    vertex ids (k,) at their points on the drawn surface."""
    view = pca_view(sample_mesh.vertices)
    _draw_mesh(ax, view(shown.vertices), shown.faces, shown.field(saliency),
               view(shown.surface_points(sample_mesh, gt)), view(shown.surface_points(sample_mesh, pred)), cmap)


def _draw_mesh(ax, vertices, faces, saliency, gt, pred, cmap) -> None:
    """vertices (n, 3), faces (m, 3), saliency (n,) in [0, 1]; gt and pred: (k, 3) positions."""
    tri = vertices[faces]
    face_val = saliency[faces].mean(axis=1)
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True) + 1e-12
    light = np.array([-0.4, -0.7, 0.6])
    light /= np.linalg.norm(light)
    shade = 0.45 + 0.55 * np.abs(normals @ light)
    colours = cmap(face_val)
    colours[:, :3] *= shade[:, None]
    ax.add_collection3d(Poly3DCollection(tri, facecolors=colours, edgecolors="none", linewidths=0))
    if len(gt):
        p = np.asarray(gt, np.float64).reshape(-1, 3)
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=42, c="red", marker="o", edgecolors="white", linewidths=0.8,
                   depthshade=False, zorder=5)
    if len(pred):
        p = np.asarray(pred, np.float64).reshape(-1, 3)
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=55, c="cyan", marker="x", linewidths=1.8, depthshade=False,
                   zorder=6)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    centre, half = (lo + hi) / 2, (hi - lo).max() / 2
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
        setter(c - half, c + half)
    ax.set_box_aspect((1, 1, 1), zoom=1.3)
    ax.view_init(**VIEW)
    ax.set_axis_off()


def draw_stored_panel(ax, run_root: Path, method: str, seed: int, stored_id: str, sample, shown, pred: np.ndarray,
                      cmap, *, missing_title: str, fontsize: float) -> bool:
    """Draw into the 3-D axes `ax` the stored map of `method` at `seed` on mesh `stored_id`
    (min-max normalised, `bench.store.RunStore.load_saliency`) on display mesh `shown` of
    `sample`, with its GT and the predicted vertex ids `pred` (k,); when the run folder holds no
    such map, turn the panel off under `missing_title`. True when a map was drawn."""
    from bench.store import RunStore

    saliency = RunStore(run_root).load_saliency(method, seed, stored_id, sample.mesh.n_vertices, normalised=True,
                                                warn=False)
    if saliency is None:
        ax.set_axis_off()
        ax.set_title(missing_title, fontsize=fontsize)
        return False
    draw_shown(ax, sample.mesh, shown, saliency, np.asarray(sample.gt_points, dtype=np.int64), pred, cmap)
    return True
