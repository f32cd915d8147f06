"""Issue 24: how close do the flow's latent lines come to their path-distillation targets, and
which lines collide?

Run: ``.venv/bin/python benchmarks/target_fit.py [--model NAME=models/flow_pathdistill/model.pt
...] [--targets data/path_targets.npz] [--every 3] [--out reports/target_fit.md]``.

For every ``--every``-th training query of the targets file (``path_targets``: region-to-region
queries on the training conditions, each with its greedy-cover quadratic Bézier curve), the
model's straight latent line E(start) -> E(goal) through G at 200 waypoints (the Table 1 rule:
free when none of its postures collides) against the target's own curve at the same 200
parameters (its control point recovered from the middle target posture). Per model: the share of
lines free, the fit error (per query the max over waypoints of the L-inf joint error, and the
RMS of the joint-space distance, rad), and the share free by the target curve's clearance to
the shelf (``Scene.check``): whether lines fail where their targets graze the shelf (then
targets with room help) or everywhere (then the fit does), and by region pair (with the
targets' median clearance per pair: which pair's lines fail, and whether its targets graze).
The models are evaluated on the same queries. Writes the table to ``--out`` (markdown) and its
JSON beside it.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from latentcgan.experiments.evaluation import PAIR_NAMES, pair_name
from latentcgan.files import load_npz, write_json, write_text
from latentcgan.hardware import machine_description
from latentcgan.motion.planner import Planner
from latentcgan.planning.bezier import quadratic_bezier
from latentcgan.planning.latent import latent_line
from latentcgan.world.conditions import conditions
from latentcgan.world.regions import region_names, region_of_postures
from latentcgan.world.scene import Scene

#: target-curve clearance buckets (m) and fit-error buckets (max L-inf, rad)
CLEARANCE = ((0.0, 0.01), (0.01, 0.02), (0.02, 0.05), (0.05, np.inf))
ERROR = ((0.0, 0.25), (0.25, 0.5), (0.5, 1.0), (1.0, np.inf))
STEPS = 200


def target_curves(targets: dict, rows: np.ndarray) -> np.ndarray:
    """(R, STEPS, 6) the targets' quadratic Bézier curves, the control point from the middle
    target posture (t = 1/2: B = (s + g) / 4 + c / 2)."""
    start, goal, tgt = targets["start"][rows], targets["goal"][rows], targets["targets"][rows]
    points = tgt.shape[1]
    if points % 2 == 0:
        raise SystemExit(f"targets: expected an odd number of points per curve, got {points}")
    control = 2.0 * tgt[:, points // 2] - 0.5 * (start + goal)
    return np.stack(
        [
            quadratic_bezier(s, c[None], g, STEPS)[0]
            for s, c, g in zip(start, control, goal, strict=True)
        ]
    )


def evaluate(path: str, targets: dict, rows, curves, scene: Scene, grid: dict):
    planner = Planner.load(path)
    free, max_err, rms = [], [], []
    current = None
    for n, i in enumerate(rows):
        ci = int(targets["condition_index"][i])
        if ci != current:
            current = ci
            planner.set_condition(grid[ci])
            scene.set_condition(grid[ci])
        z = planner.encode(targets["start"][i], targets["goal"][i])
        line = planner.generate(latent_line(z[:1], z[1:], STEPS))[0]
        free.append(not scene.collides(line).any())
        diff = line - curves[n]
        max_err.append(float(np.abs(diff).max()))
        rms.append(float(np.sqrt((diff**2).sum(axis=1).mean())))
    return np.array(free), np.array(max_err), np.array(rms)


def model_paths(ap: argparse.ArgumentParser, items: list[str]) -> dict[str, str]:
    """``--model NAME=PATH`` items as {name: path}, each an existing checkpoint and each name
    once (else ``ap.error``); also ``offgrid_lines.py``'s."""
    models: dict[str, str] = {}
    for item in items:
        name, sep, path = item.partition("=")
        if not sep or not name or not Path(path).is_file():
            ap.error(f"--model {item!r}: expected NAME=PATH of an existing checkpoint")
        if name in models:
            ap.error(f"--model {item!r}: the name {name!r} is given twice")
        models[name] = path
    return models


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--model",
        action="append",
        default=None,
        help="NAME=PATH of a flow checkpoint (repeatable); default the committed planning model",
    )
    ap.add_argument("--targets", default="data/path_targets.npz")
    ap.add_argument("--every", type=int, default=3, help="take every n-th target query")
    ap.add_argument("--out", default="reports/target_fit.md")
    ap.add_argument("--note", default="", help="what else ran on the machine")
    args = ap.parse_args()
    if args.every < 1:
        ap.error("--every: expected >= 1")
    models = model_paths(ap, args.model or ["committed=models/flow_pathdistill/model.pt"])
    torch.set_num_threads(1)
    targets = load_npz(args.targets)
    rows = np.arange(0, len(targets["start"]), args.every)
    scene = Scene()
    curves = target_curves(targets, rows)
    clearance = np.empty(len(rows))
    pair = np.empty(len(rows), dtype=object)
    current = None
    grid = {g.index: g.condition for g in conditions("train")}
    for n, i in enumerate(rows):
        ci = int(targets["condition_index"][i])
        if ci != current:
            current = ci
            scene.set_condition(grid[ci])
        clearance[n] = float(scene.check(curves[n]).clearance.min())
        ends = region_names(region_of_postures(scene, np.stack([curves[n, 0], curves[n, -1]])))
        pair[n] = pair_name(*ends) if "none" not in ends else "none"
    results = {}
    for name, path in models.items():
        t0 = time.perf_counter()
        free, max_err, rms = evaluate(path, targets, rows, curves, scene, grid)
        results[name] = {
            "path": path,
            "free_pct": 100 * float(free.mean()),
            "max_err_median": float(np.median(max_err)),
            "rms_median": float(np.median(rms)),
            "by_clearance": [
                _bucket(free, max_err, (clearance >= lo) & (clearance < hi), lo, hi)
                for lo, hi in CLEARANCE
            ],
            "by_error": [
                _bucket(free, max_err, (max_err >= lo) & (max_err < hi), lo, hi) for lo, hi in ERROR
            ],
            "by_pair": [
                {
                    **_bucket(free, max_err, pair == name, name, np.inf),
                    "clearance_median_m": (
                        float(np.median(clearance[pair == name])) if (pair == name).any() else None
                    ),
                }
                for name in PAIR_NAMES
            ],
            "seconds": time.perf_counter() - t0,
        }
        print(f"{name}: {results[name]['free_pct']:.1f} % free", flush=True)
    doc = {
        "machine": machine_description(1),
        "note": args.note,
        "targets": args.targets,
        "queries": len(rows),
        "every": args.every,
        "models": results,
    }
    out = Path(args.out)
    write_json(out.with_suffix(".json"), doc)
    write_text(out, report(doc, args))
    print(out.read_text())


def _bucket(free, max_err, mask, lo, hi) -> dict:
    n = int(mask.sum())
    return {
        "from": lo,
        "to": None if np.isinf(hi) else hi,
        "queries": n,
        "free_pct": 100 * float(free[mask].mean()) if n else None,
        "max_err_median": float(np.median(max_err[mask])) if n else None,
    }


def _range(b: dict, unit: str) -> str:
    if isinstance(b["from"], str):
        return b["from"]
    return f"≥ {b['from']:g} {unit}" if b["to"] is None else f"{b['from']:g}–{b['to']:g} {unit}"


def report(doc: dict, args) -> str:
    lines = [
        "# The flow's latent lines against their path-distillation targets (issue 24)",
        "",
        f"`benchmarks/target_fit.py --every {args.every}`: {doc['queries']} training queries "
        f"of `{doc['targets']}` (every {args.every}-th), each model's straight latent line "
        f"(G at {STEPS} waypoints, free by the Table 1 rule) against its target's curve at the "
        f"same parameters. Machine: {doc['machine']}. {doc['note']}".rstrip(),
        "",
        "| model | lines free % | max L-inf error, median (rad) | RMS error, median (rad) |",
        "|---|---|---|---|",
    ]
    for name, r in doc["models"].items():
        lines.append(
            f"| {name} | {r['free_pct']:.1f} | {r['max_err_median']:.3f} | {r['rms_median']:.3f} |"
        )
    for key, title, unit in (
        ("by_clearance", "the target curve's clearance to the shelf", "m"),
        ("by_error", "the line's max L-inf error to its target", "rad"),
        ("by_pair", "region pair", ""),
    ):
        names = list(doc["models"])
        lines += [
            "",
            f"Lines free (%) by {title} (queries in the bucket; median max error, rad):",
            "",
            "| bucket | " + " | ".join(names) + " |",
            "|---|" + "---|" * len(names),
        ]
        for j, b in enumerate(doc["models"][names[0]][key]):
            cells = []
            for name in names:
                c = doc["models"][name][key][j]
                cells.append(
                    "–"
                    if c["free_pct"] is None
                    else f"{c['free_pct']:.1f} ({c['queries']}; {c['max_err_median']:.2f})"
                )
            lines.append(f"| {_range(b, unit)} | " + " | ".join(cells) + " |")
    pairs = doc["models"][names[0]]["by_pair"]
    lines += [
        "",
        "Median clearance (m) of the target curves by region pair: "
        + ", ".join(
            f"{b['from']} {b['clearance_median_m']:.3f}"
            for b in pairs
            if b["clearance_median_m"] is not None
        )
        + ".",
    ]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
