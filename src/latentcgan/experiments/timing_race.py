"""The timing race (paper §Comparison of the Planning Times, Table 3) and how cost grows.

Every method runs on the same test queries, in one process, on the same machine, side by side
(query by query, trial by trial), with the same collision checker (:meth:`Scene.collides`):

- **Ours w/o CAG**: E at start and goal, the straight latent line (``steps`` waypoints), G, and
  the dense collision check of the generated path. Success (paper): the path is collision-free
  (here: densely, no joint moving more than ``dense_max_step`` between checked postures) and
  G(E(theta)) reproduces start and goal within ``success_threshold`` (flange, 5 cm).
- **Ours**: the same line with the exact start and goal joined to its ends, then CAG
  (:func:`repair.cag_repair`: dense check, RRT-Connect per colliding stretch, shortcut, dense
  verification). Success: a densely collision-free path from the exact start to the exact goal
  within ``cag_timeout_s``. Time = E + G + CAG (its dense check included).
- **Ours (only CAG)**: "Ours" restricted to the queries where "Ours w/o CAG" failed (paper).
- **RRT**, **RRT-Connect**: :func:`repair.plan_ompl`, seeded per trial, ``timeout_s`` cap =
  failure; time = setup + solve + simplification (as MoveIt reports it).

Times are wall-clock (``time.perf_counter``) of the planner call alone: the depth image is
loaded and the scene moved to the condition before the clock starts; the networks' condition
features are computed inside the clock (they depend on the query's image). Path length = flange
path length (m) along the waypoints.

Difficulty of a query for the growth plot: RRT-Connect's median validity-check count over the
trials (how much collision checking a sampling planner needed there).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch

from latentcgan.config import TimingParams
from latentcgan.hardware import resolve_device
from latentcgan.planning.latent import (
    condition_gates,
    encode_postures,
    generate_paths,
    joint_array,
    latent_line,
)
from latentcgan.planning.repair import cag_repair, plan_ompl, segment_collisions
from latentcgan.recording.episodes import PATH, EpisodeLogger, RecordType
from latentcgan.world.queries import Queries
from latentcgan.world.scene import Condition, Scene

METHODS = ("ours_wo_cag", "ours_only_cag", "ours", "rrt", "rrtconnect")
METHOD_LABELS = {
    "ours_wo_cag": "Ours w/o CAG",
    "ours_only_cag": "Ours (only CAG)",
    "ours": "Ours",
    "rrt": "RRT",
    "rrtconnect": "RRT Connect",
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


def flange_length(scene: Scene, path: np.ndarray) -> float:
    """Flange path length (m) along the waypoints of a joint path."""
    p = scene.flange_position(np.atleast_2d(path))
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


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
    """Ours: encoder + generator + dense check (w/o CAG), and with CAG, timed per query."""

    def __init__(self, model, params: TimingParams):
        self.model = model
        self.params = params

    def line(self, depth: np.ndarray, start: np.ndarray, goal: np.ndarray):
        """Joint path G(line) (T, 6) and the time of encoder and generator (s, s)."""
        index = torch.zeros(1, dtype=torch.long)
        t0 = time.perf_counter()
        e_gates = condition_gates(self.model.encoder, depth)
        z = encode_postures(self.model.encoder, np.stack([start, goal]), e_gates, index.repeat(2))
        z = z.clamp(0.0, 1.0)
        if z.is_cuda:
            torch.cuda.synchronize()  # the clock must see the GPU's work, not its queueing
        t1 = time.perf_counter()
        g_gates = condition_gates(self.model.generator, depth)
        with torch.no_grad():
            theta = generate_paths(
                self.model.generator, latent_line(z[:1], z[1:], self.params.steps), g_gates, index
            )[0]
        path = joint_array(theta)
        t2 = time.perf_counter()
        return path, t1 - t0, t2 - t1

    def without_cag(self, scene: Scene, depth, start, goal, q: int, trial: int) -> Trial:
        p = self.params
        path, t_enc, t_gen = self.line(depth, start, goal)
        t0 = time.perf_counter()
        _, segment, checks = segment_collisions(scene, path, p.dense_max_step)
        t_check = time.perf_counter() - t0
        free = not segment.any()
        flange = scene.flange_position(np.stack([start, goal, path[0], path[-1]]))
        errors = np.linalg.norm(flange[2:] - flange[:2], axis=1)
        success = free and bool((errors < p.success_threshold).all())
        return Trial(
            "ours_wo_cag",
            q,
            trial,
            success,
            t_enc + t_gen + t_check,
            checks,
            flange_length(scene, path),
            path,
            {
                "encoder_s": t_enc,
                "generator_s": t_gen,
                "check_s": t_check,
                "dense_free": free,
                "start_error": float(errors[0]),
                "goal_error": float(errors[1]),
            },
        )

    def with_cag(self, scene: Scene, depth, start, goal, q: int, trial: int) -> Trial:
        p = self.params
        path, t_enc, t_gen = self.line(depth, start, goal)
        cag = cag_repair(
            scene,
            path,
            start=start,
            goal=goal,
            timeout_s=p.cag_timeout_s,
            seed=p.seed + trial,
            max_step=p.dense_max_step,
            resolution=p.resolution,
            shortcut_margin=p.shortcut_margin,
            range=p.range,
        )
        return Trial(
            "ours",
            q,
            trial,
            cag.solved,
            t_enc + t_gen + cag.time_s,
            cag.checks,
            flange_length(scene, cag.path) if cag.solved else None,
            cag.path,
            {
                "encoder_s": t_enc,
                "generator_s": t_gen,
                "cag_s": cag.time_s,
                "cag_needed": cag.needed,
                "stretches": cag.stretches,
                "status": cag.status,
            },
        )


def ompl_trial(scene: Scene, planner: str, start, goal, q: int, trial: int, p: TimingParams):
    """One RRT / RRT-Connect trial; the returned path is re-verified densely (outside the clock)."""
    r = plan_ompl(
        scene,
        start,
        goal,
        planner=planner,
        timeout_s=p.timeout_s,
        seed=p.seed + trial,
        range=p.range,
        resolution=p.resolution,
        simplify=p.simplify,
    )
    verified = r.solved and scene.path_is_free(r.path, p.dense_max_step)
    return Trial(
        planner,
        q,
        trial,
        bool(verified),
        r.time_s,
        r.checks,
        flange_length(scene, r.path) if r.solved else None,
        r.path,
        {"solve_s": r.solve_s, "status": r.status, "dense_verified": bool(verified)},
    )


def run_timing(
    model, scene: Scene, queries: Queries, depth: np.ndarray, rows: np.ndarray, p: TimingParams
) -> list[Trial]:
    """Every method on every selected query, trial by trial, interleaved (same load for all)."""
    device = resolve_device(p.device, "timing.device")
    for net in (model.generator, model.encoder, model.discriminator):
        net.to(device)
    timer = LatentTimer(model, p)
    trials: list[Trial] = []
    # warm-up outside the record: first torch calls and OMPL's import are slow
    if len(rows):
        q = int(rows[0])
        scene.set_condition(Condition(*map(float, queries.condition[q])))
        timer.line(depth[queries.condition_index[q]], queries.start[q], queries.goal[q])
    for q in map(int, rows):
        scene.set_condition(Condition(*map(float, queries.condition[q])))
        image = depth[queries.condition_index[q]]
        start, goal = queries.start[q], queries.goal[q]
        for k in range(p.trials):
            trials.append(timer.without_cag(scene, image, start, goal, q, k))
            trials.append(timer.with_cag(scene, image, start, goal, q, k))
            trials.append(ompl_trial(scene, "rrtconnect", start, goal, q, k, p))
            trials.append(ompl_trial(scene, "rrt", start, goal, q, k, p))
    return trials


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
    out["overall"] = {m: block([t for mm, t in rows if mm == m]) for m in METHODS}
    wo_ok = [t for t in wo.values() if t.success]
    out["breakdown_ms"] = {
        k: _stats([1e3 * t.detail[k] for t in wo.values()])
        for k in ("encoder_s", "generator_s", "check_s")
    }
    out["breakdown_ms"]["success_only_total"] = _stats([1e3 * t.time_s for t in wo_ok])
    ours = [t for t in trials if t.method == "ours"]
    out["cag"] = {
        "needed": int(sum(t.detail["cag_needed"] for t in ours)),
        "trials": len(ours),
        "failed": int(sum(not t.success for t in ours)),
        "statuses": sorted({t.detail["status"] for t in ours if not t.success}),
    }
    for planner in ("rrt", "rrtconnect"):
        mine = [t for t in trials if t.method == planner]
        # OMPL reports a run out of time as "Timeout" or, with a partial tree, "Approximate
        # solution"; both are failures here
        out[f"{planner}_timeouts"] = int(sum(t.path is None for t in mine))
        out[f"{planner}_unverified"] = int(
            sum(t.path is not None and not t.detail["dense_verified"] for t in mine)
        )
    ratio = (
        out["overall"]["ours"]["time_ms"]["median"],
        out["overall"]["rrtconnect"]["time_ms"]["median"],
    )
    out["ours_over_rrtconnect_median"] = ratio[0] / ratio[1] if None not in ratio else None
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
        "the successful trials.",
        "",
        "What each time includes: **Ours w/o CAG** = encoder at start and goal + generator on "
        f"the {p.steps}-waypoint latent line + dense collision check of the path (step "
        f"{p.dense_max_step:g} rad), torch on CPU. **Ours** = encoder + generator + CAG (dense "
        "check, RRT-Connect per colliding stretch, shortcut, dense verification). **RRT / "
        "RRT-Connect** = OMPL setup + solve + "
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
            ps, pt, psd, pl, plsd = PAPER_TABLE3[pair][m]
            sr = "–" if b["success_rate"] is None else f"{b['success_rate']:.1f}"
            lines.append(
                f"| {label} | {METHOD_LABELS[m]} | {sr} ({b['trials']}) | {_cell_time(b)} | "
                f"{_cell_len(b)} | {ps:.1f} | {pt:.2f} ± {psd:.2f} | {pl:.2f} ± {plsd:.2f} |"
            )
            label = ""
    lines += ["", "## Overall", "", "| Method | Success (%) | Time (ms) | Length (m) | paper |"]
    lines.append("|---|---|---|---|---|")
    for m in METHODS:
        b = metrics["overall"][m]
        paper = PAPER_OVERALL.get(m)
        ptxt = f"{paper[0]:.2f} ± {paper[1]:.2f} ms" if paper else "–"
        sr = "–" if b["success_rate"] is None else f"{b['success_rate']:.1f}"
        lines.append(
            f"| {METHOD_LABELS[m]} | {sr} ({b['trials']}) | {_cell_time(b)} | {_cell_len(b)} | "
            f"{ptxt} |"
        )
    bd = metrics["breakdown_ms"]
    ratio = metrics["ours_over_rrtconnect_median"]
    lines += [
        "",
        "Ours w/o CAG broken down (ms, mean ± sd over all trials): encoder "
        f"{bd['encoder_s']['mean']:.2f} ± {bd['encoder_s']['sd']:.2f}, generator "
        f"{bd['generator_s']['mean']:.2f} ± {bd['generator_s']['sd']:.2f}, dense check "
        f"{bd['check_s']['mean']:.2f} ± {bd['check_s']['sd']:.2f}.",
        "",
        f"CAG needed in {metrics['cag']['needed']} of {metrics['cag']['trials']} trials, failed "
        f"in {metrics['cag']['failed']}"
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
