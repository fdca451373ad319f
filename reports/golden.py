"""Golden-number regression checks for a run folder.

A golden file (JSON) holds, per entry, a value and an absolute tolerance, plus the provenance
of the run it was made from (commit, dirty flag, command, date, dataset, config) and the
tolerance policy used to make it. Entries:

- ``<method>/<metric>``: mean over test meshes of f1, tpr, fdr, mde (per-mesh values averaged
  over seeds first, as in `reports.summary.summarise`; MDE over meshes with a match);
- ``<method>/n_meshes`` and ``<method>/n_mde``: how many test meshes (with a match);
- ``<method>/seed<k>/top_percent`` and ``.../min_separation``: the chosen t and d per unit;
- ``split/n_train``, ``split/n_test``: split sizes;
- ``<method>/<kind>@<level>/<metric>``, ``.../n_meshes`` and ``.../n_mde``: the same means on the rows of
  each perturbation the run holds (`bench robustness`), with the same tolerance classes;
- ``<method>/seed<k>/first_loss`` and ``.../first_grad_norm`` (learned units): the training loss
  and gradient norm of the first optimizer step.

What is compared where (docs/reproducibility.md has the measurements):
- Everywhere: every entry of the deterministic methods (their inputs, the synthetic meshes and
  the per-mesh random seeds, are the same bits on every x86-64 SIMD path), the counts and split
  sizes, and the learned units' first step.
- Only where the run used the golden's float kernels (`bench.provenance.float_kernels`: numpy's
  SIMD targets, the BLAS kernel family, torch's CPU capability): the trained learned methods'
  metrics, chosen t and d and match counts. Rounding differences between kernels move the
  weights from the second step on and training amplifies them (tiny profile: F1 0.26 -> 0.04 for
  one network between torch's AVX-512 and default kernels), so elsewhere those entries are
  listed as not compared, never loosened.

Tolerances and how they are chosen, `DEFAULT_TOLERANCES`:
- ``deterministic`` = 1e-9 (absolute) for the metrics of deterministic methods. results.csv
  stores every per-mesh value with ``repr`` so it round-trips exactly; what can move across
  machines is the last bits of float sums (order of summation, heat-method solves around
  1e-12; measured: 0 between numpy's AVX-512, AVX2 and baseline paths) - far below 1e-9 -
  while the smallest real change, one match gained or lost on one mesh of a 12-mesh test
  split, moves mean F1 by about 1e-2.
- ``learned`` = 1e-9 (absolute) for the trained learned metrics, MDE included, on the same
  float kernels: single-threaded training is then bit-for-bit repeatable (measured: equal to
  the last digit between runs), so any difference is a change.
- ``first_loss_relative`` = 1e-4 and ``first_grad_norm_relative`` = 2e-3, relative, for the
  first step's loss and gradient norm: float32 rounding of the forward and backward passes,
  measured at most 4.1e-6 (loss) and 9.3e-5 (gradient norm, SchellingFormer) relative between
  torch's default, AVX2 and AVX-512 kernels; a changed feature, network or loss moves them by
  far more.
- ``counts`` = 0 for integer entries (mesh counts, split sizes) and ``extraction`` = 0 for the
  chosen t and d (grid values: any change is worth seeing).
- Any entry can be overridden: ``tolerances={"overrides": {"msg/*": 1e-6, "pointnet2/f1": 0.05}}``
  (fnmatch patterns; the longest matching pattern wins). The policy is stored in the golden
  file so `--update` keeps it.
"""
from __future__ import annotations

import fnmatch
import json
import math
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import pandas as pd

from bench.store import RunStore
from reports.summary import HEADLINE, summarise
from reports.tables import RunData, report_data

FORMAT = "schelling-bench-golden/1"
DEFAULT_TOLERANCES = {"deterministic": 1e-9, "learned": 1e-9, "first_loss_relative": 1e-4,
                      "first_grad_norm_relative": 2e-3, "counts": 0.0, "extraction": 0.0, "overrides": {}}
RELATIVE = {"first_loss": "first_loss_relative", "first_grad_norm": "first_grad_norm_relative"}
ALWAYS, SAME_KERNELS = "always", "same float kernels"
# config keys that do not change a number (machine-specific paths, devices)
CONFIG_IGNORED = ("data_root", "device", "methods")


@dataclass(frozen=True)
class Difference:
    """One mismatch between a golden file and a run."""

    entry: str
    kind: str  # "changed", "missing" (in the run), "extra" (not in golden), "config"
    golden: object = None
    new: object = None
    tolerance: float | None = None

    @property
    def difference(self) -> float | None:
        if isinstance(self.golden, (int, float)) and isinstance(self.new, (int, float)):
            return float(self.new) - float(self.golden)
        return None

    def __str__(self) -> str:
        if self.kind == "missing":
            return f"MISSING  {self.entry}: in golden ({_show(self.golden)}) but not in this run"
        if self.kind == "extra":
            return f"EXTRA    {self.entry}: in this run ({_show(self.new)}) but not in golden"
        if self.kind == "config":
            return f"CONFIG   {self.entry}: golden {_show(self.golden)} -> run {_show(self.new)}"
        diff = self.difference
        return (f"CHANGED  {self.entry}: golden {_show(self.golden)}, new {_show(self.new)}, difference "
                f"{'n/a' if diff is None else f'{diff:+.3g}'}, tolerance {self.tolerance:g}")


def _show(v) -> str:
    if v is None:
        return "none"
    if isinstance(v, float):
        return f"{v:.10g}"
    return json.dumps(v) if isinstance(v, (dict, list)) else str(v)


def format_differences(diffs: list[Difference]) -> str:
    if not diffs:
        return "golden check passed"
    return f"golden check FAILED: {len(diffs)} difference(s)\n" + "\n".join(f"  {d}" for d in diffs)


# ---------------------------------------------------------------- entries


def _is_learned(method: str, run_dir: Path) -> bool:
    base = method.split("[", 1)[0]
    try:
        from methods.registry import get_spec

        if get_spec(base).learned:
            return True
    except Exception:  # unknown name: fall back to what the run folder shows
        pass
    return RunStore(run_dir).has_models(method)


def run_entries(run_dir: str | Path, data: RunData | None = None) -> dict[str, tuple[float | int | None, str, str]]:
    """{entry: (value, tolerance class, scope)} of a run folder; scope is ``ALWAYS`` or
    ``SAME_KERNELS`` (compared only on the golden's float kernels)."""
    run_dir = Path(run_dir)
    data = data if data is not None else report_data(run_dir)
    # means only: the CI is not part of the golden check, so a tiny bootstrap is enough
    summary = summarise(data.results, methods_order=data.methods, n_resamples=10)
    out: dict = _summary_entries(summary, run_dir, "")
    for rec in data.record.units.values():
        method, seed = rec.method, rec.seed
        if method not in data.methods:
            continue
        scope = SAME_KERNELS if _is_learned(method, run_dir) else ALWAYS
        ex = rec.extraction
        for key in ("top_percent", "min_separation"):
            if key in ex:
                out[f"{method}/seed{seed}/{key}"] = (float(ex[key]), "extraction", scope)
        training = rec.training or {}
        for key, recorded in (("first_loss", "first_losses"), ("first_grad_norm", "first_grad_norms")):
            if training.get(recorded):
                out[f"{method}/seed{seed}/{key}"] = (float(training[recorded][0]), key, ALWAYS)
    out.update(_perturbed_entries(data.run.results, run_dir, data.methods))
    split = data.record.split
    for key in ("n_train", "n_test"):
        if key in split:
            out[f"split/{key}"] = (int(split[key]), "counts", ALWAYS)
    return out


def _summary_entries(summary, run_dir: Path, condition: str) -> dict:
    """Entries of one `summarise` table: ``<method>/[<condition>/]<metric>`` and the counts."""
    out: dict = {}
    for _, row in summary.iterrows():
        method = row["method"]
        prefix = f"{method}/{condition}/" if condition else f"{method}/"
        learned = _is_learned(method, run_dir)
        cls, scope = ("learned", SAME_KERNELS) if learned else ("deterministic", ALWAYS)
        for metric in HEADLINE:
            v = row[metric]
            out[prefix + metric] = (None if v is None or (isinstance(v, float) and math.isnan(v)) else float(v),
                                    cls, scope)
        out[prefix + "n_meshes"] = (int(row["n_f1"]), "counts", ALWAYS)
        out[prefix + "n_mde"] = (int(row["n_mde"]), "counts", scope)  # meshes with a match: trained ones vary
    return out


def _perturbed_entries(results: pd.DataFrame, run_dir: Path, methods: list[str]) -> dict:
    """The entries of every perturbation the run's `results` hold (`bench robustness` rows)."""
    part = results[(results["split"] == "test") & (results["perturbation"] != "none")]
    out: dict = {}
    for label, rows in part.groupby("perturbation", sort=True):
        out.update(_summary_entries(summarise(rows, methods_order=methods, n_resamples=10), run_dir, label))
    return out


def tolerance_for(entry: str, cls: str, policy: dict, value: float | None = None) -> float:
    """The absolute tolerance of one entry: an override, else its class's (the first step's
    classes are relative: e.g. ``first_loss_relative`` x |value|)."""
    overrides = policy.get("overrides") or {}
    matches = [p for p in overrides if fnmatch.fnmatchcase(entry, p)]
    if matches:
        return float(overrides[max(matches, key=len)])
    if cls in RELATIVE:
        relative = float(policy.get(RELATIVE[cls], DEFAULT_TOLERANCES[RELATIVE[cls]]))
        return relative * abs(float(value or 0.0))
    return float(policy.get(cls, DEFAULT_TOLERANCES.get(cls, 0.0)))


def _policy(tolerances: dict | None) -> dict:
    policy = {**DEFAULT_TOLERANCES, **(tolerances or {})}
    policy["overrides"] = dict(policy.get("overrides") or {})
    return policy


def make_golden(run_dir: str | Path, *, tolerances: dict | None = None) -> dict:
    """The golden record of a run folder (see module docstring for entries and tolerances)."""
    run_dir = Path(run_dir)
    data = report_data(run_dir)
    record = data.record
    policy = _policy(tolerances)
    entries = {name: {"value": value, "tolerance": tolerance_for(name, cls, policy, value), "compare": scope}
               for name, (value, cls, scope) in sorted(run_entries(run_dir, data).items())}
    prov, git = record.provenance, record.provenance.get("git", {})
    return {
        "format": FORMAT,
        "provenance": {"commit": git.get("commit"), "dirty": git.get("dirty"),
                       "command": prov.get("command"), "date": prov.get("started_utc"),
                       "dataset": record.dataset, "config": record.config,
                       "float_kernels": record.float_kernels,
                       "run_dir": str(run_dir), "golden_written_utc":
                           datetime.now(timezone.utc).isoformat(timespec="seconds")},
        "tolerance_policy": policy,
        "entries": entries,
    }


def _config_differences(golden_config: dict, run_config: dict) -> list[Difference]:
    from bench.config import flatten_dict

    def flat(d: dict) -> dict:
        return flatten_dict({k: v for k, v in d.items() if k not in CONFIG_IGNORED})

    old, new = flat(golden_config or {}), flat(run_config or {})
    return [Difference(f"config.{k}", "config", old.get(k), new.get(k)) for k in sorted(set(old) | set(new))
            if old.get(k) != new.get(k)]


@dataclass(frozen=True)
class GoldenCheck:
    """The outcome of comparing a run folder with a golden record.

    Attributes:
        differences: every mismatch (empty: the check passes).
        not_compared: entries left out because the run's float kernels are not the golden's.
        kernels: (golden's, run's) `bench.provenance.float_kernels` records.
    """

    differences: list[Difference]
    not_compared: list[str]
    kernels: tuple[dict | None, dict | None]

    def summary_line(self) -> str:
        """One line on the entries that were not compared, and why ('' when all were)."""
        if not self.not_compared:
            return ""
        golden, run = self.kernels
        return (f"{len(self.not_compared)} trained-network entries not compared: the run's float kernels "
                f"({_kernels_text(run)}) are not the golden's ({_kernels_text(golden)}); "
                f"see docs/reproducibility.md")


def _kernels_text(kernels: dict | None) -> str:
    if not kernels:
        return "not recorded"
    return (f"numpy {'+'.join(kernels.get('numpy_dispatch') or []) or 'baseline'}, "
            f"{', '.join(kernels.get('blas') or []) or 'no BLAS'}, torch {kernels.get('torch_cpu_capability')}")


def compare_with_golden(run_dir: str | Path, golden: dict) -> GoldenCheck:
    """Compare a run folder with a golden record.

    Values are compared as |new - golden| <= tolerance; None (undefined, e.g. MDE with no
    match) equals only None. Entries compared only on the same float kernels are skipped (and
    listed) when the run's kernels differ from the golden's. Config differences that change
    numbers (the eval parameters, dataset, seeds...) are reported too, so a changed metric
    definition is named as such.
    """
    run_dir = Path(run_dir)
    data = report_data(run_dir)
    record = data.record
    entries = golden.get("entries", {})
    current = run_entries(run_dir, data)
    golden_kernels = golden.get("provenance", {}).get("float_kernels")
    run_kernels = record.float_kernels
    same_kernels = golden_kernels is not None and golden_kernels == run_kernels
    diffs = _config_differences(golden.get("provenance", {}).get("config", {}), record.config)
    skipped = []
    for name in sorted(set(entries) | set(current)):
        scope = entries[name].get("compare", ALWAYS) if name in entries else current[name][2]
        if scope == SAME_KERNELS and not same_kernels:
            skipped.append(name)
            continue
        if name not in current:
            diffs.append(Difference(name, "missing", golden=entries[name].get("value")))
            continue
        if name not in entries:
            diffs.append(Difference(name, "extra", new=current[name][0]))
            continue
        g, tol = entries[name].get("value"), float(entries[name].get("tolerance", 0.0))
        v = current[name][0]
        if g is None or v is None:
            if (g is None) != (v is None):
                diffs.append(Difference(name, "changed", g, v, tol))
        elif not abs(float(v) - float(g)) <= tol:
            diffs.append(Difference(name, "changed", g, v, tol))
    return GoldenCheck(diffs, skipped, (golden_kernels, run_kernels))


def check_against_golden(run_dir: str | Path, golden: dict) -> list[Difference]:
    """Every difference between a run folder and a golden record (empty list: passes); see
    `compare_with_golden`."""
    return compare_with_golden(run_dir, golden).differences


def read_golden(path: str | Path) -> dict:
    data = json.loads(Path(path).read_text())
    if data.get("format") != FORMAT:
        raise ValueError(f"{path}: not a golden file of format {FORMAT!r}")
    return data


def write_golden(path: str | Path, golden: dict) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(golden, indent=2, sort_keys=False, default=str) + "\n")
    return path
