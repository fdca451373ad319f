"""The one registry of methods: name -> lazily imported "module:Class".

Nothing here imports a method module until it is asked for, so `bench ls` or a run of the
classical methods never imports torch. To add a method to the suite, add one `MethodSpec`
line; to add one without forking it, install a plugin or name its class
(``package.module:Class``): `methods.plugins`.
"""
from __future__ import annotations

import difflib
import importlib

from methods.spec import MethodSpec

_SPECS: tuple[MethodSpec, ...] = (
    MethodSpec("random", "methods.random_saliency:RandomSaliency",
               "uniform random saliency, seeded: the chance floor", floor="chance"),
    MethodSpec("centroid", "methods.floors:CentroidDistance",
               "distance from the area-weighted centroid: a floor that ignores local shape", floor="prior"),
    MethodSpec("agd", "methods.floors:AverageGeodesicDistance",
               "average geodesic distance from 32 farthest-point sources (Katz et al. 2005): an extremity floor",
               floor="prior"),
    MethodSpec("curvature", "methods.curvature_saliency:CurvatureSaliency",
               "absolute angle-deficit Gaussian curvature, lightly smoothed"),
    MethodSpec("msg", "methods.msg:MeshSaliency", "Lee et al. 2005 mesh saliency: multi-scale DoG of mean curvature"),
    MethodSpec("sp", "methods.sp:SpectralSaliency", "Song et al. 2014 spectral saliency, log-Laplacian irregularity"),
    MethodSpec("schellingformer", "methods.schellingformer:SchellingFormer",
               "SchellingFormer: Laplacian-guided Point Transformer U-Net on face tokens", learned=True,
               loss="region", architecture="schellingformer"),
    MethodSpec("schellingformer-bce", "methods.schellingformer:SchellingFormerBCE",
               "SchellingFormer on the plain baselines' target: per-point BCE on GT vertices", learned=True,
               loss="bce", architecture="schellingformer"),
    MethodSpec("pointnet2", "methods.pointnet2_method:PointNet2",
               "PointNet++ SSG per-vertex regressor, per-point BCE on GT vertices", learned=True,
               loss="bce", architecture="pointnet2"),
    MethodSpec("dgcnn", "methods.dgcnn_method:DGCNN",
               "DGCNN (k=20) per-vertex regressor, per-point BCE on GT vertices", learned=True,
               loss="bce", architecture="dgcnn"),
    MethodSpec("pointnet2-sphm", "methods.pointnet2_method:PointNet2SPHM",
               "PointNet++ SSG regressing the GT heat map, region-aware loss (SPHM)", learned=True,
               loss="region", architecture="pointnet2"),
    MethodSpec("dgcnn-sphm", "methods.dgcnn_method:DGCNNSPHM",
               "DGCNN (k=20) regressing the GT heat map, region-aware loss (SPHM)", learned=True,
               loss="region", architecture="dgcnn"),
    MethodSpec("meshcnn", "methods.meshcnn_method:MeshCNN",
               "MeshCNN (edge convolutions and pooling, U-Net) per-vertex regressor, per-point BCE on GT vertices",
               learned=True, loss="bce", architecture="meshcnn"),
    MethodSpec("meshcnn-sphm", "methods.meshcnn_method:MeshCNNSPHM",
               "DS-Net-style: MeshCNN under the region loss, regressing the GT heat map (SPHM)", learned=True,
               loss="region", architecture="meshcnn"),
)

REGISTRY: dict[str, MethodSpec] = {spec.name: spec for spec in _SPECS}

# The learned methods' training profiles (methods.learning.config.PROFILES), named here so that a
# command line can be checked without importing torch (a test keeps the two equal).
LEARNING_PROFILES = ("paper", "quick", "tiny")


class UnknownMethodError(KeyError):
    def __str__(self) -> str:  # KeyError quotes its message; show it plainly
        return str(self.args[0])


def installed_plugins() -> dict[str, MethodSpec]:
    """{name: spec} of the installed entry-point plugins that load (`methods.plugins`); a plugin
    may not take a built-in method's name."""
    from methods import plugins

    return plugins.discovered(taken=REGISTRY)


def plugin_problems() -> dict[str, str]:
    """{plugin name: why it was left out} (a failed import, a taken name)."""
    from methods import plugins

    return plugins.broken(taken=REGISTRY)


def method_names(*, include_hidden: bool = False) -> list[str]:
    """Names in registry order; `all` expands to those with in_all."""
    return [s.name for s in _SPECS if include_hidden or s.in_all]


def parse_method_ref(ref: str) -> tuple[str, dict]:
    """Split "name[key=value,...]" into the registered name and its options.

    Values "on"/"off"/"true"/"false" become booleans, numbers become numbers, anything else
    stays a string: ``schellingformer[features=xyz,laplacian=off]`` ->
    ``("schellingformer", {"features": "xyz", "laplacian": False})``.
    """
    import json

    ref = ref.strip()
    if not ref.endswith("]") or "[" not in ref:
        return ref, {}
    base, _, body = ref[:-1].partition("[")
    options = {}
    for item in filter(None, (part.strip() for part in body.split(","))):
        key, sep, value = item.partition("=")
        if not sep:
            raise UnknownMethodError(f"method variant {ref!r}: expected key=value, got {item!r}")
        lowered = value.strip().lower()
        parsed: object
        if lowered in ("on", "true"):
            parsed = True
        elif lowered in ("off", "false"):
            parsed = False
        else:
            try:
                parsed = json.loads(value)
            except json.JSONDecodeError:
                parsed = value.strip()
        options[key.strip()] = parsed
    return base.strip(), options


def variant_name(base: str, options: dict) -> str:
    """Inverse of `parse_method_ref`, keys in the given order."""
    if not options:
        return base
    text = ",".join(f"{k}={('on' if v else 'off') if isinstance(v, bool) else v}" for k, v in options.items())
    return f"{base}[{text}]"


def get_spec(name: str) -> MethodSpec:
    """The spec of a built-in method, an entry-point plugin or a ``package.module:Class``
    reference (options in brackets ignored); UnknownMethodError (one line) otherwise."""
    from methods import plugins

    name = parse_method_ref(name)[0]
    if name in REGISTRY:
        return REGISTRY[name]
    if plugins.is_reference(name):
        try:
            return plugins.reference_spec(name)
        except ValueError as exc:
            raise UnknownMethodError(str(exc)) from None
    found = installed_plugins()
    if name in found:
        return found[name]
    if name in plugin_problems():
        raise UnknownMethodError(plugin_problems()[name])
    known = [*REGISTRY, *found]
    close = difflib.get_close_matches(name, known, n=3)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    raise UnknownMethodError(f"unknown method {name!r}{hint} (known: {', '.join(known)})") from None


def method_class(name: str):
    """Import and return the class registered under `name` (a built-in, plugin or reference)."""
    spec = get_spec(parse_method_ref(name)[0])
    module_name, _, attribute = spec.target.partition(":")
    cls = importlib.import_module(module_name)
    for part in attribute.split("."):
        cls = getattr(cls, part)
    return cls


def create_method(name: str, **options):
    """Instantiate a registered method with keyword options.

    `seed` is passed only to constructors that take one (a deterministic method needs none).
    """
    import inspect

    name, variant_options = parse_method_ref(name)
    options = {**variant_options, **options}
    cls = method_class(name)
    if "seed" in options:
        parameters = inspect.signature(cls.__init__).parameters
        takes_any = any(p.kind is p.VAR_KEYWORD for p in parameters.values())
        if "seed" not in parameters and not takes_any:
            options = {k: v for k, v in options.items() if k != "seed"}
    return cls(**options)


def method_parameters(name: str) -> dict:
    """{option: default} that `create_method(name, ...)` accepts (None: no default to compare).

    Constructor keywords, plus the fields a method forwards through **kwargs
    (``option_defaults()``, e.g. a learned method's LearnConfig fields)."""
    import inspect

    cls = method_class(parse_method_ref(name)[0])
    params = {}
    for p in list(inspect.signature(cls.__init__).parameters.values())[1:]:
        if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            params[p.name] = None if p.default is p.empty else p.default
    if hasattr(cls, "option_defaults"):
        params.update(cls.option_defaults())
    return params


def _same_kind(value, default) -> bool:
    if default is None:
        return True
    if isinstance(default, bool):
        return isinstance(value, bool)
    if isinstance(default, int):
        return isinstance(value, int) and not isinstance(value, bool)
    if isinstance(default, float):
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if isinstance(default, (tuple, list)):
        return isinstance(value, (tuple, list))
    return isinstance(value, type(default))


def check_method_options(ref: str, options: dict, *, source: str = "--option") -> None:
    """UnknownMethodError (one line) when an option of method `ref` (its variant options and
    `options`) is not one of its parameters, or has the wrong type for its default."""
    name, variant = parse_method_ref(ref)
    get_spec(name)
    params = method_parameters(name)
    for key, value in {**variant, **options}.items():
        label = f"{source} {ref}.{key}" if key in options else f"method variant {ref!r}: {key}"
        if key not in params:
            close = difflib.get_close_matches(key, params, n=2)
            raise UnknownMethodError(f"{label}: {name} has no option {key!r}"
                                     + (f" (did you mean {', '.join(close)}?)" if close else "")
                                     + f"; its options: {', '.join(sorted(params))}")
        if not _same_kind(value, params[key]):
            raise UnknownMethodError(f"{label}={value!r}: expected {type(params[key]).__name__} like its default "
                                     f"{params[key]!r}")


# [suite choice] the capacity-matched group (`--methods capacity`, or `all,capacity`): at the quick
# profile SchellingFormer has 1,223,145 parameters, PointNet++ 243,201 and DGCNN 155,713. Width 0.22
# gives SchellingFormer 243,737 (PointNet++'s size); PointNet++ at width 1.13 has 1,227,671 and DGCNN
# at width 1.6 with a 512-wide embedding 1,230,965 (SchellingFormer's size). The paired table's
# "architecture at equal capacity" group compares them (reports.significance).
CAPACITY_METHODS = (
    "schellingformer-bce[width=0.22]", "pointnet2[width=1.13]", "dgcnn[width=1.6,dgcnn_emb=512]",
    "schellingformer[width=0.22]", "pointnet2-sphm[width=1.13]", "dgcnn-sphm[width=1.6,dgcnn_emb=512]",
)
# the options a capacity variant may set (a variant setting only these is the same network, resized)
CAPACITY_OPTIONS = frozenset({"width", "dgcnn_emb"})


GROUPS = ("all", "capacity", "plugins", "all+plugins")


def _group(group: str) -> list[str]:
    """The methods of one of the --methods `GROUPS`: "all" (every method of `--methods all`),
    "capacity" (the plain learned networks and `CAPACITY_METHODS`), "plugins" (every installed
    plugin that loads, `methods.plugins`) and "all+plugins". The plugins are looked for only when
    a group names them."""
    if group == "all":
        return method_names()
    if group == "capacity":
        return [*(s.name for s in _SPECS if s.learned and s.in_all), *CAPACITY_METHODS]
    installed = list(installed_plugins())
    return installed if group == "plugins" else [*method_names(), *installed]


def resolve_method_list(text: str) -> list[str]:
    """Parse a comma-separated list of names, variants and `GROUPS` into validated names, each
    once, in order."""
    names: list[str] = []
    for part in _split_top_level(text):
        names.extend(_group(part) if part in GROUPS else [part])
    names = list(dict.fromkeys(names))
    for name in names:
        get_spec(name)
    return names


def _split_top_level(text: str) -> list[str]:
    """Split on commas outside brackets: "a,b[x=1,y=2]" -> ["a", "b[x=1,y=2]"]."""
    parts, depth, current = [], 0, ""
    for char in text:
        depth += (char == "[") - (char == "]")
        if char == "," and depth == 0:
            parts.append(current)
            current = ""
        else:
            current += char
    parts.append(current)
    return [p.strip() for p in parts if p.strip()]
