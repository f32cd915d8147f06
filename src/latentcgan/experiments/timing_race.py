"""The timing race (paper §Comparison of the Planning Times, Table 3) and how cost grows.

Every method runs on the same test queries, in one process, on the same machine, side by side
(query by query, trial by trial), with the same collision checker (:meth:`Scene.collides`):

- **Ours w/o CAG, K = 1** (the paper's planner): E at start and goal, the straight latent line
  (``steps`` waypoints), G, and the collision check of the generated path. Success (paper):
  the path is collision-free (here: densely, no joint moving more than ``dense_max_step``
  between checked postures) and G(E(theta)) reproduces start and goal within
  ``success_threshold`` (flange, 5 cm).
- **Ours w/o CAG, K**: the same with ``candidates`` = K latent curves (the line + K - 1 Bézier
  curves, ``motion.planner.Planner``): one E call, one G call on all K x T codes, the cheap-first
  check (coarse waypoints of all, the rest with early exit, the dense check of those free at
  every waypoint), the shortest free one (joint space). Success: some candidate is densely free
  (and the reconstruction test above).
- **Ours**: that planner with the exact start and goal joined to the chosen path's ends; CAG
  (:func:`repair.cag_repair`: RRT-Connect per colliding stretch, widened windows, at last
  start -> goal directly; shortcut; dense verification) only when no candidate was free, from
  the one with the fewest colliding waypoints. Success: a densely collision-free path from the
  exact start to the exact goal within ``cag_timeout_s``.
- **Ours, K = 1**: the same with the straight line alone (the paper's "Ours", plus the fallback).
- **Ours (only CAG)**: "Ours" restricted to the queries where "Ours w/o CAG, K" failed (paper).
- **Joint-space curves, K** (baseline, w/o CAG): the same K curves with G = E = identity (the
  curves in scaled joint space) and the same check: does the learned space buy anything?
- **RRT**, **RRT-Connect**: :func:`repair.plan_ompl`, seeded per trial, ``timeout_s`` cap =
  failure; time = setup + solve + simplification (as MoveIt reports it).
- **RRT-Connect, solve only**: the same call without OMPL's simplification (its raw path).

"Ours" and "Ours, K = 1" answer with the ``plan`` section's repair policy and shortening
(``plan.repair``, ``plan.shorten``: what ``latentcgan plan`` does). What the user gets, beside
success and planning time: joint-space length (rad) of every path, and for the first
``time_trials`` trials of each (query, method) in :data:`TIMED_METHODS` the TOPP-RA duration
and peak jerk under the ``trajectory`` params (outside every clock; the race keeps no clearance
margin, so TOPP-RA's is 0 here too); the ratios of each to RRT-Connect's (medians).

Times are wall-clock (``time.perf_counter``) of the planner call alone: the depth image is
loaded, the scene moved to the condition and the networks' condition features computed (once
per condition, as a planner serving many queries in one scene does; their cost is reported
beside the table) before the clock starts. Path length = flange path length (m) along the
waypoints.

Difficulty of a query for the growth plot: RRT-Connect's median validity-check count over the
trials (how much collision checking a sampling planner needed there).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from latentcgan.config import PlanParams, TimingParams, TrajectoryParams
from latentcgan.hardware import resolve_device
from latentcgan.motion.planner import Planner
from latentcgan.motion.trajectory import TrajectoryError, smoothness, time_parameterise
from latentcgan.planning.repair import (
    flange_length,
    joint_length,
    plan_ompl,
    started_over,
    warm_up_ompl,
)
from latentcgan.recording.episodes import PATH, EpisodeLogger, RecordType
from latentcgan.world.queries import Queries
from latentcgan.world.scene import Condition, Scene

METHODS = (
    "ours_wo_cag_k1",
    "ours_wo_cag",
    "ours_only_cag",
    "ours_k1",
    "ours",
    "joint_curves",
    "rrt",
    "rrtconnect",
    "rrtconnect_solve",
)
#: Methods whose paths are whole motions (exact start to exact goal): TOPP-RA times them.
TIMED_METHODS = ("ours_k1", "ours", "rrt", "rrtconnect", "rrtconnect_solve")
METHOD_LABELS = {
    "ours_wo_cag_k1": "Ours w/o CAG, K = 1",
    "ours_wo_cag": "Ours w/o CAG",
    "ours_k1": "Ours, K = 1",
    "joint_curves": "Joint-space curves",
    "ours_only_cag": "Ours (only CAG)",
    "ours": "Ours",
    "rrt": "RRT",
    "rrtconnect": "RRT Connect",
    "rrtconnect_solve": "RRT Connect, solve only",
}
#: The paper's six start-goal pairs (its order) and region names as in ``regions.REGIONS``.
PAIRS = (
    ("left", "upper"),
    ("left", "bottom"),
    ("left", "right"),
    ("upper", "bottom"),
    ("upper", "right"),
    ("bottom", "right"),
)
#: Paper Table 3: pair -> method -> (success %, time mean, time sd (ms), length mean, sd (m)).
PAPER_TABLE3 = {
    ("left", "upper"): {
        "ours_wo_cag": (68.3, 5.95, 0.16, 1.48, 0.21),
        "ours_only_cag": (100.0, 114.35, 90.10, 1.73, 0.50),
        "ours": (100.0, 40.32, 71.02, 1.56, 0.34),
        "rrt": (100.0, 419.16, 1305.27, 2.03, 0.59),
        "rrtconnect": (100.0, 119.16, 2.54, 2.26, 0.88),
    },
    ("left", "bottom"): {
        "ours_wo_cag": (70.2, 5.95, 0.17, 1.91, 0.36),
        "ours_only_cag": (100.0, 6.02, 0.25, 1.97, 0.50),
        "ours": (100.0, 5.97, 0.20, 1.93, 0.40),
        "rrt": (100.0, 473.35, 1144.82, 2.77, 1.47),
        "rrtconnect": (100.0, 126.48, 7.71, 2.43, 0.97),
    },
    ("left", "right"): {
        "ours_wo_cag": (81.8, 5.94, 0.15, 3.00, 0.39),
        "ours_only_cag": (100.0, 35.53, 54.79, 2.78, 0.43),
        "ours": (100.0, 11.32, 24.94, 2.96, 0.40),
        "rrt": (100.0, 201.96, 254.73, 2.81, 0.80),
        "rrtconnect": (100.0, 125.20, 2.41, 3.14, 1.46),
    },
    ("upper", "bottom"): {
        "ours_wo_cag": (69.4, 5.95, 0.16, 1.11, 0.27),
        "ours_only_cag": (100.0, 89.17, 149.75, 1.42, 0.78),
        "ours": (100.0, 31.45, 90.07, 1.20, 0.50),
        "rrt": (98.4, 1264.04, 3315.85, 1.88, 1.05),
        "rrtconnect": (100.0, 128.10, 30.49, 2.03, 0.90),
    },
    ("upper", "right"): {
        "ours_wo_cag": (73.2, 5.94, 0.13, 1.64, 0.32),
        "ours_only_cag": (100.0, 76.23, 59.47, 1.37, 0.56),
        "ours": (100.0, 24.77, 43.44, 1.57, 0.41),
        "rrt": (100.0, 377.65, 651.56, 1.78, 0.69),
        "rrtconnect": (100.0, 118.71, 2.22, 1.93, 0.71),
    },
    ("bottom", "right"): {
        "ours_wo_cag": (66.3, 5.92, 0.12, 1.91, 0.48),
        "ours_only_cag": (100.0, 112.90, 274.59, 2.65, 1.19),
        "ours": (100.0, 42.02, 165.55, 2.16, 0.86),
        "rrt": (97.5, 854.78, 2119.77, 2.44, 1.51),
        "rrtconnect": (100.0, 136.42, 78.67, 2.16, 1.17),
    },
}
PAPER_OVERALL = {"ours": (27.67, 96.15), "rrtconnect": (126.79, 44.84)}
#: Our method -> the paper's row it compares with (None: the paper has no such row). The paper's
#: planner is the straight line, K = 1.
PAPER_METHOD = {
    "ours_wo_cag_k1": "ours_wo_cag",
    "ours_k1": "ours",
    "ours_wo_cag": None,
    "ours": None,
    "ours_only_cag": None,
    "joint_curves": None,
}


def _label(method: str, p: TimingParams) -> str:
    """Table label; the K-candidate methods name their K."""
    if method in ("ours_wo_cag", "ours", "ours_only_cag", "joint_curves"):
        return f"{METHOD_LABELS[method]}, K = {p.candidates}"
    return METHOD_LABELS[method]


def pair_of(start_region: str, goal_region: str) -> tuple[str, str] | None:
    """The paper's (unordered) pair of two region names, in its order; None if not a pair."""
    for pair in PAIRS:
        if {start_region, goal_region} == set(pair):
            return pair
    return None


def select_queries(queries: Queries, per_pair: int | None) -> np.ndarray:
    """Indices of the first ``per_pair`` test queries of each pair (grid order); all if None."""
    test = np.flatnonzero(queries.split == "test")
    chosen = []
    counts = dict.fromkeys(PAIRS, 0)
    for q in test:
        pair = pair_of(str(queries.start_region[q]), str(queries.goal_region[q]))
        if pair is not None and (per_pair is None or counts[pair] < per_pair):
            counts[pair] += 1
            chosen.append(q)
    return np.array(chosen, dtype=int)


@dataclass(frozen=True)
class Trial:
    """One method on one query in one trial."""

    method: str
    query: int
    trial: int
    success: bool
    time_s: float
    checks: int
    length: float | None  # flange path length (m) when a path exists
    path: np.ndarray | None
    detail: dict  # method-specific fields (timing breakdown, status, stretches, errors)


class LatentTimer:
    """Ours (K candidates, w/o and with CAG), Ours at K = 1, and the joint-space-curves baseline,
    all through :class:`motion.planner.Planner` with the race's checker and caps."""

    def __init__(
        self, model, params: TimingParams, scene: Scene, plan_params: PlanParams | None = None
    ):
        self.params = p = params
        plan = dataclasses.replace(  # repair policy and shortening from plan_params
            plan_params or PlanParams(),
            steps=p.steps,
            timeout_s=p.cag_timeout_s,
            seed=p.seed,
            candidates=p.candidates,
            candidate_seed=p.candidate_seed,
        )
        cag = {"resolution": p.resolution, "shortcut_margin": p.shortcut_margin, "range": p.range}
        self.ours = Planner(model, plan, scene, p.dense_max_step, cag)
        self.joint = Planner(None, plan, scene, p.dense_max_step, cag)

    def set_condition(self, depth: np.ndarray) -> float:
        """Condition features for the scene's current condition; their wall time (s)."""
        self.ours.set_condition(depth=depth)
        self.joint.set_condition(depth=depth)
        return self.ours.condition_s

    def without_cag(
        self, scene: Scene, start, goal, q: int, trial: int, method: str = "ours_wo_cag"
    ) -> Trial:
        p = self.params
        planner = self.joint if method == "joint_curves" else self.ours
        k = 1 if method == "ours_wo_cag_k1" else p.candidates
        prop = planner.propose(start, goal, candidates=k, need_path=False)
        path = prop.path
        flange = scene.flange_position(np.stack([start, goal, *prop.ends]))
        errors = np.linalg.norm(flange[2:] - flange[:2], axis=1)
        success = prop.free and bool((errors < p.success_threshold).all())
        sec = prop.seconds
        return Trial(
            method,
            q,
            trial,
            success,
            sec["encoder"] + sec["generator"] + sec["check"],
            prop.checks,
            flange_length(scene, path) if path is not None else None,
            path,
            {
                "encoder_s": sec["encoder"],
                "generator_s": sec["generator"],
                "check_s": sec["check"],
                "dense_free": prop.free,
                "candidate": prop.start_index,
                "candidates": k,
                "start_error": float(errors[0]),
                "goal_error": float(errors[1]),
            },
        )

    def with_cag(
        self, scene: Scene, start, goal, q: int, trial: int, method: str = "ours"
    ) -> Trial:
        p = self.params
        k = 1 if method == "ours_k1" else p.candidates
        r = self.ours.plan(
            start, goal, candidates=k, seed=p.seed + trial, timeout_s=p.cag_timeout_s
        )
        sec = r.seconds
        return Trial(
            method,
            q,
            trial,
            r.solved,
            sec["total"],
            r.checks,
            flange_length(scene, r.path) if r.solved else None,
            r.path,
            {
                "encoder_s": sec["encoder"],
                "generator_s": sec["generator"],
                "check_s": sec["check"],
                "cag_s": sec["cag"],
                "shorten_s": sec.get("shorten", 0.0),
                "cag_needed": r.repaired,  # CAG repaired it (or started over directly)
                "detour": r.detour,
                "candidate": r.candidate,
                "stretches": r.stretches,
                "status": r.status,
            },
        )


def ompl_trial(
    scene: Scene,
    planner: str,
    start,
    goal,
    q: int,
    trial: int,
    p: TimingParams,
    method: str | None = None,
    simplify: bool | None = None,
):
    """One RRT / RRT-Connect trial; the returned path is re-verified densely (outside the clock).
    ``simplify`` None: ``p.simplify``; ``method``: the row (default: ``planner``)."""
    r = plan_ompl(
        scene,
        start,
        goal,
        planner=planner,
        timeout_s=p.timeout_s,
        seed=p.seed + trial,
        range=p.range,
        resolution=p.resolution,
        simplify=p.simplify if simplify is None else simplify,
    )
    verified = r.solved and scene.path_is_free(r.path, p.dense_max_step)
    return Trial(
        method or planner,
        q,
        trial,
        bool(verified),
        r.time_s,
        r.checks,
        flange_length(scene, r.path) if r.solved else None,
        r.path,
        {"solve_s": r.solve_s, "status": r.status, "dense_verified": bool(verified)},
    )


def add_motion_figures(
    scene: Scene, trials: list[Trial], p: TimingParams, trajectory: TrajectoryParams
) -> None:
    """Outside every clock: the joint-space length of each successful trial's path and, for its
    first ``p.time_trials`` trials in :data:`TIMED_METHODS`, the TOPP-RA duration and peak jerk
    (``trajectory`` params, clearance 0: the race's checker keeps no margin); into ``detail``."""
    params = dataclasses.replace(trajectory, clearance=0.0)
    for t in trials:
        if not t.success or t.path is None:
            continue
        t.detail["joint_length_rad"] = joint_length(t.path)
        if t.method not in TIMED_METHODS or t.trial >= p.time_trials:
            continue
        t0 = time.perf_counter()
        try:
            traj = time_parameterise(scene, t.path, params)
        except TrajectoryError as exc:
            t.detail["timing_error"] = str(exc)
            continue
        t.detail["duration_s"] = traj.duration
        t.detail["peak_jerk_rad_s3"] = smoothness(traj)["peak_jerk_rad_s3"]
        t.detail["toppra_s"] = time.perf_counter() - t0


def run_timing(
    model,
    scene: Scene,
    queries: Queries,
    depth: np.ndarray,
    rows: np.ndarray,
    p: TimingParams,
    plan_params: PlanParams | None = None,
    trajectory: TrajectoryParams | None = None,
) -> tuple[list[Trial], list[float]]:
    """Every method on every selected query, trial by trial, interleaved (same load for all).

    ``plan_params``: the planner's repair policy and shortening (default ``PlanParams()``);
    ``trajectory``: TOPP-RA's params for the motion figures (:func:`add_motion_figures`).
    Returns the trials and the wall times (s) of the condition features, one per condition.
    """
    device = resolve_device(p.device, "timing.device")
    for net in (model.generator, model.encoder, model.discriminator):
        net.to(device)
    timer = LatentTimer(model, p, scene, plan_params)
    trajectory = trajectory or TrajectoryParams()
    trials: list[Trial] = []
    features_s: list[float] = []
    # warm-up outside the record: first torch calls and OMPL's import are slow
    warm_up_ompl()
    if len(rows):
        q = int(rows[0])
        scene.set_condition(Condition(*map(float, queries.condition[q])))
        timer.set_condition(depth[queries.condition_index[q]])
        timer.ours.propose(queries.start[q], queries.goal[q])
    current = None
    for q in map(int, rows):
        scene.set_condition(Condition(*map(float, queries.condition[q])))
        if queries.condition_index[q] != current:
            current = queries.condition_index[q]
            features_s.append(timer.set_condition(depth[current]))
        start, goal = queries.start[q], queries.goal[q]
        first = len(trials)
        for k in range(p.trials):
            trials.append(timer.without_cag(scene, start, goal, q, k, "ours_wo_cag_k1"))
            trials.append(timer.without_cag(scene, start, goal, q, k, "ours_wo_cag"))
            trials.append(timer.with_cag(scene, start, goal, q, k, "ours_k1"))
            trials.append(timer.with_cag(scene, start, goal, q, k))
            trials.append(timer.without_cag(scene, start, goal, q, k, "joint_curves"))
            trials.append(ompl_trial(scene, "rrtconnect", start, goal, q, k, p))
            if p.rrt_trials is None or k < p.rrt_trials:  # the slow baseline: maybe fewer
                trials.append(ompl_trial(scene, "rrt", start, goal, q, k, p))
            trials.append(
                ompl_trial(scene, "rrtconnect", start, goal, q, k, p, "rrtconnect_solve", False)
            )
        add_motion_figures(scene, trials[first:], p, trajectory)  # at this query's condition
    return trials, features_s


def _stats(x) -> dict:
    x = np.asarray(x, dtype=float)
    if not len(x):
        return {"mean": None, "sd": None, "median": None, "n": 0}
    return {
        "mean": float(x.mean()),
        "sd": float(x.std(ddof=1)) if len(x) > 1 else 0.0,
        "median": float(np.median(x)),
        "n": int(len(x)),
    }


def _ratio(blocks: dict) -> float | None:
    """Median time of Ours / median of RRT-Connect (successful trials), None without both."""
    a, b = blocks["ours"]["time_ms"]["median"], blocks["rrtconnect"]["time_ms"]["median"]
    return a / b if a is not None and b else None


#: What the user gets, per method: (metrics block key, statistic) of each figure.
USER_FIGURES = {
    "time_median": ("time_ms", "median"),
    "time_mean": ("time_ms", "mean"),
    "flange_length_median": ("length_m", "median"),
    "joint_length_median": ("joint_length_rad", "median"),
    "duration_median": ("duration_s", "median"),
    "peak_jerk_median": ("peak_jerk_rad_s3", "median"),
}


def ratios_to_rrtconnect(blocks: dict) -> dict:
    """Method -> figure -> the method's figure / RRT-Connect's (None without both), and the
    success rates' ratio."""
    ref = blocks["rrtconnect"]
    out = {}
    for m, b in blocks.items():
        row = {}
        for name, (key, stat) in USER_FIGURES.items():
            a, r = b[key][stat], ref[key][stat]
            row[name] = a / r if a is not None and r else None
        a, r = b["success_rate"], ref["success_rate"]
        row["success"] = a / r if a is not None and r else None
        out[m] = row
    return out


def condition_feature_stats(seconds: list[float]) -> dict:
    """mean / sd / median (ms) of the per-condition feature computations."""
    return _stats([1e3 * x for x in seconds])


def summarize(trials: list[Trial], queries: Queries, p: TimingParams) -> dict:
    """Per pair and overall: success %, time (ms) over successful trials, length (m)."""
    wo = {(t.query, t.trial): t for t in trials if t.method == "ours_wo_cag"}
    rows: list[tuple[str, Trial]] = []
    for t in trials:
        rows.append((t.method, t))
        if t.method == "ours" and not wo[(t.query, t.trial)].success:
            rows.append(("ours_only_cag", t))

    def block(items: list[Trial]) -> dict:
        ok = [t for t in items if t.success]
        return {
            "trials": len(items),
            "success_rate": 100.0 * len(ok) / len(items) if items else None,
            "time_ms": _stats([1e3 * t.time_s for t in ok]),
            "time_ms_all": _stats([1e3 * t.time_s for t in items]),
            "length_m": _stats([t.length for t in ok]),
            "checks": _stats([t.checks for t in items]),
            "solve_only_ms": _stats(
                [1e3 * t.detail["solve_s"] for t in ok if "solve_s" in t.detail]
            ),
            "joint_length_rad": _stats(
                [t.detail["joint_length_rad"] for t in ok if "joint_length_rad" in t.detail]
            ),
            "duration_s": _stats([t.detail["duration_s"] for t in ok if "duration_s" in t.detail]),
            "peak_jerk_rad_s3": _stats(
                [t.detail["peak_jerk_rad_s3"] for t in ok if "peak_jerk_rad_s3" in t.detail]
            ),
            "timing_failures": int(sum("timing_error" in t.detail for t in ok)),
        }

    out: dict = {"pairs": {}, "overall": {}}
    for pair in PAIRS:
        name = f"{pair[0]}-{pair[1]}"
        mine = [
            (m, t)
            for m, t in rows
            if pair_of(str(queries.start_region[t.query]), str(queries.goal_region[t.query]))
            == pair
        ]
        out["pairs"][name] = {m: block([t for mm, t in mine if mm == m]) for m in METHODS}
        out["pairs"][name]["queries"] = len({t.query for _, t in mine})
        out["pairs"][name]["ours_over_rrtconnect_median"] = _ratio(out["pairs"][name])
    out["overall"] = {m: block([t for mm, t in rows if mm == m]) for m in METHODS}
    wo_ok = [t for t in wo.values() if t.success]
    out["breakdown_ms"] = {
        k: _stats([1e3 * t.detail[k] for t in wo.values()])
        for k in ("encoder_s", "generator_s", "check_s")
    }
    out["breakdown_ms"]["success_only_total"] = _stats([1e3 * t.time_s for t in wo_ok])
    k1 = [t for t in trials if t.method == "ours_wo_cag_k1"]
    out["breakdown_k1_ms"] = {
        k: _stats([1e3 * t.detail[k] for t in k1]) for k in ("encoder_s", "generator_s", "check_s")
    }
    out["candidates"] = p.candidates
    ours = [t for t in trials if t.method == "ours"]
    out["cag"] = {
        "needed": int(sum(t.detail["cag_needed"] for t in ours)),
        "trials": len(ours),
        "failed": int(sum(not t.success for t in ours)),
        "statuses": sorted({t.detail["status"] for t in ours if not t.success}),
        "direct_fallbacks": int(
            sum(started_over(t.detail["status"]) and not t.detail.get("detour") for t in ours)
        ),
        "detour_restarts": int(sum(t.detail.get("detour") == "restarted" for t in ours)),
        "detours_kept": int(sum(t.detail.get("detour") == "kept" for t in ours)),
    }
    # CAG against RRT-Connect on the same query, trial (seed) and cap
    rrtc = {(t.query, t.trial): t.success for t in trials if t.method == "rrtconnect"}
    for key, method in (("cag_vs_rrtconnect", "ours"), ("cag_vs_rrtconnect_k1", "ours_k1")):
        mine = [t for t in trials if t.method == method]
        out[key] = {
            "ours_failed_rrtconnect_solved": int(
                sum(not t.success and rrtc.get((t.query, t.trial), False) for t in mine)
            ),
            "ours_solved_rrtconnect_failed": int(
                sum(t.success and not rrtc.get((t.query, t.trial), True) for t in mine)
            ),
            "direct_fallbacks": int(
                sum(
                    started_over(t.detail["status"]) and not t.detail.get("detour") for t in mine
                )  # fmt: skip
            ),
            "failed": int(sum(not t.success for t in mine)),
        }
    for planner in ("rrt", "rrtconnect"):
        mine = [t for t in trials if t.method == planner]
        # OMPL reports a run out of time as "Timeout" or, with a partial tree, "Approximate
        # solution"; both are failures here
        out[f"{planner}_timeouts"] = int(sum(t.path is None for t in mine))
        out[f"{planner}_unverified"] = int(
            sum(t.path is not None and not t.detail["dense_verified"] for t in mine)
        )
    out["ours_over_rrtconnect_median"] = _ratio(out["overall"])
    out["ratios_to_rrtconnect"] = ratios_to_rrtconnect(out["overall"])
    toppra = [t.detail["toppra_s"] for t in trials if "toppra_s" in t.detail]
    out["toppra_s_total"] = float(np.sum(toppra))
    out["timed_per_query_method"] = p.time_trials
    out["queries"] = len({t.query for t in trials})
    out["trials_per_query"] = p.trials
    return out


def difficulty(trials: list[Trial]) -> dict[int, float]:
    """Query -> RRT-Connect's median validity-check count over its trials."""
    counts: dict[int, list[int]] = {}
    for t in trials:
        if t.method == "rrtconnect":
            counts.setdefault(t.query, []).append(t.checks)
    return {q: float(np.median(c)) for q, c in counts.items()}


def growth_rows(trials: list[Trial]) -> list[dict]:
    """Rows (query, difficulty, method, median time ms) for the growth plot and its DVC plot."""
    diff = difficulty(trials)
    per: dict[tuple[int, str], list[float]] = {}
    for t in trials:
        if t.method in ("ours_wo_cag", "ours", "rrt", "rrtconnect"):
            per.setdefault((t.query, t.method), []).append(1e3 * t.time_s)
    return [
        {
            "query": q,
            "difficulty_checks": diff[q],
            "method": m,
            "time_ms": float(np.median(v)),
        }
        for (q, m), v in sorted(per.items())
        if q in diff
    ]


def growth_slopes(rows: list[dict]) -> dict[str, float | None]:
    """Per method: slope of log10(time) against log10(difficulty) (0 = flat, 1 = linear)."""
    out = {}
    for m in ("ours_wo_cag", "ours", "rrt", "rrtconnect"):
        pts = [(r["difficulty_checks"], r["time_ms"]) for r in rows if r["method"] == m]
        if len(pts) < 3:
            out[m] = None
            continue
        x, y = np.log10(np.array(pts)).T
        out[m] = float(np.polyfit(x, y, 1)[0]) if np.ptp(x) > 0 else None
    return out


def plot_growth(path, rows: list[dict], machine: str) -> None:
    """PNG: planning time of each method against the query's difficulty (log-log)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from latentcgan.files import save_png

    fig, ax = plt.subplots(figsize=(7, 4.5))
    slopes = growth_slopes(rows)
    for m, marker in (("ours_wo_cag", "o"), ("ours", "s"), ("rrtconnect", "^"), ("rrt", "v")):
        pts = np.array([(r["difficulty_checks"], r["time_ms"]) for r in rows if r["method"] == m])
        if not len(pts):
            continue
        slope = slopes[m]
        label = METHOD_LABELS[m] + (f" (slope {slope:.2f})" if slope is not None else "")
        ax.scatter(pts[:, 0], pts[:, 1], s=14, marker=marker, label=label, alpha=0.7)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("query difficulty: RRT-Connect's median validity checks")
    ax.set_ylabel("planning time (ms, median of trials)")
    ax.set_title("How planning cost grows with the query's difficulty", fontsize=10)
    ax.legend(fontsize=8)
    fig.text(0.01, 0.01, machine, fontsize=6)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    save_png(fig, path)


def _cell_time(b: dict) -> str:
    s = b["time_ms"]
    if s["mean"] is None:
        return "–"
    return f"{s['mean']:.2f} ± {s['sd']:.2f} (med {s['median']:.2f})"


def _cell_len(b: dict) -> str:
    s = b["length_m"]
    return "–" if s["mean"] is None else f"{s['mean']:.2f} ± {s['sd']:.2f}"


def _num(x, fmt: str) -> str:
    return "–" if x is None else format(x, fmt)


def user_figures_markdown(metrics: dict, p: TimingParams) -> list[str]:
    """Table 3's "what the user gets" section: per method the success rate, planning time,
    path lengths, TOPP-RA duration and peak jerk (medians), each beside its ratio to
    RRT-Connect's."""
    ratios = metrics["ratios_to_rrtconnect"]
    lines = [
        "",
        "## What the user gets (overall)",
        "",
        "Medians over the successful trials (time also its mean); in brackets the ratio to "
        "RRT-Connect's (simplified, as MoveIt gives it). Joint-space length = the sum of the "
        "path's segment norms (rad). Duration and peak jerk: TOPP-RA under the `trajectory` "
        f"params (no clearance margin, as the race's checker), for the first {p.time_trials} "
        "trial(s) of every query and method that gives a whole motion (the rows without CAG "
        "give none); outside every clock.",
        "",
        "| Method | Success (%) | Time median (ms) | Time mean (ms) | Flange length (m) | "
        "Joint length (rad) | Duration (s) | Peak jerk (rad/s³) | timing failures |",
        "|---|---|---|---|---|---|---|---|---|",
    ]

    def cell(b, r, key, stat, ratio, fmt):
        v = b[key][stat]
        return "–" if v is None else f"{format(v, fmt)} ({_num(r[ratio], '.2f')})"

    for m in METHODS:
        b, r = metrics["overall"][m], ratios[m]
        sr = "–" if b["success_rate"] is None else f"{b['success_rate']:.1f}"
        lines.append(
            f"| {_label(m, p)} | {sr} | {cell(b, r, 'time_ms', 'median', 'time_median', '.1f')} | "
            f"{cell(b, r, 'time_ms', 'mean', 'time_mean', '.1f')} | "
            f"{cell(b, r, 'length_m', 'median', 'flange_length_median', '.2f')} | "
            f"{cell(b, r, 'joint_length_rad', 'median', 'joint_length_median', '.2f')} | "
            f"{cell(b, r, 'duration_s', 'median', 'duration_median', '.2f')} | "
            f"{cell(b, r, 'peak_jerk_rad_s3', 'median', 'peak_jerk_median', '.0f')} | "
            f"{b['timing_failures']} |"
        )
    return lines


def table3_markdown(metrics: dict, p: TimingParams, machine: str) -> str:
    """reports/table3.md: ours beside the paper's figures, per pair and overall."""
    lines = [
        "# Table 3 — success rate and planning time",
        "",
        f"Machine: {machine}; networks on {metrics.get('device', 'cpu')}. All methods in one "
        "process, query by query and trial by trial "
        f"({metrics['queries']} test queries, {p.trials} trials each"
        + (
            f", the first {p.queries_per_pair} test queries of each start-goal pair in grid order"
            if p.queries_per_pair is not None
            else ", every test query"
        )
        + f"). RRT / RRT-Connect capped at {p.timeout_s:g} s (paper: 60 s), CAG at "
        f"{p.cag_timeout_s:g} s; beyond the cap a failure. Times are means ± sd (median) over "
        "the successful trials."
        + (
            f" RRT (the slowest row) ran on the first {p.rrt_trials} trial(s) of each query "
            "only, to keep the stage's time."
            if p.rrt_trials is not None and p.rrt_trials < p.trials
            else ""
        ),
        "",
        "What each time includes: **Ours w/o CAG, K = 1** = encoder at start and goal + "
        f"generator on the {p.steps}-waypoint latent line + collision check of the path (coarse "
        f"waypoints, the rest, then densely at step {p.dense_max_step:g} rad), torch on CPU. "
        f"**Ours w/o CAG, K = {p.candidates}** = one encoder call, one generator call on "
        f"{p.candidates} candidate curves (the line + {p.candidates - 1} quadratic Bézier curves "
        "through seeded control points in the latent cube), the same check cheapest first "
        "(coarse waypoints of all, the rest with an early exit, dense for those free at every "
        "waypoint), the shortest free one in joint space. **Ours** = that + the seams to the "
        "exact start and goal, and CAG only when no candidate is free (dense check, RRT-Connect "
        "per colliding stretch, widened windows, at last start -> goal directly; shortcut; dense "
        "verification). **Joint-space curves** = the same curves and check with G = E = "
        "identity (scaled joints). The networks' condition features are computed once per "
        "condition, before the clock. **RRT / RRT-Connect** = OMPL setup + solve + "
        + ("simplification" if p.simplify else "no simplification")
        + f", motions checked with no joint moving more than {p.resolution:g} rad between "
        "checked postures (the dense-check rule), range "
        + ("OMPL default (2.72 rad)" if p.range is None else f"{p.range:g} rad")
        + ". The paper's times (RTX 3070, MoveIt's Python interface) exclude a ~10 ms GPU "
        "transfer.",
        "",
        "| Start-Goal | Method | Success (%) | Time (ms) | Length (m) | paper success | "
        "paper time (ms) | paper length (m) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for pair in PAIRS:
        name = f"{pair[0]}-{pair[1]}"
        blk = metrics["pairs"][name]
        label = f"{pair[0].capitalize()}-{pair[1].capitalize()} ({blk['queries']} q)"
        for m in METHODS:
            b = blk[m]
            paper = PAPER_TABLE3[pair].get(PAPER_METHOD.get(m, m))
            if paper is None:
                ptxt = "– | – | –"
            else:
                ps, pt, psd, pl, plsd = paper
                ptxt = f"{ps:.1f} | {pt:.2f} ± {psd:.2f} | {pl:.2f} ± {plsd:.2f}"
            sr = "–" if b["success_rate"] is None else f"{b['success_rate']:.1f}"
            lines.append(
                f"| {label} | {_label(m, p)} | {sr} ({b['trials']}) | {_cell_time(b)} | "
                f"{_cell_len(b)} | {ptxt} |"
            )
            label = ""
    lines += ["", "## Overall", "", "| Method | Success (%) | Time (ms) | Length (m) | paper |"]
    lines.append("|---|---|---|---|---|")
    for m in METHODS:
        b = metrics["overall"][m]
        paper = PAPER_OVERALL.get(PAPER_METHOD.get(m, m))
        ptxt = f"{paper[0]:.2f} ± {paper[1]:.2f} ms" if paper else "–"
        sr = "–" if b["success_rate"] is None else f"{b['success_rate']:.1f}"
        lines.append(
            f"| {_label(m, p)} | {sr} ({b['trials']}) | {_cell_time(b)} | {_cell_len(b)} | {ptxt} |"
        )
    lines += user_figures_markdown(metrics, p)
    ratio = metrics["ours_over_rrtconnect_median"]

    def breakdown(bd: dict) -> str:
        return (
            f"encoder {bd['encoder_s']['mean']:.2f} ± {bd['encoder_s']['sd']:.2f}, generator "
            f"{bd['generator_s']['mean']:.2f} ± {bd['generator_s']['sd']:.2f}, check "
            f"{bd['check_s']['mean']:.2f} ± {bd['check_s']['sd']:.2f}"
        )

    feats = metrics.get("condition_features_ms", {})
    vs, vs1 = metrics["cag_vs_rrtconnect"], metrics["cag_vs_rrtconnect_k1"]
    lines += [
        "",
        "Ours w/o CAG broken down (ms, mean ± sd over all trials): K = 1: "
        + breakdown(metrics["breakdown_k1_ms"])
        + f"; K = {p.candidates}: "
        + breakdown(metrics["breakdown_ms"])
        + "."
        + (
            f" Condition features of E and G, once per condition (not in the times above): "
            f"{feats['mean']:.2f} ± {feats['sd']:.2f} ms over {feats['n']} conditions."
            if feats.get("n")
            else ""
        ),
        "",
        "Median time of Ours / median of RRT-Connect per start-goal pair: "
        + ", ".join(
            f"{name} "
            + (
                "–"
                if blk["ours_over_rrtconnect_median"] is None
                else f"{blk['ours_over_rrtconnect_median']:.2f}"
            )
            for name, blk in metrics["pairs"].items()
        )
        + ".",
        "",
        "CAG against RRT-Connect on the same query, seed and cap: "
        + "; ".join(
            f"{label} failed where RRT-Connect succeeded in "
            f"{v['ours_failed_rrtconnect_solved']} trials, succeeded where it failed in "
            f"{v['ours_solved_rrtconnect_failed']}, fell back to a direct start -> goal "
            f"RRT-Connect in {v['direct_fallbacks']}"
            for label, v in ((f"Ours, K = {p.candidates}", vs), ("Ours, K = 1", vs1))
        )
        + ".",
        "",
        f"CAG needed in {metrics['cag']['needed']} of {metrics['cag']['trials']} trials, failed "
        f"in {metrics['cag']['failed']}"
        + (
            f"; a detour (plan.detour_restart) raced against a direct RRT-Connect in "
            f"{metrics['cag']['detour_restarts'] + metrics['cag']['detours_kept']} trials, "
            f"RRT-Connect's path taken in {metrics['cag']['detour_restarts']}"
            if metrics["cag"].get("detour_restarts", 0) + metrics["cag"].get("detours_kept", 0)
            else ""
        )
        + (f" ({', '.join(metrics['cag']['statuses'])})" if metrics["cag"]["statuses"] else "")
        + f". Unsolved within the cap (timeouts): RRT {metrics['rrt_timeouts']}, RRT-Connect "
        f"{metrics['rrtconnect_timeouts']}; solved but failing the dense re-check: RRT "
        f"{metrics['rrt_unverified']}, RRT-Connect {metrics['rrtconnect_unverified']}.",
        "",
        "OMPL solve alone, without setup and simplification (median ms over successful trials): "
        + ", ".join(
            f"{METHOD_LABELS[m]} {metrics['overall'][m]['solve_only_ms']['median']:.2f}"
            for m in ("rrt", "rrtconnect")
            if metrics["overall"][m]["solve_only_ms"]["median"] is not None
        )
        + ". CAG plans each stretch without OMPL's simplification and shortcuts the window.",
        "",
        "Median time of Ours / median of RRT-Connect: "
        + ("–" if ratio is None else f"{ratio:.2f}")
        + " (paper: 27.67 / 126.79 = 0.22 on means).",
        "",
        "Growth with difficulty: `reports/figures/timing_growth.png` (slopes of log time against "
        "log RRT-Connect checks: "
        + ", ".join(
            f"{METHOD_LABELS[m]} {s:.2f}"
            for m, s in metrics["growth_slopes"].items()
            if s is not None
        )
        + ").",
    ]
    return "\n".join(lines) + "\n"


EPISODE_TYPES = (
    RecordType(
        "/timing/trial",
        "latentcgan.timing.Trial",
        {
            "description": "One method on one test query in one trial: verdict, wall time, "
            "validity checks, flange path length, the path, and method-specific details.",
            "properties": {
                "episode": {"type": "integer"},
                "method": {"enum": list(METHODS)},
                "query": {"type": "integer", "description": "row in data/queries.npz"},
                "condition_index": {"type": "integer"},
                "pair": {"type": "string"},
                "trial": {"type": "integer"},
                "success": {"type": "boolean"},
                "time_ms": {"type": "number"},
                "checks": {"type": "integer"},
                "length_m": {"type": ["number", "null"]},
                "joint_path": {**PATH, "description": "radians; empty when none"},
                "detail": {"type": "object"},
            },
        },
    ),
)


def log_trials(path, trials: list[Trial], queries: Queries, metadata: dict) -> int:
    """Every trial of every method as one episode of ``logs/episodes/timing.mcap``."""
    with EpisodeLogger(path, EPISODE_TYPES, metadata) as log:
        for n, t in enumerate(trials):
            pair = pair_of(str(queries.start_region[t.query]), str(queries.goal_region[t.query]))
            log.log(
                "/timing/trial",
                n,
                {
                    "method": t.method,
                    "query": t.query,
                    "condition_index": int(queries.condition_index[t.query]),
                    "pair": "-".join(pair) if pair else "",
                    "trial": t.trial,
                    "success": t.success,
                    "time_ms": 1e3 * t.time_s,
                    "checks": t.checks,
                    "length_m": t.length,
                    "joint_path": t.path if t.path is not None else [],
                    "detail": t.detail,
                },
            )
    return len(trials)
