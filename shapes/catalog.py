"""The datasets the suite reads, by name, each with a one-line description.

Datasets from outside the suite: an installed distribution that declares an entry point in the
group ``schelling_bench.datasets`` (``my-scans = "mypackage.data:load"``) adds ``my-scans``;
the target is a function ``load(data_root, *, progress=None) -> list[Sample]``. A plugin that
fails to import is named in one warning line and left out (`plugin_datasets`).
"""
from __future__ import annotations

import difflib
from collections.abc import Callable, Collection, Iterator
from dataclasses import dataclass
from pathlib import Path

from shapes.errors import DatasetError
from shapes.sample import Sample


@dataclass(frozen=True)
class DatasetSpec:
    name: str
    description: str
    needs_root: bool
    source: str = "built-in"  # or "plugin: <distribution> <version>"
    target: str | None = None  # a plugin's loader, "module:function"


DATASET_GROUP = "schelling_bench.datasets"
_PLUGIN_DATASETS: dict[str, DatasetSpec] | None = None


def plugin_datasets() -> dict[str, DatasetSpec]:
    """{name: spec} of the installed dataset plugins that load (module docstring), found once per
    process; one that does not import, or takes a built-in name, is warned about and left out."""
    global _PLUGIN_DATASETS
    if _PLUGIN_DATASETS is None:
        import importlib
        import inspect
        import warnings
        from importlib import metadata

        found: dict[str, DatasetSpec] = {}
        for point in sorted(metadata.entry_points(group=DATASET_GROUP), key=lambda p: p.name):
            where = f"{point.dist.name} {point.dist.version}" if point.dist is not None else "?"
            try:
                if point.name in DATASETS or point.name == "synthetic":
                    raise ValueError("the name is a built-in dataset's")
                module_name, _, attribute = point.value.partition(":")
                loader = getattr(importlib.import_module(module_name), attribute)
                if not callable(loader):
                    raise TypeError(f"{point.value} is not a function")
            except Exception as exc:  # any failure of a plugin is the plugin's, named
                first = str(exc).splitlines()[0] if str(exc) else ""
                warnings.warn(f"dataset plugin {point.name} ({point.value}, from {where}) does not load: "
                              f"{type(exc).__name__}: {first}; left out", stacklevel=2)
                continue
            doc = (inspect.getdoc(loader) or point.name).splitlines()[0]
            found[point.name] = DatasetSpec(point.name, doc, True, source=f"plugin: {where}", target=point.value)
        _PLUGIN_DATASETS = found
    return _PLUGIN_DATASETS


DEFAULT_SYNTHETIC = "synthetic-v3"  # what `--dataset synthetic` means (docs/synthetic_v3.md: it passes its gate)
# What a bare "synthetic" in a run record written before v2 existed means (see recorded_dataset).
LEGACY_SYNTHETIC = "synthetic-v1"

DATASETS: dict[str, DatasetSpec] = {spec.name: spec for spec in (
    DatasetSpec("synthetic-v3", "embedded default (`synthetic`): 400 generated shapes in the real collection's 20 "
                                "classes, landmarks from a simulated annotation study (24 annotators, consensus "
                                "points with vote counts and click distributions) sized by the real classes' GT "
                                "counts, articulated poses, small features and extremities people ignore; options "
                                "[gt=rules, poses=v2] (deterministic, no download)", False),
    DatasetSpec("synthetic-v2", "400 generated shapes in 16 real-like classes, canonical pose, interior landmarks, "
                                "real-like resolution and triangles (the default before v3); options "
                                "[pose=random, landmarks=extremities, resolution=v1|real-size] (deterministic, no "
                                "download)",
                False),
    DatasetSpec("synthetic-v1", "the first embedded set: 400 generated shapes in 6 categories, random pose, "
                                "extremity landmarks (kept so that older runs stay comparable)", False),
    DatasetSpec("schelling2012", "Chen et al. 2012 Schelling points on the SHREC 2007 watertight meshes "
                                 "(--data-root: your SchellingData copy)", True),
    DatasetSpec("shrec07-bim", "SHREC 2007 watertight meshes with BIM feature points "
                               "(--data-root: folder with Meshes/ and Corrs/)", True),
    DatasetSpec("keypointnet", "KeypointNet (You et al. 2020): human keypoints on 8k ShapeNet models in 16 "
                               "categories; download from github.com/qq456cvb/KeypointNet (Google Drive / "
                               "OneDrive links; MIT licence in the repo, ShapeNet terms for the meshes) "
                               "(--data-root: folder with annotations/ and ShapeNetCore.v2.ply/; option "
                               "[category=chair+table])", True),
    DatasetSpec("teethland", "3DTeethLand (MICCAI 2024): dental landmarks on Teeth3DS intraoral scans; from the "
                             "challenge's data release (Teeth3DS+, CC BY-NC-ND 4.0), never bundled "
                             "(--data-root: folder with <id>_<jaw>.obj and <id>_<jaw>__kpt.json)", True),
    DatasetSpec("folder", "any folder of OBJ/OFF/PLY/STL meshes; <stem>.pid files give GT if present", True),
)}
# Datasets other than the synthetic ones that take options: {name: known option keys}.
DATASET_OPTIONS = {"keypointnet": ("category", "exact"), "teethland": ("exact",)}
SYNTHETIC_OPTIONS = {"synthetic-v2": "pose, landmarks, resolution", "synthetic-v3": "gt, poses"}


def parse_dataset_ref(ref: str) -> tuple[str, dict]:
    """Split "name[key=value,...]" into the dataset name and its options, resolving the alias
    "synthetic" to DEFAULT_SYNTHETIC and checking the name and the options.

    ``synthetic[gt=rules]`` -> ``("synthetic-v3", {"gt": "rules"})``;
    ``keypointnet[category=table+chair]`` -> ``("keypointnet", {"category": "chair+table"})``."""
    ref = ref.strip()
    name, options = ref, {}
    if ref.endswith("]") and "[" in ref:
        name, _, body = ref[:-1].partition("[")
        for item in filter(None, (part.strip() for part in body.split(","))):
            key, sep, value = item.partition("=")
            if not sep:
                raise DatasetError(f"dataset {ref!r}: expected key=value, got {item!r}")
            options[key.strip()] = value.strip()
    name = DEFAULT_SYNTHETIC if name == "synthetic" else name
    if name not in DATASETS and name not in plugin_datasets():
        known = [*DATASETS, *plugin_datasets()]
        close = difflib.get_close_matches(name, [*known, "synthetic"], n=2)
        raise DatasetError(f"unknown dataset {name!r}" + (f"; did you mean {', '.join(close)}?" if close else "")
                           + f" (known: synthetic, {', '.join(known)})")
    if name in plugin_datasets():
        if options:
            raise DatasetError(f"dataset {ref!r}: a plugin dataset takes no options")
        return name, options
    if options and name in DATASET_OPTIONS:
        return name, _real_dataset_options(ref, name, options)
    if options and name not in SYNTHETIC_OPTIONS:
        raise DatasetError(f"dataset {ref!r}: only {', '.join(SYNTHETIC_OPTIONS)} take options "
                           f"(and keypointnet: category=, exact=; teethland: exact=)")
    if options:
        from shapes.synthetic.dataset import options_type

        try:
            options_type(int(name[-1]))(**options)
        except (TypeError, ValueError) as exc:
            known = SYNTHETIC_OPTIONS[name]
            raise DatasetError(f"dataset {ref!r}: {exc}" if isinstance(exc, ValueError)
                               else f"dataset {ref!r}: unknown option (known: {known})") from None
    return name, options


def _real_dataset_options(ref: str, name: str, options: dict) -> dict:
    """The options of a real dataset (`DATASET_OPTIONS`) checked and spelled one way each."""
    unknown = sorted(set(options) - set(DATASET_OPTIONS[name]))
    if unknown:
        raise DatasetError(f"dataset {ref!r}: unknown option {', '.join(unknown)} "
                           f"(known: {', '.join(DATASET_OPTIONS[name])})")
    if "category" in options:  # one spelling per set: "chair+table", sorted
        names = sorted({c.strip().lower() for c in options["category"].split("+") if c.strip()})
        if not names:
            raise DatasetError(f"dataset {ref!r}: category= needs a name (category=chair+table)")
        options["category"] = "+".join(names)
    if "exact" in options:  # annotated points inserted as vertices (shapes.keypointnet)
        value = options["exact"].lower()
        if value not in ("true", "false", "on", "off"):
            raise DatasetError(f"dataset {ref!r}: exact= takes true or false, got {options['exact']!r}")
        options["exact"] = "true" if value in ("true", "on") else "false"
        if options["exact"] == "false":  # the default: the same dataset as without the option
            del options["exact"]
    return options


def canonical_dataset(ref: str) -> str:
    """The name a run records: the alias resolved, options sorted (``synthetic-v2[pose=random]``)."""
    name, options = parse_dataset_ref(ref)
    return name + (f"[{','.join(f'{k}={options[k]}' for k in sorted(options))}]" if options else "")


def recorded_dataset(ref: str) -> str:
    """The dataset a run record names: before v2, records said "synthetic" for v1."""
    return LEGACY_SYNTHETIC if ref == "synthetic" else ref


def load_samples(name: str, *, data_root: str | Path | None = None, n_shapes: int = 400, seed: int = 0,
                 cache=None, progress: Callable | None = None, map_fn: Callable | None = None,
                 mesh_ids: Collection[str] | None = None) -> list[Sample]:
    """All samples of a dataset, or those of `mesh_ids`.

    Args:
        name: a key of DATASETS, "synthetic" (DEFAULT_SYNTHETIC), or synthetic-v2 with options
            ("synthetic-v2[pose=random]", see parse_dataset_ref), or keypointnet with categories
            ("keypointnet[category=chair+table]").
        data_root: folder of the real data (required by datasets with needs_root).
        n_shapes, seed: synthetic dataset size and generator seed.
        cache: optional object with `get_or_compute(key: dict, compute)` (see bench.cache).
        progress: optional tqdm-like wrapper for long loops.
        map_fn: optional `map_fn(fn, items) -> list` for generated datasets (worker processes).
        mesh_ids: optional collection of mesh ids: only those samples are returned (in dataset
            order; ids the dataset lacks are left out). The datasets of one file per mesh
            (schelling2012, folder) then read only those files; the others load everything and
            filter.
    """
    return list(iter_samples(name, data_root=data_root, n_shapes=n_shapes, seed=seed, cache=cache,
                             progress=progress, map_fn=map_fn, mesh_ids=mesh_ids))


def iter_samples(name: str, *, data_root: str | Path | None = None, n_shapes: int = 400, seed: int = 0,
                 cache=None, progress: Callable | None = None, map_fn: Callable | None = None,
                 mesh_ids: Collection[str] | None = None) -> Iterator[Sample]:
    """`load_samples`'s samples one at a time, in the same order: the built-in datasets read or make
    each mesh when its sample is asked for (`map_fn` may then return a lazy iterable), so a caller
    that keeps only what it needs of each holds one mesh at a time. A plugin's loader gives its
    list (or iterable) as it is."""
    wanted = None if mesh_ids is None else {str(m) for m in mesh_ids}
    samples = _iter(name, data_root=data_root, n_shapes=n_shapes, seed=seed, cache=cache, progress=progress,
                    map_fn=map_fn, wanted=wanted)
    return samples if wanted is None else (s for s in samples if s.mesh_id in wanted)


def _iter(name: str, *, data_root, n_shapes: int, seed: int, cache, progress, map_fn, wanted) -> Iterator[Sample]:
    name, options = parse_dataset_ref(name)
    plugin = plugin_datasets().get(name)
    if plugin is not None:
        if data_root is None:
            raise DatasetError(f"dataset {name!r} needs --data-root DIR")
        import importlib

        module_name, _, attribute = str(plugin.target).partition(":")
        return iter(getattr(importlib.import_module(module_name), attribute)(data_root, progress=progress))
    if DATASETS[name].needs_root and data_root is None:
        raise DatasetError(f"dataset {name!r} needs --data-root DIR")
    if name in ("synthetic-v1", "synthetic-v2", "synthetic-v3"):
        from shapes.synthetic.dataset import iter_synthetic

        return iter_synthetic(n_shapes=n_shapes, seed=seed, cache=cache, progress=progress,
                              version=int(name[-1]), options=options, map_fn=map_fn)
    if name == "schelling2012":
        from shapes.chen2012 import iter_chen2012

        return iter_chen2012(data_root, progress=progress, mesh_ids=wanted)
    if name == "shrec07-bim":
        from shapes.shrec07_bim import iter_shrec07_bim

        return iter_shrec07_bim(data_root, progress=progress)
    if name == "keypointnet":
        from shapes.keypointnet import iter_keypointnet

        categories = options["category"].split("+") if "category" in options else None
        return iter_keypointnet(data_root, categories=categories, progress=progress,
                                exact=options.get("exact") == "true")
    if name == "teethland":
        from shapes.teethland import iter_teethland

        return iter_teethland(data_root, progress=progress, exact=options.get("exact") == "true")
    from shapes.mesh_folder import iter_mesh_folder

    return iter_mesh_folder(data_root, progress=progress, mesh_ids=wanted)
