"""Methods from outside the suite, by name: entry-point plugins and ``package.module:Class`` references.

- **Entry points**: an installed distribution that declares, in its pyproject.toml,

      [project.entry-points."schelling_bench.methods"]
      my-method = "mypackage.saliency:MyMethod"

  adds ``my-method`` to `bench ls` (with the distribution and version it comes from) and to
  ``--methods all+plugins`` (never to ``all``: the paper's table stays the paper's). Discovery
  imports each plugin once per process; one that fails to import, or whose target is not a
  class, is left out with one warning line naming it, and the built-in methods work as before.
- **References**: ``--methods mypackage.saliency:MyMethod[option=value]`` runs any importable
  class without installing anything.

A plugin class is a method as `methods.base.Method` describes it: ``predict(mesh) -> (V,)``,
``fit``, ``config()``; `description` (or its docstring's first line) is what `bench ls` shows.
A learned plugin derives from `methods.learning.method.LearnedMethod` with its own network
(``class Mine(LearnedMethod, inputs="dgcnn", loss="bce", network=build)``, docs/methods.md) and
is trained by the shared trainer like the built-in networks.

`plugin_identity` (the distribution and version, and the SHA-256 of the class's source file and,
for a learned plugin, of its network's module) is recorded with every unit a plugin computes; a
run folder recomputes a plugin unit whose identity changed instead of keeping it, and one it did
not finish (its stored maps and checkpoints carry no identity). Edits to other modules a plugin
imports are not seen: bump the distribution's version. A plugin's name must be letters, digits
and ``. _ + -`` (it names a run's files), and not one of the ``--methods`` groups.
"""
from __future__ import annotations

import hashlib
import importlib
import inspect
import re
import warnings
from collections.abc import Collection
from importlib import metadata
from pathlib import Path

from methods.spec import MethodSpec

METHOD_GROUP = "schelling_bench.methods"
# a plugin's name becomes file and folder names of a run and an entry of --methods lists
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+-]*$")
RESERVED = ("all", "capacity", "plugins", "all+plugins")  # the --methods groups

_DISCOVERED: dict[str, MethodSpec] | None = None
_BROKEN: dict[str, str] = {}  # plugin name -> why it was left out
_REFERENCES: dict[str, MethodSpec] = {}
_DISTRIBUTIONS: dict[str, tuple[str, str]] = {}  # target -> (distribution, version)


class PluginWarning(UserWarning):
    """A plugin that could not be loaded (named, with why); the run goes on without it."""


def is_reference(name: str) -> bool:
    """``package.module:Class``: a class named by its import path rather than a registered name."""
    return ":" in name


def _spec_of(name: str, target: str, cls: type, source: str) -> MethodSpec:
    """The registry line of a plugin class: learned when it trains (`needs_training`), with the
    network and loss a `LearnedMethod` declares."""
    doc = (inspect.getdoc(cls) or "").strip()
    description = str(getattr(cls, "description", "") or (doc.splitlines()[0] if doc else name))
    learned = bool(getattr(cls, "needs_training", False))
    return MethodSpec(name, target, description, learned=learned, in_all=False,
                      loss=(getattr(cls, "loss_kind", None) or None) if learned else None,
                      architecture=(getattr(cls, "model_kind", None) or None) if learned else None, source=source)


def _import_class(target: str) -> type:
    """The class at ``module:Class``; ImportError, AttributeError or TypeError (one line) when absent."""
    module_name, _, attribute = target.partition(":")
    if not module_name or not attribute:
        raise TypeError(f"{target!r} is not of the form package.module:Class")
    obj = importlib.import_module(module_name)
    for part in attribute.split("."):
        obj = getattr(obj, part)
    if not isinstance(obj, type) or not callable(getattr(obj, "predict", None)):
        raise TypeError(f"{target} is not a method class (a class with predict(mesh))")
    return obj


def discovered(taken: Collection[str] = ()) -> dict[str, MethodSpec]:
    """{name: spec} of the entry-point plugins that load, discovered once per process (a name in
    `taken`, the built-in methods', is refused); each one that does not is warned about once
    (`PluginWarning`) and left out (`broken`). `methods.registry.installed_plugins` passes the
    built-in names."""
    global _DISCOVERED
    if _DISCOVERED is None:
        found: dict[str, MethodSpec] = {}
        for point in sorted(metadata.entry_points(group=METHOD_GROUP), key=lambda p: p.name):
            dist = point.dist.name if point.dist is not None else "?"
            version = point.dist.version if point.dist is not None else "?"
            where = f"{dist} {version}"
            if point.name in taken or point.name in found or point.name in RESERVED:
                _BROKEN[point.name] = f"plugin {point.name} ({point.value}, from {where}): the name is taken; left out"
            elif not _NAME.match(point.name):
                _BROKEN[point.name] = (f"plugin {point.name!r} ({point.value}, from {where}): a name must be letters, "
                                       f"digits and . _ + - (it names files of a run); left out")
            else:
                try:
                    cls = _import_class(point.value)
                except Exception as exc:  # any failure of a plugin's import is the plugin's, named
                    first = str(exc).splitlines()[0] if str(exc) else ""
                    _BROKEN[point.name] = (f"plugin {point.name} ({point.value}, from {where}) does not load: "
                                           f"{type(exc).__name__}: {first}; left out")
                else:
                    found[point.name] = _spec_of(point.name, point.value, cls, f"plugin: {where}")
                    _DISTRIBUTIONS[point.value] = (dist, version)
            if point.name in _BROKEN:
                warnings.warn(_BROKEN[point.name], PluginWarning, stacklevel=2)
        _DISCOVERED = found
    return _DISCOVERED


def broken(taken: Collection[str] = ()) -> dict[str, str]:
    """{plugin name: why it was left out} of this process's discovery."""
    discovered(taken)
    return dict(_BROKEN)


def reference_spec(name: str) -> MethodSpec:
    """The spec of a ``package.module:Class`` reference, imported once; ValueError (one line)
    naming the reference when it does not import."""
    if name not in _REFERENCES:
        try:
            cls = _import_class(name)
        except Exception as exc:  # the reference's own import error, named
            first = str(exc).splitlines()[0] if str(exc) else ""
            raise ValueError(f"method {name}: cannot be loaded ({type(exc).__name__}: {first})") from None
        _REFERENCES[name] = _spec_of(name, name, cls, f"module {name.partition(':')[0]}")
    return _REFERENCES[name]


def plugin_identity(spec: MethodSpec) -> dict | None:
    """{"target", "distribution", "version", "source_sha256"} of a plugin or reference (None for a
    built-in method): what a run folder checks before it keeps a unit the plugin computed."""
    if spec.source == "built-in":
        return None
    cls = _import_class(spec.target)
    digest = hashlib.sha256()
    for obj in (cls, *_network_builder(cls)):  # a learned plugin's network module counts too
        source = inspect.getsourcefile(obj)
        digest.update(Path(source).read_bytes() if source else repr(obj).encode())
    dist, version = _DISTRIBUTIONS.get(spec.target, (None, None))
    if dist is None:
        dist, version = _distribution_of(cls)
    return {"target": spec.target, "distribution": dist, "version": version, "source_sha256": digest.hexdigest()}


def _network_builder(cls: type) -> list:
    """The module of a learned plugin's own network (`LearnedMethod` ``network=``), [] otherwise."""
    target = getattr(cls, "network_target", None)
    if not target:
        return []
    return [importlib.import_module(str(target).partition(":")[0])]


def _distribution_of(cls: type) -> tuple[str | None, str | None]:
    """(distribution, version) that installs the top-level package of `cls`, (None, None) when none does."""
    top = cls.__module__.partition(".")[0]
    names = metadata.packages_distributions().get(top, [])
    if not names:
        return None, None
    return names[0], metadata.version(names[0])


def forget() -> None:
    """Discover again on next use (after installing or removing a plugin in this process)."""
    global _DISCOVERED
    _DISCOVERED = None
    _BROKEN.clear()
    _REFERENCES.clear()
    _DISTRIBUTIONS.clear()
