"""Issue 24: do a model's straight latent lines stay free at shelf poses off the grid?

Run: ``.venv/bin/python benchmarks/offgrid_lines.py [--model NAME=PATH ...] [--conditions 16]
[--per-condition 12] [--seed 7] [--out reports/offgrid_lines.md]``.

Table 1 measures the lines on the grid's test and held-out conditions. This asks the same of
conditions no model saw: ``--conditions`` shelf poses drawn inside the grid's span but off every
grid point, and per condition ``--per-condition`` start/goal pairs from the region boxes (the six
region pairs in turn), free and keeping the clearance margin — the queries of
``benchmarks/offgrid_plan.py`` (the same generator and seed; its first 48 queries are those of
``--conditions 8 --per-condition 6`` only when the counts match). Per model, on the same queries:
the straight latent line E(start) -> E(goal) through G at 200 waypoints free of collision (the
Table 1 rule), the line densely free (every 0.01 rad, the planner's rule), and the first densely
free of the planner's K = 16 candidates (``Planner.propose``, no CAG). Writes ``--out`` (markdown)
and its JSON beside it. A model is a checkpoint path; an experiment's is
``git show <exp ref>:models/flow_pathdistill/model.pt > file``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from offgrid_plan import queries  # noqa: E402 - the sibling benchmarks' helpers
from target_fit import model_paths  # noqa: E402

from latentcgan.config import find_checkout, planning_params  # noqa: E402
from latentcgan.files import write_json, write_text  # noqa: E402
from latentcgan.hardware import machine_description  # noqa: E402
from latentcgan.motion.planner import Planner  # noqa: E402
from latentcgan.planning.latent import latent_line  # noqa: E402
from latentcgan.world.scene import Scene  # noqa: E402

STEPS = 200


def evaluate(path: str, rows, plan) -> dict:
    planner = Planner.load(path, plan)
    scene = Scene()
    planner.scene = scene
    line_free, line_dense, k16_dense, pairs = [], [], [], []
    current = None
    t0 = time.perf_counter()
    for condition, pair, start, goal in rows:
        if condition is not current:
            current = condition
            scene.set_condition(condition)
            planner.set_condition(depth=scene.depth_image())
        z = planner.encode(start, goal)
        line = planner.generate(latent_line(z[:1], z[1:], STEPS))[0]
        line_free.append(not scene.collides(line).any())
        line_dense.append(planner.propose(start, goal, candidates=1, need_path=False).free)
        k16_dense.append(planner.propose(start, goal, candidates=16, need_path=False).free)
        pairs.append(pair)
    line_free, line_dense, k16_dense = map(np.array, (line_free, line_dense, k16_dense))
    by_pair = {p: 100 * float(line_free[np.array(pairs) == p].mean()) for p in dict.fromkeys(pairs)}
    return {
        "path": path,
        "line_free_pct": 100 * float(line_free.mean()),
        "line_dense_pct": 100 * float(line_dense.mean()),
        "k16_dense_pct": 100 * float(k16_dense.mean()),
        "line_free_by_pair_pct": by_pair,
        "line_free": line_free.tolist(),
        "seconds": time.perf_counter() - t0,
    }


def report(doc: dict, args) -> str:
    names = list(doc["models"])
    pairs = list(doc["models"][names[0]]["line_free_by_pair_pct"])
    lines = [
        "# Straight latent lines at shelf poses off the grid (issue 24)",
        "",
        f"`benchmarks/offgrid_lines.py --conditions {args.conditions} --per-condition "
        f"{args.per_condition} --seed {args.seed}`: {doc['queries']} region-to-region queries at "
        f"{args.conditions} shelf poses off the grid (no model saw them), the same queries for "
        "every model. *line free*: G's 200 waypoints on the straight latent line collide nowhere "
        "(Table 1's rule); *densely*: every 0.01 rad (the planner's rule); *K = 16*: the first "
        "densely free of the planner's 16 candidates (no CAG). *gained / lost*: the queries on "
        f"which the model's line is free and the first model's is not, and the reverse. Machine: "
        f"{doc['machine']}. {doc['note']}".rstrip(),
        "",
        "| model | line free % | line densely free % | K = 16 densely free % | "
        f"gained / lost against {names[0]} | " + " | ".join(pairs) + " |",
        "|---|---|---|---|---|" + "---|" * len(pairs),
    ]
    base = np.array(doc["models"][names[0]]["line_free"])
    for name in names:
        r = doc["models"][name]
        mine = np.array(r["line_free"])
        gained, lost = int((mine & ~base).sum()), int((base & ~mine).sum())
        lines.append(
            f"| {name} | {r['line_free_pct']:.1f} | {r['line_dense_pct']:.1f} | "
            f"{r['k16_dense_pct']:.1f} | {gained} / {lost} | "
            + " | ".join(f"{r['line_free_by_pair_pct'][p]:.0f}" for p in pairs)
            + " |"
        )
    lines += ["", "Per region pair: line free %, Table 1's rule."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--model",
        action="append",
        default=None,
        help="NAME=PATH of a flow checkpoint (repeatable; the first is the reference); "
        "default the committed planning model",
    )
    ap.add_argument("--conditions", type=int, default=16)
    ap.add_argument("--per-condition", type=int, default=12)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--note", default="", help="what else ran on the machine")
    ap.add_argument("--out", default="reports/offgrid_lines.md")
    args = ap.parse_args(argv)
    if args.conditions < 1 or args.per_condition < 1:
        ap.error("--conditions and --per-condition: expected >= 1")
    plan, traj = planning_params(find_checkout())
    models = model_paths(ap, args.model or [f"committed=models/{plan.variant}/model.pt"])
    torch.set_num_threads(1)
    rows = queries(args.conditions, args.per_condition, args.seed, traj.clearance)
    results = {}
    for name, path in models.items():
        results[name] = evaluate(path, rows, plan)
        r = results[name]
        print(
            f"{name}: line free {r['line_free_pct']:.1f} %, densely {r['line_dense_pct']:.1f}, "
            f"K = 16 densely {r['k16_dense_pct']:.1f} ({r['seconds']:.0f} s)",
            flush=True,
        )
    doc = {
        "machine": machine_description(1),
        "note": args.note,
        "queries": len(rows),
        "conditions": args.conditions,
        "per_condition": args.per_condition,
        "seed": args.seed,
        "models": results,
    }
    out = Path(args.out)
    write_json(out.with_suffix(".json"), doc)
    write_text(out, report(doc, args))
    print(out.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
