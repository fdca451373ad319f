"""Hand-made mutants of the code every number depends on, each with the tests that must kill it.

A mutant is one plausible bug: one line of a protocol module changed. `tests/test_mutants.py`
applies each to a copy of the source tree and runs only the tests named for it there; the
mutant is killed when one of them fails. A mutant that survives means those tests do not check
what they claim. Run the table with ``make mutants`` (it is also part of ``make test``).
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
COPIED = ("geometry", "shapes", "metrics", "methods", "bench", "reports", "tests", "pyproject.toml")

T_METRICS = "tests/test_metrics.py"
T_HAND = "tests/test_protocol_by_hand.py"
T_GEOMETRY = "tests/test_geometry.py"
T_LEARNING = "tests/test_learning.py"
T_PROTOCOL = "tests/test_training_protocol.py"
T_NEIGHBOURS = "tests/test_keypoint_protocols.py"
T_MESHCNN = "tests/test_meshcnn.py"
T_MESHCNN_NET = "tests/test_meshcnn_network.py"
T_HEAT = "tests/test_heat_geodesic.py"
T_STORE = "tests/test_sample_store.py"
T_COMPILED = "tests/test_compiled_step.py"


@dataclass(frozen=True)
class Mutant:
    path: str  # file, relative to the repository
    original: str  # text that occurs exactly once in it
    mutated: str
    bug: str  # what the mutant stands for
    killers: tuple[str, ...]  # pytest node ids (files or tests): at least one must fail


MUTANTS: tuple[Mutant, ...] = (
    # metrics/: matching, scores, tuning, extraction, aggregation
    Mutant("metrics/detection.py", "mde=float(distances[pred_idx, gt_idx].mean()) if tp else None",
           "mde=float(np.where(np.isfinite(distances), distances, np.inf).min(axis=1).mean()) if tp else None",
           "MDE as each prediction's distance to its nearest GT",
           (f"{T_METRICS}::test_mde_is_over_matched_pairs_not_nearest_gt",)),
    Mutant("metrics/detection.py", "empty_prediction=n_pred == 0", "empty_prediction=tp == 0",
           "empty_prediction set from tp == 0",
           (f"{T_METRICS}::test_empty_prediction_means_nothing_predicted_not_nothing_matched",)),
    Mutant("metrics/matching.py", "    return rows[keep].astype(np.int64), cols[keep].astype(np.int64)",
           "    return rows.astype(np.int64), cols.astype(np.int64)", "assigned pairs beyond the tolerance kept",
           (f"{T_METRICS}::test_matching_never_keeps_a_pair_beyond_the_tolerance",)),
    Mutant("metrics/tuning.py", "best = max(grid, key=lambda cell: (means[cell], -grid.index(cell)))",
           "best = min(grid, key=lambda cell: (means[cell], -grid.index(cell)))", "the worst (t, d) cell chosen",
           (f"{T_METRICS}::test_choose_extraction_takes_the_best_mean_cell",)),
    Mutant("metrics/tuning.py", "best = max(grid, key=lambda cell: (means[cell], -grid.index(cell)))",
           "best = max(grid, key=lambda cell: (means[cell], grid.index(cell)))", "(t, d) ties go to the last cell",
           (f"{T_METRICS}::test_choose_extraction_picks_best_mean_and_breaks_ties_early",)),
    Mutant("metrics/detection.py", "f1=2.0 * tp / (n_pred + n_gt) if (n_pred + n_gt) else 0.0",
           "f1=tp / (n_pred + n_gt) if (n_pred + n_gt) else 0.0", "F1 without the factor 2",
           (f"{T_METRICS}::test_scores_by_hand",)),
    Mutant("metrics/detection.py", "fdr=(n_pred - tp) / n_pred if n_pred else 0.0",
           "fdr=(n_pred - tp) / n_gt if n_gt else 0.0", "FDR over |GT|", (f"{T_METRICS}::test_scores_by_hand",)),
    Mutant("metrics/detection.py", "tpr=tp / n_gt if n_gt else 0.0", "tpr=tp / n_pred if n_pred else 0.0",
           "TPR over |pred|", (f"{T_METRICS}::test_scores_by_hand",)),
    Mutant("metrics/matching.py", "    allowed = distances <= tolerance\n", "    allowed = distances < 2 * tolerance\n",
           "tolerance doubled", (f"{T_METRICS}::test_tolerance_is_inclusive_and_pairs_beyond_are_forbidden",)),
    Mutant("metrics/matching.py", "    allowed = distances <= tolerance\n", "    allowed = distances < tolerance\n",
           "a pair exactly at the tolerance refused",
           (f"{T_METRICS}::test_tolerance_is_inclusive_and_pairs_beyond_are_forbidden",)),
    Mutant("metrics/extraction.py", "order = np.lexsort((np.arange(n), -np.asarray(saliency, dtype=np.float64)))",
           "order = np.lexsort((-np.arange(n), -np.asarray(saliency, dtype=np.float64)))",
           "saliency ties broken towards the higher vertex index",
           (f"{T_HAND}::test_candidates_break_ties_by_lower_index_and_round_counts_up",
            f"{T_HAND}::test_flat_map_extraction_is_decided_by_index_alone")),
    Mutant("metrics/extraction.py", "count = min(n, max(1, math.ceil(top_percent / 100.0 * n)))",
           "count = min(n, max(1, int(top_percent / 100.0 * n)))", "top t% rounded down",
           (f"{T_HAND}::test_candidates_break_ties_by_lower_index_and_round_counts_up",)),
    Mutant("metrics/extraction.py", "count = min(n, max(1, math.ceil(t / 100.0 * n)))",
           "count = min(n, max(1, int(t / 100.0 * n)))", "top t% rounded down in the grid pass only",
           (f"{T_HAND}::test_flat_map_extraction_is_decided_by_index_alone",
            f"{T_METRICS}::test_grid_extraction_equals_individual_runs")),
    Mutant("metrics/extraction.py", "        if nearest[vertex] >= min_separation:",
           "        if nearest[vertex] > min_separation:", "a candidate exactly d away refused",
           (f"{T_HAND}::test_flat_map_extraction_is_decided_by_index_alone",)),
    Mutant("metrics/aggregate.py", "alpha = (1.0 - confidence) / 2.0", "alpha = 1.0 - confidence",
           "a 90% CI labelled 95%", (f"{T_HAND}::test_ci_level_is_the_stated_confidence",)),
    # bench/mesh_evaluator.py: where geodesics meet the metrics
    Mutant("bench/mesh_evaluator.py", "radius = None if within is None else within * self.scale",
           "radius = within", "the extraction's separation radius passed unnormalised",
           (f"{T_HAND}::test_evaluator_normalises_by_sqrt_area_for_every_backend",
            f"{T_HAND}::test_evaluator_separation_is_in_normalised_units")),
    Mutant("bench/mesh_evaluator.py", "sample.gt_points, radius=params.largest_tolerance() * self.scale) / self.scale",
           "sample.gt_points, radius=params.largest_tolerance() * self.scale)",
           "GT distances left in mesh units", (f"{T_HAND}::test_evaluator_normalises_by_sqrt_area_for_every_backend",)),
    Mutant("bench/mesh_evaluator.py", "self.scale = float(np.sqrt(sample.mesh.area))",
           "self.scale = float(sample.mesh.area)", "normalised by the area instead of its square root",
           (f"{T_HAND}::test_evaluator_normalises_by_sqrt_area_for_every_backend",)),
    # reports/summary.py
    Mutant("reports/summary.py",
           'values = part[part["metric"] == metric].groupby("mesh_id")["value"].mean().to_numpy()',
           'values = part[part["metric"] == metric]["value"].to_numpy()', "seeds pooled instead of averaged per mesh",
           (f"{T_HAND}::test_seeds_are_averaged_per_mesh_before_the_bootstrap",)),
    # shapes/heatmap.py
    Mutant("shapes/heatmap.py", "kernel = np.where(dist <= 3.0 * sigma, kernel, 0.0)", "kernel = kernel",
           "no 3-sigma cutoff in Chen-style maps",
           (f"{T_HAND}::test_chen_heat_map_cuts_at_three_sigma_weights_clicks_and_min_max_scales",)),
    Mutant("shapes/heatmap.py", "total = (w[:, None] * kernel).sum(axis=0)", "total = kernel.sum(axis=0)",
           "click weights ignored",
           (f"{T_HAND}::test_chen_heat_map_cuts_at_three_sigma_weights_clicks_and_min_max_scales",)),
    Mutant("shapes/heatmap.py", "sigma = params.sigma_factor * np.sqrt(mesh.area)",
           "sigma = params.sigma_factor * mesh.area",
           "sigma scaled by the area, not its square root",
           (f"{T_HAND}::test_heat_map_on_a_sphere_follows_the_geodesic_gaussian",)),
    Mutant("shapes/heatmap.py", "        return kernel.max(axis=0)", "        return kernel.sum(axis=0)",
           "max-style maps summed over GT points",
           (f"{T_HAND}::test_max_heat_map_is_the_gaussian_of_the_nearest_point",)),
    # shapes/splits.py
    Mutant("shapes/splits.py", "n_test = int(round(test_fraction * len(members)))",
           "n_test = int(test_fraction * len(members))",
           "test share rounded down", (f"{T_HAND}::test_split_sizes_round_the_test_share",)),
    Mutant("shapes/splits.py", "n_test = min(max(n_test, 1), len(members) - 1) if len(members) >= 2 else 0",
           "n_test = min(n_test, len(members) - 1) if len(members) >= 2 else 0",
           "small categories left without a test mesh", (f"{T_HAND}::test_split_sizes_round_the_test_share",)),
    # methods/learning/losses.py
    Mutant("methods/learning/losses.py", "weight = torch.where(inside, 1.0 - lam, lam)",
           "weight = torch.where(inside, lam, 1.0 - lam)", "region weights swapped",
           (f"{T_LEARNING}::test_region_aware_loss_matches_hand_computation",)),
    Mutant("methods/learning/losses.py",
           "parts = [per_point[s:e].sum() if reduction == \"sum\" else per_point[s:e].mean()",
           "parts = [per_point[s:e].mean() if reduction == \"sum\" else per_point[s:e].sum()",
           "per-mesh sum and mean swapped", (f"{T_LEARNING}::test_region_aware_loss_matches_hand_computation",)),
    Mutant("methods/learning/losses.py", "    return torch.stack(parts).mean()", "    return torch.stack(parts).sum()",
           "batch loss summed over meshes", (f"{T_HAND}::test_bce_loss_by_hand",
                                              f"{T_LEARNING}::test_region_aware_loss_matches_hand_computation")),
    Mutant("methods/learning/losses.py", "pos_weight=torch.tensor(float(pos_weight), dtype=logits.dtype)",
           "pos_weight=None", "BCE positive weight ignored", (f"{T_HAND}::test_bce_loss_by_hand",)),
    Mutant("methods/learning/losses.py", "return float(tau) ** ((float(reference_sigma) / float(map_sigma)) ** 2)",
           "return float(tau) ** ((float(map_sigma) / float(reference_sigma)) ** 2)",
           "region threshold moved the wrong way",
           (f"{T_PROTOCOL}::test_region_threshold_marks_the_region_of_the_paper_maps",
            f"{T_PROTOCOL}::test_region_loss_uses_each_meshes_threshold")),
    # methods/learning: the shared training protocol
    Mutant("methods/learning/layers.py", "        if mask is not None and self.training and not bool(mask.all()):",
           "        if False:", "BatchNorm statistics over padded neighbours",
           (f"{T_PROTOCOL}::test_batch_statistics_count_only_real_neighbours",
            f"{T_PROTOCOL}::test_masked_batch_norm_normalises_with_the_real_rows")),
    Mutant("methods/learning/layers.py", "        weight = counted.to(rows.dtype).unsqueeze(1)",
           "        weight = torch.ones_like(rows[:, :1])", "compiled BatchNorm statistics over padded neighbours",
           (f"{T_COMPILED}::test_weighted_batch_norm_is_the_counted_rows_one",
            f"{T_COMPILED}::test_a_compiled_network_is_one_graph_with_the_eager_numbers")),
    Mutant("methods/learning/layers.py",
           "        compiling = torch.compiler.is_compiling() and not distributed.current().distributed",
           "        compiling = False", "a compiled network breaks its graph at every masked BatchNorm",
           (f"{T_COMPILED}::test_a_compiled_network_is_one_graph_with_the_eager_numbers",)),
    Mutant("methods/learning/network.py", "    values = (kept[item[\"up_idx\"]] * item[\"up_w\"]).sum(1)",
           "    values = kept[item[\"nn_full\"]]", "predictions copied from the nearest sample",
           (f"{T_PROTOCOL}::test_predictions_reach_every_vertex_by_three_nn_interpolation",)),
    Mutant("methods/learning/loop.py", "        fit.best_state = copy.deepcopy(scored.state_dict())",
           "        fit.best_state = copy.deepcopy(fit.net.state_dict())", "the kept model is not the scored one",
           (f"{T_PROTOCOL}::test_the_scored_checkpoint_is_the_deployed_model",)),
    # metrics/: the neighbouring benchmarks' protocols
    Mutant("metrics/ranked.py", "if distances[rank, gt] <= threshold and not claimed[gt]:",
           "if distances[rank, gt] <= threshold:", "two ranked detections claim one GT point",
           (f"{T_NEIGHBOURS}::test_ranked_detections_claim_their_nearest_gt_only",)),
    Mutant("metrics/ranked.py", "envelope = np.maximum.accumulate(precision[::-1])[::-1]", "envelope = precision",
           "AP without the precision envelope",
           (f"{T_NEIGHBOURS}::test_average_precision_takes_the_precision_envelope",)),
    Mutant("metrics/iou.py", "union = n_pred + n_gt - tp", "union = n_pred + n_gt", "matched IoU over |pred| + |GT|",
           (f"{T_NEIGHBOURS}::test_iou_matched_and_unmatched_by_hand",)),
    Mutant("metrics/iou.py", "denominator = n_gt + false_positives", "denominator = n_gt + n_pred",
           "KeypointNet IoU over every prediction", (f"{T_NEIGHBOURS}::test_iou_matched_and_unmatched_by_hand",)),
    Mutant("metrics/saliency_agreement.py", "n_pos * (n_pos + 1) / 2.0", "n_pos * (n_pos - 1) / 2.0",
           "AUC rank sum offset off by K", (f"{T_NEIGHBOURS}::test_saliency_auc_by_hand_with_ties",)),
    Mutant("metrics/saliency_agreement.py", "return float((weights * z).sum() / weights.sum())",
           "return float((weights * saliency).sum() / weights.sum())", "NSS of the raw, not standardised, map",
           (f"{T_NEIGHBOURS}::test_nss_and_cc_by_hand",)),
    Mutant("metrics/misses.py", "wme = float((votes * missed).sum() / votes.sum())", "wme = float(missed.mean())",
           "weighted miss error without the votes", (f"{T_NEIGHBOURS}::test_miss_errors_by_hand",)),
    Mutant("metrics/repeatability.py", "(distances <= radius).any(axis=1).mean()",
           "(distances <= radius).any(axis=0).mean()", "repeatability as a share of the perturbed detections",
           (f"{T_NEIGHBOURS}::test_repeatability_by_hand",)),
    # geometry/geodesic.py
    Mutant("geometry/geodesic.py", "    dist = np.where(dist > 0, dist, np.inf)\n", "",
           "unreached vertices reported at 0",
           (f"{T_GEOMETRY}::test_truncated_exact_geodesics_report_vertices_cut_off_in_the_patch_as_unreached",
            f"{T_GEOMETRY}::test_truncated_exact_geodesics_never_report_unreached_vertices_as_zero")),
    Mutant("geometry/geodesic.py", "query_ball_point(vertices[source], radius + self._longest_edge)",
           "query_ball_point(vertices[source], radius)", "truncated exact solves cut at the radius itself",
           (f"{T_GEOMETRY}::test_truncated_exact_geodesics_keep_the_faces_a_path_below_the_radius_crosses",)),
    Mutant("geometry/geodesic.py", "        if hit is None or hit[1] < radius:", "        if hit is None:",
           "a field truncated at a small radius reused for a larger one",
           (f"{T_GEOMETRY}::test_steiner_batches_equal_single_solves_and_radius_requests_are_honoured",)),
    Mutant("geometry/geodesic.py", "            row[self._components != self._components[source]] = np.inf\n", "",
           "other components reachable", (f"{T_GEOMETRY}::test_unreachable_component_is_infinite",)),
    Mutant("geometry/geodesic.py", "if float(np.max(euclid - dist)) > GUARD_TOLERANCE * scale:",
           "if float(np.max(euclid - dist)) > 10 * GUARD_TOLERANCE * scale:", "heat guard ten times laxer",
           (f"{T_GEOMETRY}::test_heat_guard_falls_back_to_steiner_on_sliver_capsule",)),
    # geometry/heat_geodesic.py: the batched heat method
    Mutant("geometry/heat_geodesic.py", "rhs[sources, np.arange(count)] = HEAT_PEAK * self.mass[sources]",
           "rhs[sources, np.arange(count)] = 1.0", "a unit heat source: the far field underflows",
           (f"{T_HEAT}::test_the_far_field_of_a_long_tube_does_not_underflow",)),
    Mutant("geometry/heat_geodesic.py", "_cholesky(pinned(laplacian, self._pin_ids))",
           "_cholesky(laplacian + 1e-6 * scipy.sparse.identity(n))", "the Poisson problem shifted, not pinned",
           (f"{T_HEAT}::test_the_far_field_of_a_long_tube_does_not_underflow",)),
    Mutant("geometry/heat_geodesic.py", "    return 0.5 * cot.ravel(), area", "    return cot.ravel(), area",
           "cotan weights without the half", (f"{T_HEAT}::test_cotan_weights_and_areas_of_a_right_triangle",)),
    Mutant("geometry/heat_geodesic.py", "_SOLVE_COLUMNS = 3", "_SOLVE_COLUMNS = 64",
           "fields solved four columns at a time: their bits depend on their block",
           (f"{T_HEAT}::test_a_block_of_sources_equals_the_sources_one_at_a_time_bit_for_bit",)),
    # methods/learning/meshcnn*: MeshCNN's edge mesh, convolution and pooling
    Mutant("methods/learning/meshcnn_pool.py", "        return self._ring(u) & self._ring(v) == {w0, w1}",
           "        return True", "edge collapses without the one-ring (link) check",
           (f"{T_MESHCNN}::test_pooling_keeps_a_closed_manifold_and_reaches_its_target",)),
    Mutant("methods/learning/meshcnn_pool.py", "        if self.rank[gone] > self.rank[kept]:",
           "        if False:", "the merged edge's id chosen by the vertex labels",
           (f"{T_MESHCNN_NET}::test_permuting_vertices_and_faces_permutes_the_map",)),
    Mutant("methods/learning/meshcnn.py", "    return torch.cat([x, (a - c).abs(), a + c, (b - d).abs(), b + d], 1)",
           "    return torch.cat([x, (a - b).abs(), a + b, (c - d).abs(), c + d], 1)",
           "MeshConv pairing the neighbours of one face",
           (f"{T_MESHCNN_NET}::test_meshconv_is_invariant_to_the_two_orderings_only",)),
    Mutant("methods/learning/meshcnn_mesh.py", "np.sort(angles, axis=1)", "angles",
           "inner angles left in side order",
           (f"{T_MESHCNN}::test_features_are_invariant_to_rigid_motion_scaling_and_orientation",)),
    # bench/sample_store.py: a run's samples read back from the geometry cache
    Mutant("bench/sample_store.py", 'mesh=Mesh(arrays["vertices"], arrays["faces"], name=self.key["name"]),',
           'mesh=Mesh(arrays["vertices"], arrays["faces"], name=self.key["mesh_id"]),',
           "a stored mesh read back under its sample's id (its random draws change)",
           (f"{T_STORE}::test_a_stored_sample_reads_back_array_for_array",)),
    Mutant("bench/sample_store.py", "    if sample.gt_votes is not None:", "    if False:",
           "vote counts left out of a stored sample", (f"{T_STORE}::test_a_stored_sample_reads_back_array_for_array",)),
)


def run_mutant(mutant: Mutant, *, timeout: float = 600) -> tuple[bool, str]:
    """(killed, the tests' output tail): apply the mutant to a copy of the tree and run its killers."""
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / "repo"
        copy.mkdir()
        for name in COPIED:
            source = REPO / name
            if source.is_dir():
                shutil.copytree(source, copy / name, ignore=shutil.ignore_patterns("__pycache__", "golden"))
            else:
                shutil.copy2(source, copy / name)
        target = copy / mutant.path
        text = target.read_text()
        if text.count(mutant.original) != 1:
            raise ValueError(f"{mutant.path}: mutant source text not found exactly once: {mutant.original!r}")
        target.write_text(text.replace(mutant.original, mutant.mutated))
        env = {**os.environ, "PYTHONPATH": str(copy), "PYTHONDONTWRITEBYTECODE": "1"}
        result = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "-o", "addopts=",
                                 *mutant.killers], cwd=copy, env=env, capture_output=True, text=True, timeout=timeout)
        return result.returncode == 1, (result.stdout + result.stderr)[-2000:]


def main() -> int:
    survived = 0
    for mutant in MUTANTS:
        killed, _ = run_mutant(mutant)
        survived += not killed
        print(f"{'killed  ' if killed else 'SURVIVED'}  {mutant.path}: {mutant.bug}  <- {', '.join(mutant.killers)}")
    print(f"{len(MUTANTS) - survived} of {len(MUTANTS)} mutants killed")
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
