"""What a user of ``latentcgan plan`` gets at conditions off the grid (issues 22 and 23).

Run: ``.venv/bin/python benchmarks/offgrid_plan.py [--conditions 4] [--per-condition 6]``.
Conditions: ``--conditions`` shelf poses drawn uniformly inside the grid's span but off every
grid point (at least 1 cm away in x, y and h); per condition, ``--per-condition`` start/goal
pairs from the region boxes (``world.regions``: all six region pairs in turn), free and keeping
the clearance margin. Each query is answered, through ``motion.solve.solve_query`` exactly as
``latentcgan plan`` does (the checkout's ``plan`` and ``trajectory`` params, one loaded
``Planner`` per condition, warmed before the clock), by: ``rrtconnect``; ``latent`` with
objective ``none``; and ``latent`` with objective ``jerk``. Per answer: planning time, joint-space
length, trajectory duration after TOPP-RA, peak jerk and RMS jerk of the 500 Hz samples. Ratios
are of medians (and means for planning time) on the same queries, in one process. Writes
``reports/offgrid_plan.md`` and ``.json``.

``--objectives`` picks the latent objective rows (default jerk); ``--plan-rows`` adds rows with
plan keys changed, per objective. Per row also the TOPP-RA time, end to end (plan + timing)
and the final path's objective costs on an arc-length resampling (:func:`arc_costs`).

``--ablations`` (issue 22) adds rows of objective jerk with parts of it switched off
(:data:`ABLATIONS`: the shortening, the joint-space smoothing, the jerk-limited timing) and
``latent/none+filtered`` (the objective-none path timed by the jerk-limited timing: how much of
the gain is the timing's alone), and per row the paired ratios to ``latent/none``: RMS jerk,
duration, joint length, added planning time, and the RMS jerk ratio a uniform slow-down to the
same duration would give (duration ratio ** -3).
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np
import torch
import yaml

from latentcgan.config import find_checkout, planning_params
from latentcgan.files import write_json, write_text
from latentcgan.hardware import machine_description
from latentcgan.learning.models import load_model
from latentcgan.motion.planner import Planner
from latentcgan.motion.solve import OBJECTIVES, PlanningError, solve_query
from latentcgan.motion.trajectory import TrajectoryError, smoothness, time_parameterise
from latentcgan.planning.repair import flange_length, joint_length
from latentcgan.world import conditions as grid_conditions
from latentcgan.world.regions import REGIONS, sample_region_postures
from latentcgan.world.scene import Condition, Scene

RUNS = (("rrtconnect", "none"), ("latent", "none"))
#: ``--ablations``: objective jerk with parts of it off (``plan`` overrides), beside the product
ABLATIONS = {
    "jerk:unshortened,time-optimal": {
        "shorten": "none",
        "jerk_smoothing": 0.0,
        "jerk_filter_s": (),
    },
    "jerk:shortened,time-optimal": {"jerk_smoothing": 0.0, "jerk_filter_s": ()},
    "jerk:shortened+smoothed,time-optimal": {"jerk_filter_s": ()},
    "jerk:shortened,filtered": {"jerk_smoothing": 0.0},
}


#: Per-run figures: planning time, joint-space length, flange path length along the waypoints
#: and along the motion (each joint segment at 0.01 rad), the straight joint distance start ->
#: goal, whether ``plan.detour_restart`` took RRT-Connect's path, duration, jerk
FIELDS = (
    "planning_s",
    "joint_length_rad",
    "flange_length_m",
    "flange_arc_m",
    "straight_rad",
    "detour_restarted",
    "duration_s",
    "peak_jerk",
    "rms_jerk",
    "timing_s",
    "end_to_end_s",
    "arc_velocity",
    "arc_acceleration",
    "arc_jerk",
)


#: The figures given as ratios to RRT-Connect's
RATIO_FIELDS = (
    "planning_s",
    "joint_length_rad",
    "flange_length_m",
    "flange_arc_m",
    "duration_s",
    "peak_jerk",
    "end_to_end_s",
)

#: Waypoints of the arc-length resampling on which the final paths' objective costs are compared
ARC_WAYPOINTS = 200


def arc_costs(path: np.ndarray, n: int = ARC_WAYPOINTS) -> dict[str, float]:
    """The final joint path (W, 6) resampled to ``n`` waypoints evenly spaced in joint-space arc
    length, and its sums of squared first, second and third differences (the objectives
    velocity, acceleration and jerk of ``planning.latent`` on a common parameterisation, so
    that paths of any waypoint count compare; rad^2)."""
    path = np.asarray(path, dtype=float)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    if s[-1] <= 0:
        return {"arc_velocity": 0.0, "arc_acceleration": 0.0, "arc_jerk": 0.0}
    u = np.linspace(0.0, s[-1], n)
    q = np.stack([np.interp(u, s, path[:, j]) for j in range(path.shape[1])], axis=1)
    return {
        f"arc_{name}": float((np.diff(q, n=k, axis=0) ** 2).sum())
        for k, name in ((1, "velocity"), (2, "acceleration"), (3, "jerk"))
    }


def off_grid_conditions(rng, n: int) -> list[Condition]:
    grid = np.array([g.condition.as_array() for g in grid_conditions.grid()])
    lo, hi = grid.min(axis=0), grid.max(axis=0)
    out = []
    while len(out) < n:
        c = rng.uniform(lo, hi)
        if np.min(np.max(np.abs(grid - c), axis=1)) >= 0.01:
            out.append(Condition(*map(float, c)))
    return out


def queries(conditions: int, per_condition: int, seed: int, clearance: float):
    """[(condition, pair, start, goal)]: ``conditions`` shelf poses off the grid, then per pose
    ``per_condition`` free start/goal pairs keeping ``clearance`` (m), the six region pairs in
    turn (this benchmark's queries, and ``offgrid_lines.py``'s)."""
    rng = np.random.default_rng(seed)
    scene = Scene()
    margin_scene = scene.with_clearance(clearance)
    pairs = [(a, b) for i, a in enumerate(REGIONS) for b in REGIONS[i + 1 :]]
    out = []
    for condition in off_grid_conditions(rng, conditions):
        scene.set_condition(condition)
        for q in range(per_condition):
            a, b = pairs[q % len(pairs)]
            while True:
                ends = list(sample_region_postures(scene, (a, b), rng))
                if not margin_scene.collides(np.stack(ends)).any():
                    break
            out.append((condition, f"{a}-{b}", ends[0], ends[1]))
    return out


def figures(scene, sol, t=None) -> dict[str, float]:
    t = sol.trajectory if t is None else t
    a = np.asarray(t.acceleration)
    jerk = np.diff(a, axis=0) * t.sample_rate_hz if len(a) > 1 else np.zeros((1, 6))
    return {
        "planning_s": sol.planning_s,
        "joint_length_rad": joint_length(sol.joint_path),
        "flange_length_m": flange_length(scene, np.asarray(sol.joint_path, dtype=float)),
        "flange_arc_m": flange_length(scene, np.asarray(sol.joint_path, dtype=float), 0.01),
        "straight_rad": float(np.linalg.norm(sol.joint_path[-1] - sol.joint_path[0])),
        "detour_restarted": float(any("after a detour" in s for s in sol.stages)),
        "duration_s": float(t.duration),
        "peak_jerk": smoothness(t)["peak_jerk_rad_s3"],
        "rms_jerk": float(np.sqrt((jerk**2).sum(axis=1).mean())),
        "timing_s": float(sol.timing_s),
        "end_to_end_s": float(sol.planning_s + sol.timing_s),
        **arc_costs(sol.joint_path),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--conditions", type=int, default=4)
    ap.add_argument("--per-condition", type=int, default=6)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--note", default="", help="what else ran on the machine")
    ap.add_argument("--out", default="reports/offgrid_plan")
    ap.add_argument("--ablations", action="store_true", help="objective jerk's parts off, rows")
    ap.add_argument(
        "--objectives",
        nargs="*",
        default=["jerk"],
        metavar="OBJECTIVE",
        help="latent rows with these objectives beside latent/none (default: jerk)",
    )
    ap.add_argument(
        "--plan-rows",
        nargs="*",
        default=[],
        metavar="[OBJECTIVE:]KEY=VALUE[&KEY=VALUE...]",
        help="extra latent rows (objective none unless given), each with plan keys changed "
        "(VALUE in YAML), e.g. velocity:optimize_budget_s=0.05&shorten_objectives=[velocity]",
    )
    args = ap.parse_args(argv)
    objectives = [o for o in OBJECTIVES if o != "none"]
    bad = [o for o in args.objectives if o not in objectives]
    if bad:
        ap.error(f"--objectives {bad}: expected names of {objectives}")
    if args.ablations and "jerk" not in args.objectives:
        ap.error("--ablations compares against latent/jerk: keep jerk in --objectives")
    torch.set_num_threads(1)
    plan, traj = planning_params(find_checkout())
    model = load_model(f"models/{plan.variant}/model.pt")
    scene = Scene()
    margin_scene = scene.with_clearance(traj.clearance)
    runs = [(f"{n}/{o}", n, o, plan) for n, o in RUNS]
    runs += [(f"latent/{o}", "latent", o, plan) for o in args.objectives]
    if args.ablations:
        runs += [(f"latent/{k}", "latent", "jerk", dataclasses.replace(plan, **v))
                 for k, v in ABLATIONS.items()]  # fmt: skip
    for row in args.plan_rows:
        head = row.split("=", 1)[0]
        objective, _, kv = row.partition(":") if ":" in head else ("none", "", row)
        changes = {}
        for part in kv.split("&"):
            key, sep, value = part.partition("=")
            if not sep or key not in {f.name for f in dataclasses.fields(plan)}:
                ap.error(
                    f"--plan-rows {row!r}: expected [OBJECTIVE:]KEY=VALUE[&KEY=VALUE...], KEY a "
                    "plan params key"
                )
            value = yaml.safe_load(value)
            changes[key] = tuple(value) if isinstance(value, list) else value
        if objective not in OBJECTIVES:
            ap.error(f"--plan-rows {row!r}: objective {objective!r} not one of {OBJECTIVES}")
        changed = dataclasses.replace(plan, **changes)
        changed.validate()
        runs.append((f"latent/{objective}:{kv}", "latent", objective, changed))
    keys = [k for k, *_ in runs] + (["latent/none+filtered"] if args.ablations else [])
    rows = []
    current = planner = None
    for condition, pair, *ends in queries(args.conditions, args.per_condition, args.seed,
                                          traj.clearance):  # fmt: skip
        if condition is not current:
            current = condition
            scene.set_condition(condition)
            planner = Planner(model, plan, scene)
            planner.set_condition(depth=scene.depth_image())
        if len(rows) == 0:  # warm the planner (torch's first calls) before any clock
            solve_query(scene, *ends, "latent", "jerk", model, params=plan,
                        trajectory_params=traj, latent_planner=planner)  # fmt: skip
        row = {"condition": condition.as_array().tolist(), "pair": pair}
        for key, name, objective, p in runs:
            planner.params = p  # the latent planner plans with its own params
            try:
                sol = solve_query(scene, *ends, name, objective, model, params=p,
                                  trajectory_params=traj, latent_planner=planner)  # fmt: skip
                row[key] = figures(scene, sol)
                if key == "latent/none" and args.ablations:
                    timed = time_parameterise(margin_scene, sol.joint_path, traj,
                                              plan.jerk_filter_s)  # fmt: skip
                    row["latent/none+filtered"] = figures(scene, sol, timed)
            except (PlanningError, TrajectoryError) as exc:
                row[key] = {"failed": str(exc)}
        planner.params = plan
        rows.append(row)
        print(len(rows), row["pair"], {k: v.get("planning_s") for k, v in row.items()
                                        if isinstance(v, dict)})  # fmt: skip
    summary = {}
    for key in keys:
        ok = [r[key] for r in rows if key in r and "failed" not in r[key]]
        summary[key] = {"solved": len(ok), "queries": len(rows)}
        for f in FIELDS:
            vals = np.array([r[f] for r in ok])
            summary[key][f"{f}_median"] = float(np.median(vals)) if len(vals) else None
            summary[key][f"{f}_mean"] = float(np.mean(vals)) if len(vals) else None
    both = [r for r in rows if all(k in r and "failed" not in r[k] for k in keys)]

    def paired(f, num, den, stat=np.median):
        x = np.array([r[num][f] for r in both])
        y = np.array([r[den][f] for r in both])
        return float(stat(x) / stat(y)) if len(both) else None

    ratios = {
        f"{'ours' if key == 'latent/none' else key}_vs_rrtconnect": {
            f"{f}_{s.__name__}": paired(f, key, "rrtconnect/none", s)
            for f in RATIO_FIELDS
            for s in (np.median, np.mean)
        }
        for key in keys
        if key.startswith("latent/") and key != "latent/none+filtered"
    }
    if "latent/jerk" in keys:
        ratios["jerk_vs_none"] = {
            "added_planning_ms_median": float(
                np.median(
                    [r["latent/jerk"]["planning_s"] - r["latent/none"]["planning_s"] for r in both]
                )
                * 1e3
            )
            if both
            else None,  # fmt: skip
            "rms_jerk_ratio_median": float(
                np.median(
                    [r["latent/jerk"]["rms_jerk"] / r["latent/none"]["rms_jerk"] for r in both]
                )
            )
            if both
            else None,  # fmt: skip
        }

    def versus_none(key):
        def per(f):
            return np.array([r[key][f] / r["latent/none"][f] for r in both])

        dur = per("duration_s")
        return {
            "rms_jerk_ratio_median": float(np.median(per("rms_jerk"))),
            "duration_ratio_median": float(np.median(dur)),
            "uniform_slowdown_rms_ratio_median": float(np.median(dur**-3.0)),
            "joint_length_ratio_median": float(np.median(per("joint_length_rad"))),
            "added_planning_ms_median": float(1e3 * np.median(
                [r[key]["planning_s"] - r["latent/none"]["planning_s"] for r in both])),
        }  # fmt: skip

    if args.ablations and both:
        ratios["vs_latent_none"] = {k: versus_none(k) for k in keys if k.startswith("latent/")}
    machine = machine_description(1)
    lines = [
        "# `latentcgan plan` at conditions off the grid (issues 22, 23)",
        "",
        f"`benchmarks/offgrid_plan.py --conditions {args.conditions} --per-condition "
        f"{args.per_condition} --seed {args.seed}"
        + (f" --objectives {' '.join(args.objectives)}" if args.objectives != ["jerk"] else "")
        + "".join(f' --plan-rows "{r}"' for r in args.plan_rows)
        + f"`: {len(rows)} region-to-region queries at "
        f"{args.conditions} shelf poses off the grid, each answered by RRT-Connect, Ours "
        f"(objective none) and Ours with the objectives {', '.join(args.objectives) or '(none)'} "
        "through `solve_query` with the checkout's "
        f"`plan`/`trajectory` params, in one process. Machine: {machine}. {args.note}",
        "",
        "| planner | solved | planning ms median / mean | joint length rad median "
        "| flange length m median (along the motion) | duration s median | peak jerk median "
        "| RMS jerk median | detours restarted | TOPP-RA + checks ms median "
        "| end to end ms median / mean |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key, s in summary.items():

        def g(f, scale=1.0, fmt=".1f", s=s):
            v = s[f]
            return "–" if v is None else format(v * scale, fmt)

        lines.append(
            f"| {key} | {s['solved']} / {s['queries']} | {g('planning_s_median', 1e3)} / "
            f"{g('planning_s_mean', 1e3)} | {g('joint_length_rad_median', fmt='.2f')} | "
            f"{g('flange_length_m_median', fmt='.2f')} ({g('flange_arc_m_median', fmt='.2f')}) "
            f"| {g('duration_s_median', fmt='.2f')} | {g('peak_jerk_median', fmt='.0f')} | "
            f"{g('rms_jerk_median', fmt='.1f')} | "
            f"{g('detour_restarted_mean', s['solved'], fmt='.0f')} | "
            f"{g('timing_s_median', 1e3)} | {g('end_to_end_s_median', 1e3)} / "
            f"{g('end_to_end_s_mean', 1e3)} |"
        )
    lines += [
        "",
        f"The final joint paths resampled to {ARC_WAYPOINTS} waypoints evenly spaced in arc "
        "length: the objectives' sums of squared first / second / third differences (rad^2, "
        "medians; lower is shorter / smoother as a geometric path, whatever its timing):",
        "",
        "| planner | velocity | acceleration | jerk |",
        "|---|---|---|---|",
    ]
    for key, s in summary.items():
        cells = [s[f"arc_{o}_median"] for o in ("velocity", "acceleration", "jerk")]
        lines.append(
            f"| {key} | " + " | ".join("–" if v is None else f"{v:.3g}" for v in cells) + " |"
        )
    lines += ["", f"Ratios on the {len(both)} queries every run solved:", ""]
    for group, vals in ratios.items():
        if group == "vs_latent_none":
            continue
        lines.append(
            f"- {group}: " + ", ".join(
                f"{k} {'–' if v is None else format(v, '.3g')}" for k, v in vals.items())
        )  # fmt: skip
    if "vs_latent_none" in ratios:
        lines += [
            "",
            f"Paired against latent/none on the same {len(both)} queries (medians of per-query "
            "ratios; uniform slow-down: the RMS jerk ratio that slowing latent/none down to the "
            "same duration would give, duration ratio ** -3):",
            "",
            "| row | RMS jerk ratio | duration ratio | uniform slow-down RMS ratio "
            "| joint length ratio | added planning ms |",
            "|---|---|---|---|---|---|",
        ]
        for key, v in ratios["vs_latent_none"].items():
            lines.append(
                f"| {key} | {v['rms_jerk_ratio_median']:.3f} | {v['duration_ratio_median']:.3f} "
                f"| {v['uniform_slowdown_rms_ratio_median']:.3f} "
                f"| {v['joint_length_ratio_median']:.3f} | {v['added_planning_ms_median']:.0f} |"
            )
    out = Path(args.out)
    write_json(out.with_suffix(".json"), {"machine": machine, "note": args.note,
               "summary": summary, "ratios": ratios, "rows": rows})  # fmt: skip
    write_text(out.with_suffix(".md"), "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
