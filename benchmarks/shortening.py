"""Shortening benchmark (issue 23): our dense-checked shortcut against OMPL's PathSimplifier on
the latent planner's own paths, beside RRT-Connect (simplified), in one process. Run:
``.venv/bin/python benchmarks/shortening.py [--queries 20] [--budgets 0.01 0.03 0.1]``. Per test
query (every ``--every``-th of data/queries.npz, the first ``--queries``) at the clearance margin
of ``trajectory.clearance`` (what ``latentcgan plan`` keeps): the planner's path
(``plan.variant``'s model, ``plan.shorten: none``), then each method and budget on that same path:
its wall time, checks, joint-space length (rad), flange path length (m), TOPP-RA duration (s) and
peak jerk (rad/s^3) under the ``trajectory`` params (``--picks``: the shortcut with each choice of
point pairs; ``--tries``: with each number of random tries; ``--budgets none``: no clock, every try
done); RRT-Connect (OMPL, simplified, seeded) on the same query for reference. ``--source
rrtconnect-raw`` shortens RRT-Connect's unsimplified solution instead (what the planner's direct
fallback hands the shortening). Medians over the queries and ratios to RRT-Connect; writes
``benchmarks/results/shortening.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np
import torch

from latentcgan.config import PlanParams, TrajectoryParams, load_section
from latentcgan.files import load_npz, write_json
from latentcgan.hardware import machine_description
from latentcgan.learning.models import load_model
from latentcgan.motion.planner import Planner
from latentcgan.motion.trajectory import TrajectoryError, smoothness, time_parameterise
from latentcgan.planning.repair import (
    flange_length,
    joint_length,
    plan_ompl,
    shortcut_path,
    shorten_path,
    warm_up_ompl,
)
from latentcgan.world.queries import load_queries
from latentcgan.world.scene import Condition, Scene


def timed(scene, path, params) -> dict:
    try:
        traj = time_parameterise(scene, path, params)
    except TrajectoryError as exc:
        return {"duration_s": None, "peak_jerk": None, "timing_error": str(exc)}
    return {"duration_s": traj.duration, "peak_jerk": smoothness(traj)["peak_jerk_rad_s3"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--queries", type=int, default=20)
    parser.add_argument("--every", type=int, default=16, help="take every n-th test query")
    parser.add_argument(
        "--budgets",
        type=lambda v: None if v == "none" else float(v),
        nargs="+",
        default=[0.01, 0.03, 0.1],
        help="seconds, or none: no clock (the shortcut then does all its tries; deterministic)",
    )
    parser.add_argument("--methods", nargs="+", default=["shortcut", "ompl"])
    parser.add_argument(
        "--picks",
        nargs="+",
        default=["flange"],
        choices=["uniform", "joint", "flange"],
        help="the shortcut's choice of point pairs (repair.shortcut_path's pick)",
    )
    parser.add_argument(
        "--tries",
        type=int,
        nargs="+",
        default=[16],
        help="the shortcut's random tries (repair.shortcut_path's tries; each value a run)",
    )
    parser.add_argument(
        "--source",
        choices=["planner", "rrtconnect-raw"],
        default="planner",
        help="the paths to shorten: the latent planner's (plan.shorten none), or RRT-Connect's "
        "unsimplified solution (what the planner's direct fallback hands the shortening)",
    )
    parser.add_argument(
        "--only-repaired",
        action="store_true",
        help="with --source planner: only the queries whose path CAG made (no free candidate)",
    )
    parser.add_argument("--out", default="benchmarks/results/shortening.json")
    parser.add_argument("--note", default="", help="what else ran on the machine")
    args = parser.parse_args()
    torch.set_num_threads(1)
    plan = load_section("plan", PlanParams)
    traj_params = load_section("trajectory", TrajectoryParams)
    model = load_model(f"models/{plan.variant}/model.pt")
    queries = load_queries("data/queries.npz").of_split("test")
    depth = load_npz("data/conditions.npz")["depth"]
    base = Scene()
    scene = base.with_clearance(traj_params.clearance)
    planner = Planner(model, dataclasses.replace(plan, shorten="none", timeout_s=5.0), scene)
    warm_up_ompl()
    rows = []
    for q in range(0, len(queries.start), args.every)[: args.queries]:
        base.set_condition(Condition(*map(float, queries.condition[q])))
        planner.set_condition(depth=depth[queries.condition_index[q]])
        start, goal = queries.start[q], queries.goal[q]
        if args.source == "planner":
            r = planner.plan(start, goal)
            if not r.solved or (args.only_repaired and r.status == "free"):
                continue
            path, status, ms = r.path, r.status, 1e3 * r.seconds["total"]
        else:
            raw = plan_ompl(scene, start, goal, "rrtconnect", 5.0, 0, simplify=False)
            if not raw.solved:
                continue
            path, status, ms = raw.path, raw.status, 1e3 * raw.time_s
        row = {"query": int(q), "plan": {"status": status, "ms": ms}}
        none = timed(scene, path, traj_params)
        row["none"] = {
            "ms": 0.0,
            "length": joint_length(path),
            "flange_m": flange_length(scene, path),
            **none,
        }
        runs = [
            (
                m
                + (f"/{pick}" if m == "shortcut" and len(args.picks) > 1 else "")
                + (f"/t{tries}" if m == "shortcut" and len(args.tries) > 1 else ""),
                m,
                pick,
                tries,
            )
            for m in args.methods
            for pick in (args.picks if m == "shortcut" else [None])
            for tries in (args.tries if m == "shortcut" else [None])
        ]
        for name, method, pick, tries in runs:
            for budget in args.budgets:
                if pick is not None:
                    s = shortcut_path(
                        scene, path, planner.dense_max_step, budget, 0, tries=tries, pick=pick
                    )
                else:
                    s = shorten_path(scene, path, method, planner.dense_max_step, budget, 0)
                assert scene.path_is_free(s.path, planner.dense_max_step)
                row[f"{name}@{'none' if budget is None else f'{budget:g}'}"] = {
                    "ms": 1e3 * s.seconds,
                    "length": s.length,
                    "checks": s.checks,
                    "flange_m": flange_length(scene, s.path),
                    "vertices": len(s.path),
                    **timed(scene, s.path, traj_params),
                }
        t = time.perf_counter()
        o = plan_ompl(scene, start, goal, "rrtconnect", 5.0, 0)
        if o.solved:
            row["rrtconnect"] = {
                "ms": 1e3 * (time.perf_counter() - t),
                "solve_ms": 1e3 * o.solve_s,
                "length": joint_length(o.path),
                "flange_m": flange_length(scene, o.path),
                **timed(scene, o.path, traj_params),
            }
        rows.append(row)
        brief = {
            k: (v["ms"], v.get("length"), v.get("duration_s"))
            for k, v in row.items()
            if k != "query"
        }
        print(q, brief, flush=True)
    keys = [k for k in rows[0] if k not in ("query", "plan")] if rows else []
    both = [r for r in rows if "rrtconnect" in r]
    summary = {}
    for k in keys:
        vals = {
            f: [r[k][f] for r in both if r[k].get(f) is not None]
            for f in ("ms", "checks", "length", "flange_m", "duration_s", "peak_jerk")
        }
        summary[k] = {f"{f}_median": float(np.median(v)) if v else None for f, v in vals.items()}
        for f in ("length", "flange_m", "duration_s"):
            pairs = [
                r[k][f] / r["rrtconnect"][f]
                for r in both
                if r[k].get(f) is not None and r["rrtconnect"].get(f)
            ]
            ratio = float(np.median(pairs)) if pairs else None
            summary[k][f"{f}_ratio_to_rrtconnect_median"] = ratio
    result = {
        "machine": machine_description(1),
        "note": args.note,
        "model": plan.variant,
        "clearance_m": traj_params.clearance,
        "queries": len(rows),
        "summary": summary,
        "rows": rows,
    }
    write_json(args.out, result)
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
