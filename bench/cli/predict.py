"""`bench predict MESH_FILE --method NAME [--run RUN_DIR] [--json]`: Schelling points on one mesh file."""
from __future__ import annotations

import json

from bench.api import DEFAULT_MIN_SEPARATION, DEFAULT_TOP_PERCENT, predict
from bench.cli import values as V
from bench.saliency_files import save_saliency_npy, save_saliency_ply


def add_parser(subparsers):
    parser = subparsers.add_parser("predict", help="predict Schelling points on one mesh file")
    parser.add_argument("mesh", help="OBJ/OFF/PLY/STL file")
    parser.add_argument("--method", default="curvature",
                        help="a method of bench ls (a learned one needs --checkpoint or --run)")
    parser.add_argument("--checkpoint", default=None, help="checkpoint of a learned method")
    parser.add_argument("--seed", type=V.nonnegative_int, default=0,
                        help="method seed (random; with --run: the unit whose model and t, d are used)")
    parser.add_argument("--device", default="auto", help="auto, cpu or cuda (learned methods)")
    parser.add_argument("--run", default=None, help="run folder: use its tuned t and d (and checkpoint) for --method")
    parser.add_argument("--top-percent", type=V.percent, default=None,
                        help="t: percent of vertices kept as candidates (default: the run's tuned t with --run, "
                             f"else {DEFAULT_TOP_PERCENT:g})")
    parser.add_argument("--min-separation", type=V.nonnegative, default=None,
                        help="d: minimum geodesic distance between points, times the normaliser (default: the "
                             f"run's tuned d with --run, else {DEFAULT_MIN_SEPARATION:g} x sqrt(area))")
    parser.add_argument("--json", action="store_true",
                        help="print the points, their positions, t, d and the load repairs as JSON")
    parser.add_argument("--save-saliency", default=None, metavar="FILE.npy",
                        help="also write the saliency map, one value per vertex of the file in its order (NaN at a "
                             "vertex dropped on load)")
    parser.add_argument("--save-ply", default=None, metavar="FILE.ply",
                        help="also write the mesh with the map as vertex colour and 'quality', the points in red "
                             "(MeshLab, polyscope)")
    return parser


def run(args) -> int:
    p = predict(args.method, args.mesh, seed=args.seed, run=args.run, checkpoint=args.checkpoint,
                top_percent=args.top_percent, min_separation=args.min_separation, device=args.device)
    result = {"mesh": str(args.mesh), "method": args.method, "n_vertices": int(len(p.saliency)),
              "n_vertices_after_repair": p.mesh.n_vertices, "repairs": p.repairs,
              "vertex_ids": "the file's (0-based, in file order)",
              "top_percent": p.top_percent, "min_separation": p.min_separation,
              "geodesic": p.geodesic, "normalize": p.normalize,
              "points": [{"vertex": int(v), "xyz": [float(c) for c in xyz], "saliency": float(p.saliency[v])}
                         for v, xyz in zip(p.points, p.xyz, strict=True)]}
    if args.save_saliency:
        result["saliency_file"] = str(save_saliency_npy(args.save_saliency, p.saliency))
    if args.save_ply:
        assert p.mesh_saliency is not None  # predict() carries the map onto the repaired mesh
        result["ply_file"] = str(save_saliency_ply(args.save_ply, p.mesh, p.mesh_saliency, p.mesh_points))
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    unit = "sqrt(area)" if p.normalize == "sqrt_area" else p.normalize
    print(f"{args.mesh}: {len(p.points)} Schelling points by {args.method} "
          f"(t={p.top_percent:g}%, d={p.min_separation:g} {unit}); vertex ids of the file"
          + (f" (repaired on load: {', '.join(f'{v} {k}' for k, v in p.repairs.items())})" if p.repairs else ""))
    print(f"{'vertex':>8}  {'x':>10} {'y':>10} {'z':>10}")
    for point in result["points"]:
        x, y, z = point["xyz"]
        print(f"{point['vertex']:>8}  {x:>10.4f} {y:>10.4f} {z:>10.4f}")
    return 0
