"""Stress run of the whole planner: many random queries, every outcome verified or a clean failure.

Run: ``python benchmarks/stress.py [--queries 300] [--model models/full/model.pt]``. Each query
draws a condition (grid, off-grid inside the grid's span, or anywhere in the accepted
``CONDITION_BOUNDS``) and a start and goal posture uniformly in the joint ranges that are free
and keep the clearance margin (self distance >= 1 cm too), then answers it with *both* planners
(``latent`` with the model, objective ``none`` or, for a quarter of the queries, a random
objective; and ``rrtconnect``) through ``motion.solve.solve_query`` under the ``plan`` and
``trajectory`` params, the planner cap replaced by ``--timeout``.

Outcome of one run: ``verified`` (``trajectory.verify`` passes *and* an independent
``Scene.check`` of every sample keeps the margin), ``no_path`` (``PlanningError``),
``timing_failure`` (``TrajectoryError``), ``refused`` (``InputError``: should not happen, the
postures are valid) or ``exception`` (anything else: a bug; the traceback is kept). Also per run:
wall time; per verified trajectory: duration, peak jerk, acceleration sign changes per second,
and the same joint path re-timed with the earlier settings (``parametrizer: const_accel``,
``smoothing: 0``) for a before/after comparison on identical paths.

Writes ``reports/stress.md`` (tables) and ``reports/stress.json`` (every run). Peak memory is the
process's max RSS (``resource.getrusage``), also sampled after the first and the last query to
show growth.
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import resource
import time
import traceback
from pathlib import Path

import numpy as np
import torch

from latentcgan.config import PlanParams, TrajectoryParams, load_section
from latentcgan.errors import InputError
from latentcgan.files import write_json, write_text
from latentcgan.motion.solve import OBJECTIVES, PlanningError, solve_query
from latentcgan.motion.trajectory import TrajectoryError, smoothness, time_parameterise, verify
from latentcgan.world import conditions as grid_conditions
from latentcgan.world.scene import (
    CONDITION_BOUNDS,
    JOINT_LOWER,
    JOINT_UPPER,
    Condition,
    Scene,
)

KINDS = ("grid", "off_grid", "bounds")


def draw_condition(rng: np.random.Generator, grid) -> tuple[str, Condition]:
    u = rng.uniform()
    if u < 0.4:
        g = grid[int(rng.integers(len(grid)))]
        return "grid", g.condition
    if u < 0.8:
        lo = np.min([g.condition.as_array() for g in grid], axis=0)
        hi = np.max([g.condition.as_array() for g in grid], axis=0)
        return "off_grid", Condition(*(float(v) for v in rng.uniform(lo, hi)))
    b = CONDITION_BOUNDS
    lo = np.array([b["x"][0], b["y"][0], b["h"][0]])
    hi = np.array([b["x"][1], b["y"][1], b["h"][1]])
    return "bounds", Condition(*(float(v) for v in rng.uniform(lo, hi)))


def draw_posture(scene: Scene, rng: np.random.Generator, margin: float) -> np.ndarray:
    """Uniform in the joint ranges, free, >= margin from obstacles, >= 1 cm self distance."""
    for _ in range(100):
        batch = rng.uniform(JOINT_LOWER, JOINT_UPPER, size=(256, 6))
        r = scene.check(batch)
        ok = ~r.collision & (np.minimum(r.clearance, r.env_clearance) >= margin)
        for q in batch[ok]:
            if scene.min_distance(q, cap=max(margin, 0.01)) >= min(margin, 0.01):
                return q
    raise RuntimeError("no free posture found")


def percentile(values, q):
    return float(np.percentile(values, q)) if len(values) else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--queries", type=int, default=300, help="queries (x 2 planners)")
    parser.add_argument("--model", default=None, help="default: models/<plan.variant>/model.pt")
    parser.add_argument("--timeout", type=float, default=5.0, help="planner cap per run (s)")
    parser.add_argument(
        "--iterations",
        type=int,
        default=100,
        help="plan.iterations (Adam; only with plan.optimize_form: waypoints)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="reports/stress.md")
    parser.add_argument("--note", default="", help="what else ran on the machine")
    parser.add_argument(
        "--budget-s", type=float, default=None, help="stop after the query that passes this"
    )
    parser.add_argument("--stop-at", default=None, help="HH:MM UTC: also stop after it")
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.stop_at:  # a wall-clock deadline (the run waits for the shared CPU slot first)
        import datetime as dt

        now = dt.datetime.now(dt.UTC)
        hh, mm = (int(v) for v in args.stop_at.split(":"))
        stop = now.replace(hour=hh, minute=mm, second=0, microsecond=0)
        left = (stop - now).total_seconds()
        args.budget_s = left if args.budget_s is None else min(args.budget_s, left)

    from latentcgan.learning.models import load_model

    if args.model is None:
        args.model = f"models/{load_section('plan', PlanParams).variant}/model.pt"
    model = load_model(args.model)
    plan_params = dataclasses.replace(
        load_section("plan", PlanParams), timeout_s=args.timeout, iterations=args.iterations
    )
    traj_params = load_section("trajectory", TrajectoryParams)
    before_params = dataclasses.replace(traj_params, parametrizer="const_accel", smoothing=0.0)
    margin = traj_params.clearance
    rng = np.random.default_rng(args.seed)
    grid = grid_conditions.grid()
    scene = Scene(Condition(0.65, 0.0, 0.55))
    runs = []
    rss_first = None
    t_all = time.perf_counter()
    for i in range(args.queries):
        kind, condition = draw_condition(rng, grid)
        scene.set_condition(condition)
        depth = scene.depth_image()
        start = draw_posture(scene, rng, margin)
        goal = draw_posture(scene, rng, margin)
        objective = "none"
        if rng.uniform() < 0.25:
            objective = str(rng.choice([o for o in OBJECTIVES if o != "none"]))
        for planner in ("latent", "rrtconnect"):
            obj = objective if planner == "latent" else "none"
            run = {
                "query": i,
                "condition_kind": kind,
                "condition": [condition.x, condition.y, condition.h],
                "planner": planner,
                "objective": obj,
            }
            t0 = time.perf_counter()
            try:
                sol = solve_query(
                    scene, start, goal, planner, obj, model, depth, plan_params, traj_params
                )
                # what the caller of solve_query waits for (plan + TOPP-RA with its own
                # verification); the re-checks below are this benchmark's, not the user's
                run["solve_s"] = time.perf_counter() - t0
                traj = sol.trajectory
                problems = verify(scene, traj, start, goal, traj_params)
                r = scene.check(traj.position)
                nearest = float(np.min(np.minimum(r.clearance, r.env_clearance)))
                if nearest < margin - 1e-9:
                    problems.append(f"sample at {nearest:.4f} m, under the margin")
                run["seconds"] = time.perf_counter() - t0
                run.update(planning_s=sol.planning_s, timing_s=sol.timing_s)
                if problems:
                    run["outcome"] = "exception"
                    run["reason"] = "exported trajectory fails verification: " + "; ".join(problems)
                else:
                    run["outcome"] = "verified"
                    run.update(
                        duration_s=traj.duration,
                        min_obstacle_distance_m=nearest,
                        cag_repaired=sol.cag_repaired,
                        **smoothness(traj),
                    )
                    try:
                        old = time_parameterise(scene, sol.joint_path, before_params)
                        run["before"] = {"duration_s": old.duration, **smoothness(old)}
                    except TrajectoryError as exc:
                        run["before"] = {"failed": str(exc)}
            except PlanningError as exc:
                run.update(outcome="no_path", reason=str(exc))
            except TrajectoryError as exc:
                run.update(outcome="timing_failure", reason=str(exc))
            except InputError as exc:
                run.update(outcome="refused", reason=str(exc))
            except Exception as exc:  # noqa: BLE001 - the point is to count them
                run.update(outcome="exception", reason=repr(exc), traceback=traceback.format_exc())
            run.setdefault("seconds", time.perf_counter() - t0)
            runs.append(run)
        if rss_first is None:
            rss_first = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        if (i + 1) % 25 == 0:
            done = sum(r["outcome"] == "verified" for r in runs)
            print(f"{i + 1} queries, {len(runs)} runs, {done} verified", flush=True)
        if args.budget_s is not None and time.perf_counter() - t_all > args.budget_s:
            print(f"time budget {args.budget_s:g} s reached after {i + 1} queries", flush=True)
            break
    total_s = time.perf_counter() - t_all
    rss_peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    args.queries_done = runs[-1]["query"] + 1 if runs else 0
    write_report(args, runs, total_s, rss_first, rss_peak, traj_params, plan_params)


def summarise(runs):
    outcomes = ("verified", "no_path", "timing_failure", "refused", "exception")
    counts = {o: sum(r["outcome"] == o for r in runs) for o in outcomes}
    secs = [r["seconds"] for r in runs]
    out = {
        "runs": len(runs),
        **counts,
        "seconds_median": percentile(secs, 50),
        "seconds_p95": percentile(secs, 95),
        "seconds_max": max(secs) if secs else None,
    }
    ok = [r for r in runs if r["outcome"] == "verified"]
    if ok:
        out["min_obstacle_distance_m"] = min(r["min_obstacle_distance_m"] for r in ok)
        for key in (
            "seconds",
            "solve_s",
            "planning_s",
            "timing_s",
            "duration_s",
            "peak_jerk_rad_s3",
        ):
            values = [r[key] for r in ok]
            out[f"verified_{key}_median"] = percentile(values, 50)
            out[f"verified_{key}_mean"] = float(np.mean(values))
    both = [r for r in ok if "duration_s" in r.get("before", {})]
    if both:
        for key in ("peak_jerk_rad_s3", "accel_sign_changes_per_s", "duration_s"):
            out[f"{key}_before_median"] = percentile([r["before"][key] for r in both], 50)
            out[f"{key}_after_median"] = percentile([r[key] for r in both], 50)
            out[f"{key}_before_p95"] = percentile([r["before"][key] for r in both], 95)
            out[f"{key}_after_p95"] = percentile([r[key] for r in both], 95)
        ratio = [r["duration_s"] / r["before"]["duration_s"] for r in both]
        out["duration_ratio_median"] = percentile(ratio, 50)
        out["compared"] = len(both)
    return out


def end_to_end_lines(
    summary: dict,
    a_name: str = "latent",
    b_name: str = "rrtconnect",
    title: str = "End to end per planner (verified runs; median, mean in brackets)",
) -> list[str]:
    """Per planner, over its verified runs: end to end (``solve_query``: plan + TOPP-RA with
    its verification, what its caller waits for), planning and timing alone, the trajectory's
    duration and peak jerk (medians, means in brackets), and ``a_name`` / ``b_name``."""
    keys = (
        ("solve_s", "end to end: plan + timing (s)"),
        ("planning_s", "planning (s)"),
        ("timing_s", "TOPP-RA + checks (s)"),
        ("duration_s", "trajectory duration (s)"),
        ("peak_jerk_rad_s3", "peak jerk (rad/s^3)"),
    )
    a, b = summary.get(a_name, {}), summary.get(b_name, {})
    if "verified_solve_s_median" not in a or "verified_solve_s_median" not in b:
        return []
    lines = [
        "",
        f"## {title}",
        "",
        f"| | {a_name} | {b_name} | {a_name} / {b_name} (median) |",
        "|---|---:|---:|---:|",
    ]
    for key, label in keys:
        ma, mb = a[f"verified_{key}_median"], b[f"verified_{key}_median"]
        ratio = f"{ma / mb:.2f}" if mb else "-"
        lines.append(
            f"| {label} | {ma:.3f} ({a[f'verified_{key}_mean']:.3f}) | "
            f"{mb:.3f} ({b[f'verified_{key}_mean']:.3f}) | {ratio} |"
        )
    return lines


def write_report(args, runs, total_s, rss_first, rss_peak, traj_params, plan_params) -> None:
    groups = {"all": runs}
    for planner in ("latent", "rrtconnect"):
        groups[planner] = [r for r in runs if r["planner"] == planner]
    for kind in KINDS:
        groups[f"conditions: {kind}"] = [r for r in runs if r["condition_kind"] == kind]
    # the queries the latent planner answered with objective none, and RRT-Connect on the same
    none = {r["query"] for r in runs if r["planner"] == "latent" and r["objective"] == "none"}
    groups["latent, objective none"] = [r for r in groups["latent"] if r["query"] in none]
    groups["rrtconnect, same queries"] = [r for r in groups["rrtconnect"] if r["query"] in none]
    groups["latent, an objective"] = [r for r in groups["latent"] if r["query"] not in none]
    summary = {name: summarise(rs) for name, rs in groups.items()}
    doc = {
        "about": "benchmarks/stress.py: random queries x both planners (see its docstring)",
        "machine": f"{platform.machine()}, {platform.processor() or platform.system()}, 1 thread",
        "note": args.note,
        "queries": args.queries_done,
        "queries_asked": args.queries,
        "seed": args.seed,
        "model": args.model,
        "timeout_s": args.timeout,
        "adam_iterations": args.iterations,
        "clearance_margin_m": traj_params.clearance,
        "trajectory_params": dataclasses.asdict(traj_params),
        "total_s": total_s,
        "max_rss_mib_after_first_query": rss_first,
        "max_rss_mib": rss_peak,
        "summary": summary,
        "runs": runs,
    }
    out = Path(args.out)
    write_json(out.with_suffix(".json"), doc)
    cols = ("runs", "verified", "no_path", "timing_failure", "refused", "exception")
    cut = args.queries_done < args.queries
    budget = f" (of {args.queries} asked; time budget reached)" if cut else ""
    lines = [
        "# Stress run of the planner",
        "",
        f"`benchmarks/stress.py --queries {args.queries} --seed {args.seed} --timeout "
        f"{args.timeout:g}`: {args.queries_done} random queries{budget}, each answered by "
        "both planners "
        f"(`latent` with `{args.model}`, a quarter with a random objective, optimised as "
        f"`plan.optimize_form: {plan_params.optimize_form}` within "
        f"`plan.optimize_budget_s: {plan_params.optimize_budget_s}`; `rrtconnect`), "
        f"planner cap {args.timeout:g} s, "
        f"clearance margin {traj_params.clearance * 1e3:g} mm. Conditions: 40 % grid, 40 % "
        "off-grid inside the grid's span, 20 % anywhere in the accepted bounds; start and goal "
        "uniform in the joint ranges, free, keeping the margin. "
        f"Machine: {doc['machine']}. {args.note}",
        "",
        "| group | " + " | ".join(cols) + " | median s | p95 s | max s |",
        "|---|" + "---:|" * (len(cols) + 3),
    ]
    for name, s in summary.items():
        cells = [str(s[c]) for c in cols]
        times = [
            f"{s[k]:.2f}" if s[k] is not None else "-"
            for k in ("seconds_median", "seconds_p95", "seconds_max")
        ]
        lines.append(f"| {name} | " + " | ".join(cells + times) + " |")
    lines += [
        "",
        "Times in the table above: each run with this benchmark's own re-verification of the "
        "trajectory (samples, limits, clearance) after `solve_query`; the end-to-end tables "
        "below time `solve_query` alone.",
    ]
    lines += end_to_end_lines(summary)
    lines += end_to_end_lines(
        summary,
        "latent, objective none",
        "rrtconnect, same queries",
        "End to end on the queries the latent planner answered with objective none",
    )
    s = summary["all"]
    lines += [
        "",
        f"Exceptions: **{s['exception']}**. Wall time {total_s:.0f} s for {len(runs)} runs. "
        f"Peak memory (max RSS) {rss_peak:.0f} MiB ({rss_first:.0f} MiB after the first query).",
    ]
    if "min_obstacle_distance_m" in s:
        lines.append(
            f"Closest sample of any verified trajectory to shelf/floor/pedestal: "
            f"{s['min_obstacle_distance_m'] * 1e3:.2f} mm (margin {traj_params.clearance * 1e3:g} "
            "mm)."
        )
    if "compared" in s:
        lines += [
            "",
            f"## Smoothness, same joint paths re-timed ({s['compared']} verified trajectories)",
            "",
            "Before: `parametrizer: const_accel`, `smoothing: 0` (the earlier timing); after: "
            f"`parametrizer: {traj_params.parametrizer}`, `smoothing: {traj_params.smoothing:g}`.",
            "",
            "| | before median | after median | before p95 | after p95 |",
            "|---|---:|---:|---:|---:|",
        ]
        for key, label in (
            ("peak_jerk_rad_s3", "peak jerk (rad/s^3)"),
            ("accel_sign_changes_per_s", "accel. sign changes /s (worst joint)"),
            ("duration_s", "duration (s)"),
        ):
            lines.append(
                f"| {label} | {s[key + '_before_median']:.2f} | {s[key + '_after_median']:.2f} "
                f"| {s[key + '_before_p95']:.2f} | {s[key + '_after_p95']:.2f} |"
            )
        lines.append("")
        lines.append(f"Duration after / before, median: {s['duration_ratio_median']:.3f}.")
    failures = [r for r in runs if r["outcome"] in ("exception", "refused")]
    if failures:
        lines += ["", "## Exceptions and refusals", ""]
        lines += [f"- query {r['query']} {r['planner']}: {r['reason']}" for r in failures[:20]]
    reasons: dict[str, int] = {}
    for r in runs:
        if r["outcome"] in ("no_path", "timing_failure"):
            key = f"{r['planner']}: {r['reason'].split(':')[0]}"
            reasons[key] = reasons.get(key, 0) + 1
    if reasons:
        lines += ["", "## Clean failures by reason", "", "| reason | runs |", "|---|---:|"]
        lines += [f"| {k} | {v} |" for k, v in sorted(reasons.items(), key=lambda kv: -kv[1])]
    write_text(out, "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
