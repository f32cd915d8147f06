"""The ``export`` stage: a documented set of sample trajectories and their Rerun recordings.

For the first ``export.conditions`` test conditions that have queries (grid order), every query
of ``data/queries.npz`` is answered with ``export.planner`` for each objective of
``export.objectives`` (``none`` = the straight latent line, i.e. without optimisation; others
run Adam through G), repaired by CAG, timed by TOPP-RA and verified (``solve.solve_query``).

Outputs (file stem ``c<grid index>_q<query index>_<objective>``):

- ``exports/<stem>.mcap``: the trajectory (topics in ``export_mcap``);
- ``logs/rerun/export/<stem>.rrd``: its recording (``record_rerun.record_trajectory``);
- ``exports/index.json``: one entry per (query, objective): condition, regions, planner,
  objective, files, and the trajectory's duration, peak speed/acceleration fractions and minimum
  clearance, or the reason it failed (no file then). No timings: the same inputs give the same
  index;
- ``metrics/export.json``: counts; ``metrics/timings/export.json``: the wall times (planning,
  TOPP-RA) of this run.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from latentcgan.config import ExportParams, PlanParams, TrajectoryParams
from latentcgan.errors import InputError
from latentcgan.files import load_npz, write_json
from latentcgan.world.scene import Condition, Scene

EXPORT_DIR = Path("exports")
#: The wall-clock keys of ``metrics/export.json`` (they go to ``metrics/timings/export.json``).
EXPORT_WALL_CLOCK = ["export/planning_ms_mean", "export/toppra_ms_mean"]
RRD_DIR = Path("logs/rerun/export")


def export_samples(
    params: ExportParams,
    plan_params: PlanParams,
    trajectory_params: TrajectoryParams,
    queries_path="data/queries.npz",
    conditions_path="data/conditions.npz",
    model_path="models/full/model.pt",
    export_dir=EXPORT_DIR,
    rrd_dir=RRD_DIR,
) -> dict:
    """Write the sample trajectories (see the module docstring); return the metrics dict."""
    from latentcgan.motion.solve import PlanningError, solve_query
    from latentcgan.motion.trajectory import TrajectoryError, smoothness
    from latentcgan.planning.repair import started_over
    from latentcgan.recording.solution_files import write_solution_files
    from latentcgan.recording.trajectory_mcap import ExportInfo, export_bytes
    from latentcgan.world.queries import load_queries

    queries = load_queries(queries_path)
    grid = load_npz(conditions_path)
    test = queries.split == "test"
    chosen = list(dict.fromkeys(queries.condition_index[test].tolist()))[: params.conditions]
    if not chosen:
        raise InputError(f"{queries_path}: no test queries to export")
    # the files must be the same bytes for the same inputs whatever the machine's load: no
    # wall-clock budget decides where the planner stops (counted work and seeds only)
    plan_params = dataclasses.replace(
        plan_params, shorten_budget_s=None, repair_budget_s=None, optimize_budget_s=None
    )
    model = None
    if params.planner == "latent":
        from latentcgan.learning.models import load_model

        model = load_model(model_path)
    objectives = params.objectives if params.planner == "latent" else ("none",)
    export_dir, rrd_dir = Path(export_dir), Path(rrd_dir)
    scene = Scene(Condition(*queries.condition[np.flatnonzero(test)[0]]))
    entries, planning_s, timing_s = [], [], []
    for index in chosen:
        rows = np.flatnonzero(test & (queries.condition_index == index))
        scene.set_condition(Condition(*(float(v) for v in queries.condition[rows[0]])))
        depth = grid["depth"][int(index)]  # conditions.npz is in grid order
        planner = None
        if model is not None:  # condition features once per condition, kept for its queries
            from latentcgan.motion.planner import Planner

            planner = Planner(model, plan_params, scene)
            planner.set_condition(depth=depth)
        for row in rows:
            for objective in objectives:
                stem = f"c{index:03d}_q{int(queries.query_index[row])}_{objective}"
                entry = {
                    "stem": stem,
                    "condition_index": int(index),
                    "condition": [float(v) for v in queries.condition[row]],
                    "start_region": str(queries.start_region[row]),
                    "goal_region": str(queries.goal_region[row]),
                    "start": queries.start[row].tolist(),
                    "goal": queries.goal[row].tolist(),
                    "planner": params.planner,
                    "objective": objective,
                }
                try:
                    sol = solve_query(
                        scene,
                        queries.start[row],
                        queries.goal[row],
                        params.planner,
                        objective,
                        model,
                        depth,
                        plan_params,
                        trajectory_params,
                        latent_planner=planner,
                    )
                    info = ExportInfo(
                        params.planner,
                        objective,
                        {
                            "condition_index": str(index),
                            "query": stem,
                            "regions": f"{entry['start_region']}->{entry['goal_region']}",
                            **sol.extra,
                        },
                    )
                    data = export_bytes(scene, sol.trajectory, info, trajectory_params)
                except (PlanningError, TrajectoryError) as exc:
                    entries.append({**entry, "ok": False, "reason": str(exc)})
                    continue
                files = write_solution_files(
                    export_dir / f"{stem}.mcap",
                    data,
                    scene,
                    sol,
                    depth,
                    rrd_dir / f"{stem}.rrd" if params.rrd else None,
                    f"export-{stem}",
                )
                planning_s.append(sol.planning_s)
                timing_s.append(sol.timing_s)
                t = sol.trajectory
                entries.append(
                    {
                        **entry,
                        "ok": True,
                        "files": files,
                        "stages": sol.stages,
                        "cag_repaired": sol.cag_repaired,
                        "cag_stretches": sol.cag_stretches,
                        "plan_status": sol.plan_status,
                        "duration_s": round(t.duration, 6),
                        "samples": len(t.time),
                        "curve": t.curve,
                        "refinements": t.refinements,
                        "peak_velocity_fraction": round(t.peak_velocity_fraction, 6),
                        "peak_acceleration_fraction": round(t.peak_acceleration_fraction, 6),
                        "min_clearance_m": round(sol.min_clearance, 6),
                        "min_env_clearance_m": round(sol.min_env_clearance, 6),
                        **{k: round(v, 3) for k, v in smoothness(t).items()},
                    }
                )
    write_json(
        export_dir / "index.json",
        {
            "about": (
                "Sample trajectories of the export stage "
                "(src/latentcgan/experiments/sample_exports.py): per test "
                "query and objective an MCAP file (exports/) and a Rerun recording "
                "(logs/rerun/export/)."
            ),
            "velocity_limit_rad_s": trajectory_params.velocity_limit,
            "acceleration_limit_rad_s2": trajectory_params.acceleration_limit,
            "sample_rate_hz": trajectory_params.sample_rate_hz,
            "trajectories": entries,
        },
    )
    ok = [e for e in entries if e["ok"]]
    return {
        "export/trajectories": len(entries),
        "export/exported": len(ok),
        "export/failed": len(entries) - len(ok),
        "export/cag_repaired": sum(
            bool(e["cag_repaired"]) and not started_over(e["plan_status"]) for e in ok
        ),
        "export/direct_restarts": sum(started_over(e["plan_status"]) for e in ok),
        "export/planning_ms_mean": 1e3 * float(np.mean(planning_s)) if planning_s else None,
        "export/toppra_ms_mean": 1e3 * float(np.mean(timing_s)) if timing_s else None,
        "export/duration_s_mean": float(np.mean([e["duration_s"] for e in ok])) if ok else None,
        "export/peak_velocity_fraction_max": max(
            (e["peak_velocity_fraction"] for e in ok), default=None
        ),
        "export/peak_acceleration_fraction_max": max(
            (e["peak_acceleration_fraction"] for e in ok), default=None
        ),
        "export/min_clearance_m": min((e["min_clearance_m"] for e in ok), default=None),
        "export/min_env_clearance_m": min((e["min_env_clearance_m"] for e in ok), default=None),
        "export/clearance_margin_m": trajectory_params.clearance,
        "export/peak_jerk_rad_s3_max": max((e["peak_jerk_rad_s3"] for e in ok), default=None),
        "export/peak_jerk_rad_s3_mean": (
            float(np.mean([e["peak_jerk_rad_s3"] for e in ok])) if ok else None
        ),
        "export/accel_sign_changes_per_s_mean": (
            float(np.mean([e["accel_sign_changes_per_s"] for e in ok])) if ok else None
        ),
    }
