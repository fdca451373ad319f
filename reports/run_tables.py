"""Tables of a run's own statistics, beside the paper-style ones of `reports.tables`:

- Paired differences: per like-for-like pair of `reports.significance.grouped_differences`
  (the SchellingFormer on a loss minus another network on the same loss, a network's
  region-loss model minus its BCE model, each SchellingFormer minus the classical methods, ...),
  the difference of per-mesh F1 with a 95% paired bootstrap CI over test meshes, rows in group
  order; Table 1 marks (`PAIRED_MARK`) the F1 of each method whose difference against the
  SchellingFormer on its own loss excludes zero. Absent when the run has no such pair.
- Training budget: per learned unit, the optimizer steps done, the best step and its validation
  F1, and why training stopped (run.json ``units[<unit>]["training"]``); absent when no unit
  records it.
"""
from __future__ import annotations

import math

from reports import significance as sig
from reports.table_model import DASH, NA, Cell, Table, fmt
from reports.tables import DIGITS, PAIRED_MARK, RunData, options_note, seed_note

# ---------------------------------------------------------------- paired differences


PAIRED_INTRO = ("ΔF1: mean over test meshes of the reference's per-mesh F1 minus the method's, with a 95% paired "
                "bootstrap CI over test meshes (each method's per-mesh F1 averaged over its seeds first, then paired "
                "by mesh over the meshes both methods have).")
DELTA_HEADER = "ΔF1 (reference − method)"
GROUP_NOTES = {
    sig.ARCHITECTURE_GROUPS["region"]: f"{sig.REFERENCE} minus another network trained with the same region loss "
                                       "(the architecture question)",
    sig.ARCHITECTURE_GROUPS["bce"]: f"{sig.REFERENCE_BCE} minus another network trained with the same per-point "
                                    "BCE (the architecture question)",
    sig.GROUP_CAPACITY: "the architecture question with the two networks at about the same parameter count (a "
                        "resized SchellingFormer minus a baseline, or a SchellingFormer minus a widened baseline; "
                        "parameters in the training-budget table)",
    sig.GROUP_LOSS: "a network's region-loss model minus its BCE model (does the region loss help that network)",
    sig.GROUP_CLASSICAL: "a SchellingFormer minus a classical method",
    sig.GROUP_VARIANT: "a SchellingFormer variant against the SchellingFormer on its loss",
    sig.GROUP_ACROSS: "no SchellingFormer on the method's loss in this run: against the one on the other loss, "
                      "so network and loss both differ",
    sig.GROUP_OTHER: "a method outside the registry (e.g. imported predictions) against the region-loss "
                     "SchellingFormer (the BCE one without it)",
    sig.GROUP_FLOOR: "a method minus a shape-agnostic prior (centroid, agd): a classical baseline that does not "
                     "beat them measures the dataset's prior, not local shape",
}


def group_note(groups) -> str:
    """What each of `groups` compares, in GROUPS order."""
    groups = set(groups)
    present = [g for g in sig.GROUPS if g in groups]
    return "Groups: " + "; ".join(f"{g}: {GROUP_NOTES[g]}" for g in present) + "."


def paired_table(data: RunData) -> Table | None:
    """Each like-for-like pair (group, reference, method, ΔF1 with CI, excludes 0); None without pairs."""
    pairs = data.paired()
    if not pairs:
        return None
    columns = ["group", "reference", "method", DELTA_HEADER, "excludes 0", "meshes", "seeds", "sd over seeds"]
    rows, records = [], []
    d = DIGITS["f1"]
    for p in pairs:
        ci = (f"{fmt(p.mean_diff, d, signed=True)} [{fmt(p.ci_low, d, signed=True)}, "
              f"{fmt(p.ci_high, d, signed=True)}]")
        rows.append([Cell(p.group), Cell(p.reference), Cell(p.method), Cell(ci, bold=p.excludes_zero),
                     Cell("yes" if p.excludes_zero else "no"), Cell(str(p.n_meshes)),
                     Cell(f"{p.n_seeds_ref} / {p.n_seeds_other}"), Cell(fmt(p.seed_sd, d, missing=DASH))])
        records.append({"group": p.group, "reference": p.reference, "method": p.method, "mean_diff": p.mean_diff,
                        "ci_low": p.ci_low, "ci_high": p.ci_high, "excludes_zero": p.excludes_zero,
                        "n_meshes": p.n_meshes, "n_seeds_ref": p.n_seeds_ref, "n_seeds_other": p.n_seeds_other,
                        "seed_diffs": " ".join(repr(v) for v in p.seed_diffs) or NA, "seed_sd": p.seed_sd})
    boot = data.bootstrap
    notes = [PAIRED_INTRO + f" Bootstrap: {boot['n_resamples']} resamples, seed {boot['seed']}; bold: the CI "
             "excludes zero.",
             group_note(p.group for p in pairs),
             f"seeds: the reference's / the method's; sd over seeds: sd (ddof=1) of the per-seed mean differences "
             "(seed k paired with seed k when both have several seeds, otherwise each seed against the other's "
             f"single seed); {DASH}: one seed each.",
             options_note(data) + f" The {PAIRED_MARK} of Table 1 refers to these rows.", *seed_note(data)]
    return Table(name="paired_differences", title=f"Paired differences of per-mesh F1 on {data.dataset}",
                 columns=columns, rows=rows, records=records, notes=notes)


# ---------------------------------------------------------------- training budget

TRAINING_KEYS = ("steps", "best_step", "best_val_f1", "stop_reason", "lr_drops", "max_steps")


def _count(v) -> str:
    return str(int(v)) if isinstance(v, (int, float)) and math.isfinite(v) else NA


def training_table(data: RunData) -> Table | None:
    """Per unit with a run.json ``training`` record: steps, best step, best val F1, stop reason; None without."""
    rows, records = [], []
    for unit, rec in data.record.ordered_units():
        training = rec.training
        if not isinstance(training, dict):
            continue
        best_f1 = training.get("best_val_f1")
        best_f1 = float(best_f1) if isinstance(best_f1, (int, float)) else None
        config = rec.method_config
        share = (training.get("in_region_share") or {}).get("mean")
        capacity = training.get("capacity") or {}
        clipped = (training.get("gradients") or {}).get("clipped_share")
        rows.append([Cell(rec.method or unit), Cell(NA if rec.seed is None else str(rec.seed)),
                     Cell(_count(training.get("steps"))), Cell(_count(training.get("best_step"))),
                     Cell(fmt(best_f1, DIGITS["f1"])),
                     Cell(str(training.get("stop_reason") or NA)), Cell(optimizer_text(config)),
                     Cell(loss_options_text(config)),
                     Cell(f"{100 * share:.1f}%" if isinstance(share, (int, float)) else NA),
                     Cell(_percent(clipped)), Cell(_thousands(capacity.get("parameters"))),
                     Cell(_giga(capacity.get("forward_flops")))])
        records.append({"unit": unit, "method": rec.method, "seed": rec.seed,
                        **{k: training.get(k) for k in TRAINING_KEYS},
                        "optimizer": config.get("optimizer", "sgd" if config else None), "lr": config.get("lr"),
                        "loss_options": loss_options(config), "in_region_share": share, "clipped_share": clipped,
                        "parameters": capacity.get("parameters"), "forward_flops": capacity.get("forward_flops"),
                        "flops_points": capacity.get("flops_points")})
    if not rows:
        return None
    notes = ["steps: optimizer steps done; best step: the step of the selected checkpoint (best validation F1); "
             "stop reason: plateau (validation F1 stopped improving after the last learning-rate drop) or budget "
             "(the step budget, the same for every method, was spent).",
             "loss options: the training loss and its options as the unit used them (gradient clip, reduction and "
             "scale; tau moved to the map width (tau ref) and the heat map's width for the region loss; "
             "pos_weight and GT dilation for BCE); "
             "in region: mean share of the sampled training points the region loss weights as salient "
             "(T > tau). " + calibration_note(data.config.get("calibration")),
             "clipped: share of the optimizer steps whose global gradient norm exceeded the clip (the step then "
             "has the clip's length whatever the loss's scale; every step in models/<method>/seed<k>/step_log.csv); "
             "parameters: trainable parameters; GFLOP: one forward pass over one mesh at the profile's point count "
             "(torch.utils.flop_counter: matrix products and convolutions, not gathers or neighbour searches)."]
    return Table(name="training_budget", title=f"Training budget on {data.dataset}",
                 columns=["method", "seed", "steps", "best step", "best val F1", "stop reason", "optimizer",
                          "loss options", "in region", "clipped", "parameters", "GFLOP"], rows=rows, records=records,
                 notes=notes)


def optimizer_text(method_config: dict) -> str:
    """"sgd lr 0.05" (a config recorded before the optimizer option trained with SGD)."""
    if not method_config or "lr" not in method_config:
        return NA
    return f"{method_config.get('optimizer', 'sgd')} lr {method_config['lr']:g}"


def _percent(value) -> str:
    return f"{100 * value:.0f}%" if isinstance(value, (int, float)) and math.isfinite(value) else NA


def _thousands(value) -> str:
    return f"{int(value):,}" if isinstance(value, (int, float)) else NA


def _giga(value) -> str:
    return f"{value / 1e9:.3f}" if isinstance(value, (int, float)) else NA


LOSS_OPTION_KEYS = {"region": ("grad_clip", "loss_reduction", "loss_scale", "tau", "tau_reference_sigma",
                               "heat_sigma_factor"),
                    "bce": ("grad_clip", "loss_reduction", "loss_scale", "pos_weight", "bce_dilate")}


def loss_options(method_config: dict) -> dict:
    """{option: value} of a learned unit's loss (empty for an older record without them)."""
    keys = LOSS_OPTION_KEYS.get(method_config.get("loss"), ())
    return {k: method_config[k] for k in keys if k in method_config}


def loss_options_text(method_config: dict) -> str:
    options = loss_options(method_config)
    if not options:
        return NA
    return f"{method_config.get('loss')}: " + ", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}"
                                                         for k, v in options.items())


def calibration_note(calibration: dict | None) -> str:
    """Where the loss options came from: a `bench calibrate` file (named, with its digest) or the built-in ones."""
    if not calibration:
        return ("Loss options: the built-in calibration, made on synthetic-v2, the synthetic default before v3 "
                "(docs/calibration.md).")
    return (f"Loss options: bench calibrate on {calibration.get('dataset')} ({calibration.get('steps')} steps per "
            f"cell), {calibration.get('file')} (sha256 {str(calibration.get('sha256'))[:12]}).")
