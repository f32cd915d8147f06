"""Planning on arbitrary criteria (paper §Planning on Arbitrary Optimization Criteria, Table 2).

On the test queries: the straight latent line of each query (E at start and goal, ``steps``
waypoints, G), then Adam from that line for each objective, every query's path in one batch.
Table 2 reports sum ||v||^2, sum ||a||^2, sum ||j||^2 (radians per step, v_t = theta_t -
theta_{t-1}) as mean +- sd over the paths that are densely collision-free before **and** after
(the paper: "only those trajectories that avoided obstacles before and after optimization"),
with the relative change after/before on the same paths, the comparable quantity (the paper does
not state its units).

The **collision term** run adds ``collision_weight * mean_t softplus(-D(theta_t, c))`` to
``collision_objective`` and compares it with that objective alone: of the lines that collide,
how many become densely free (CAG spared), and of the free ones, how many it breaks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from latentcgan.config import OptimizeParams
from latentcgan.hardware import resolve_device
from latentcgan.planning.latent import (
    condition_gates,
    cost_terms,
    encode_postures,
    generate_paths,
    joint_array,
    latent_line,
    optimize_latent_paths,
)
from latentcgan.planning.repair import segment_collisions
from latentcgan.recording.episodes import PATH, EpisodeLogger, RecordType
from latentcgan.world.queries import Queries
from latentcgan.world.scene import Condition, Scene

#: The paper's Table 2: mean, sd of (sum v^2, sum a^2, sum j^2) per optimisation target.
PAPER_TABLE2 = {
    "none": ((1.16, 0.21), (0.20, 0.12), (0.38, 0.27)),
    "velocity": ((0.75, 0.25), (0.055, 0.012), (0.11, 0.032)),
    "acceleration": ((1.06, 0.29), (0.031, 0.014), (0.033, 0.024)),
    "jerk": ((1.17, 0.23), (0.052, 0.017), (0.026, 0.010)),
    "mix": ((0.92, 0.25), (0.042, 0.011), (0.049, 0.016)),
}
TERMS = ("v", "a", "j")
LABELS = {
    "none": "w/o Opt.",
    "velocity": "v",
    "acceleration": "a",
    "jerk": "j",
    "mix": "Mix of v, a, j",
}


@dataclass(frozen=True)
class PathSet:
    """Joint paths of every query under one method, with their verdicts."""

    name: str
    joint_path: np.ndarray  # (B, T, 6) radians
    latent_path: np.ndarray  # (B, T, 6)
    free: np.ndarray  # (B,) densely collision-free
    terms: dict[str, np.ndarray]  # v, a, j -> (B,)
    seconds: float  # optimisation wall time (all paths)
    history: np.ndarray | None  # (iterations + 1,) mean objective cost


def dense_free(scene: Scene, queries: Queries, paths: np.ndarray, max_step: float) -> np.ndarray:
    """(B,) True where path b is densely collision-free in its query's condition."""
    out = np.zeros(len(paths), dtype=bool)
    for b, path in enumerate(paths):
        scene.set_condition(Condition(*map(float, queries.condition[b])))
        out[b] = not segment_collisions(scene, path, max_step)[1].any()
    return out


def _batches(n: int, size: int | None):
    size = size or n
    return [np.arange(i, min(n, i + size)) for i in range(0, n, size)]


def run_optimize(
    model, scene: Scene, queries: Queries, depth: np.ndarray, params: OptimizeParams
) -> list[PathSet]:
    """The straight lines (``none``), one optimised set per objective and, when
    ``collision_weight`` > 0, the ``<objective>+collision`` set. ``depth`` (495, 60, 80)."""
    device = resolve_device(params.device, "optimize.device")
    for net in (model.generator, model.encoder, model.discriminator):
        net.to(device)
    conditions, index = np.unique(queries.condition_index, return_inverse=True)
    images = depth[conditions]  # (K, 60, 80)
    index_t = torch.as_tensor(index, dtype=torch.long)
    e_gates = condition_gates(model.encoder, images)
    g_gates = condition_gates(model.generator, images)
    z_s = encode_postures(model.encoder, queries.start, e_gates, index_t).clamp(0, 1)
    z_g = encode_postures(model.encoder, queries.goal, e_gates, index_t).clamp(0, 1)
    line = latent_line(z_s, z_g, params.steps)  # (B, T, 6)
    with torch.no_grad():
        theta = joint_array(generate_paths(model.generator, line, g_gates, index_t))
    sets = [
        PathSet(
            "none",
            theta,
            line.double().cpu().numpy(),
            dense_free(scene, queries, theta, params.dense_max_step),
            cost_terms(theta),
            0.0,
            None,
        )
    ]
    runs = [(o, 0.0) for o in params.objectives]
    if params.collision_weight > 0:
        if params.collision_objective not in params.objectives:
            runs.append((params.collision_objective, 0.0))
        runs.append((params.collision_objective, params.collision_weight))
    d_gates = condition_gates(model.discriminator, images) if params.collision_weight > 0 else None
    for objective, weight in runs:
        joint, latent, seconds, history = [], [], 0.0, []
        for rows in _batches(len(queries), params.batch_paths):
            res = optimize_latent_paths(
                model.generator,
                g_gates,
                index[rows],
                line[rows],
                objective=objective,
                iterations=params.iterations,
                lr=params.lr,
                alpha=params.alpha,
                beta=params.beta,
                discriminator=model.discriminator if weight > 0 else None,
                discriminator_gates=d_gates if weight > 0 else None,
                collision_weight=weight,
                schedule=params.schedule,
            )
            joint.append(res.joint_path)
            latent.append(res.latent_path)
            seconds += res.seconds
            history.append(res.history * len(rows))
        joint_path = np.concatenate(joint)
        sets.append(
            PathSet(
                objective if weight == 0 else f"{objective}+collision",
                joint_path,
                np.concatenate(latent),
                dense_free(scene, queries, joint_path, params.dense_max_step),
                cost_terms(joint_path),
                seconds,
                np.sum(history, axis=0) / len(queries),
            )
        )
    return sets


def _mean_sd(x: np.ndarray) -> list[float | None]:
    if len(x) == 0:
        return [None, None]
    return [float(np.mean(x)), float(np.std(x, ddof=1)) if len(x) > 1 else 0.0]


def summarize(sets: list[PathSet], params: OptimizeParams) -> dict:
    """Metrics of Table 2 and the collision-term run (JSON-ready)."""
    by_name = {s.name: s for s in sets}
    line = by_name["none"]
    n = len(line.free)
    out: dict = {
        "queries": n,
        "line_free": int(line.free.sum()),
        "line_free_rate": float(line.free.mean()) if n else None,
        "rows": {"none": {t: _mean_sd(line.terms[t][line.free]) for t in TERMS}},
        "iterations": params.iterations,
        "lr": params.lr,
    }
    for s in sets[1:]:
        keep = line.free & s.free
        row = {t: _mean_sd(s.terms[t][keep]) for t in TERMS}
        row["before"] = {t: _mean_sd(line.terms[t][keep]) for t in TERMS}
        row["relative_change"] = {
            t: float(s.terms[t][keep].mean() / line.terms[t][keep].mean() - 1.0)
            if keep.any() and line.terms[t][keep].mean() > 0
            else None
            for t in TERMS
        }
        row["paths"] = int(keep.sum())
        base = s.name.split("+")[0]
        weights = {"velocity": (1, 0, 0), "acceleration": (0, 1, 0), "jerk": (0, 0, 1)}
        w = weights.get(base, (1.0, params.alpha, params.beta))
        cost_after = sum(wi * s.terms[t] for wi, t in zip(w, TERMS, strict=True))
        cost_before = sum(wi * line.terms[t] for wi, t in zip(w, TERMS, strict=True))
        # Adam keeps each path's best iterate: "improved" counts the paths it moved at all
        row["improved"] = int((keep & (cost_after < cost_before * (1 - 1e-9))).sum())
        row["free_after"] = int(s.free.sum())
        row["broken"] = int((line.free & ~s.free).sum())
        row["seconds"] = s.seconds
        row["seconds_per_path"] = s.seconds / n if n else None
        out["rows"][s.name] = row
    cname = f"{params.collision_objective}+collision"
    if cname in by_name:
        plain, bent = by_name[params.collision_objective], by_name[cname]
        colliding = ~line.free
        out["collision_term"] = {
            "objective": params.collision_objective,
            "weight": params.collision_weight,
            "line_colliding": int(colliding.sum()),
            "spared_with_term": int((colliding & bent.free).sum()),
            "spared_without_term": int((colliding & plain.free).sum()),
            "spared_rate_with_term": float((colliding & bent.free).sum() / colliding.sum())
            if colliding.any()
            else None,
            "spared_rate_without_term": float((colliding & plain.free).sum() / colliding.sum())
            if colliding.any()
            else None,
            "broken_with_term": int((line.free & ~bent.free).sum()),
            "broken_without_term": int((line.free & ~plain.free).sum()),
        }
    return out


def _fmt(ms: list[float | None]) -> str:
    m, s = ms
    if m is None:
        return "–"
    return f"{m:.3g} ± {s:.2g}"


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:+.1f} %"


#: The wall-clock keys of ``metrics/optimize.json`` (they go to ``metrics/timings/optimize.json``).
OPTIMIZE_WALL_CLOCK = ["machine", "rows.*.seconds", "rows.*.seconds_per_path"]


def table2_markdown(metrics: dict, params: OptimizeParams) -> str:
    """reports/table2.md: ours beside the paper's, with relative changes (no wall-clock
    figures: the optimisation times are in ``optimize_times_markdown``)."""
    rows = metrics["rows"]
    lines = [
        "# Table 2 — planning on arbitrary optimisation criteria",
        "",
        f"Test queries: {metrics['queries']}; straight latent lines densely collision-free: "
        f"{metrics['line_free']}. Each objective's row is over the paths densely free before and "
        "after its optimisation (column *paths*), as in the paper. Sums over the path of "
        f"squared per-step joint differences in radians ({params.steps} waypoints); "
        "the paper does not state its units, so compare the relative changes.",
        "",
        f"Adam: {params.iterations} iterations (paper: 500–2,500), lr {params.lr:g} "
        f"({params.schedule}), all paths as one batch, α = {params.alpha:g}, β = {params.beta:g}. "
        "Wall times: `reports/timings.md`.",
        "",
        "| Target | paths (improved) | Σ‖v‖² | Σ‖a‖² | Σ‖j‖² | Δv | Δa | Δj | paper Σ‖v‖² | "
        "paper Σ‖a‖² | paper Σ‖j‖² | paper Δv | paper Δa | paper Δj |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    paper0 = PAPER_TABLE2["none"]
    for name in ["none", *params.objectives]:
        row = rows.get(name)
        if row is None:
            continue
        paper = PAPER_TABLE2[name]
        ours = [_fmt(row[t]) for t in TERMS]
        if name == "none":
            rel, prel, paths = ["–"] * 3, ["–"] * 3, str(metrics["line_free"])
        else:
            rel = [_pct(row["relative_change"][t]) for t in TERMS]
            prel = [_pct(paper[i][0] / paper0[i][0] - 1) for i in range(3)]
            paths = f"{row['paths']} ({row['improved']})"
        pap = [f"{m:g} ± {s:g}" for m, s in paper]
        lines.append(
            f"| {LABELS[name]} | {paths} | {' | '.join(ours)} | {' | '.join(rel)} | "
            f"{' | '.join(pap)} | {' | '.join(prel)} |"
        )
    lines += [
        "",
        "Δ = mean after / mean before − 1 on the same paths (ours); for the paper, its row "
        "against its w/o-Opt. row. Each path keeps its best iterate, so no path ends worse than "
        "its straight line; *improved* counts the paths whose own objective went down at all. "
        "Adam's steps have about the size of the learning rate whatever the gradient: a line "
        "already smoother than that noise floor cannot be improved and stays as it was.",
    ]
    ct = metrics.get("collision_term")
    if ct:
        lines += [
            "",
            "## Collision term from the discriminator",
            "",
            f"`{ct['objective']}` + {ct['weight']:g} · mean softplus(−D(θ, c)) against "
            f"`{ct['objective']}` alone. Of the {ct['line_colliding']} straight lines that "
            f"collide, **{ct['spared_with_term']}** become densely free with the term "
            f"({_pct(ct['spared_rate_with_term'])[1:]}) and {ct['spared_without_term']} without "
            f"it ({_pct(ct['spared_rate_without_term'])[1:]}): CAG spared. Free lines it makes "
            f"collide: {ct['broken_with_term']} with the term, {ct['broken_without_term']} "
            "without.",
        ]
    return "\n".join(lines) + "\n"


def history_rows(sets: list[PathSet]) -> list[dict]:
    """Convergence curves (DVC plot rows): iteration, objective, cost relative to the start."""
    rows = []
    for s in sets:
        if s.history is None or not len(s.history) or s.history[0] == 0:
            continue
        step = max(1, len(s.history) // 100)
        for i in range(0, len(s.history), step):
            rows.append(
                {
                    "iteration": i,
                    "objective": s.name,
                    "relative_cost": float(s.history[i] / s.history[0]),
                }
            )
    return rows


def plot_profiles(path, sets: list[PathSet], query: int) -> None:
    """PNG like the paper's figure: |v|, |a|, |j| along one path before and after each target."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from latentcgan.files import save_png

    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for s in sets:
        theta = s.joint_path[query]
        v = np.diff(theta, axis=0)
        a = np.diff(v, axis=0)
        j = np.diff(a, axis=0)
        for ax, d in zip(axes, (v, a, j), strict=True):
            ax.plot(np.linalg.norm(d, axis=1), label=LABELS.get(s.name, s.name), lw=1)
    for ax, name in zip(axes, ("‖v‖", "‖a‖", "‖j‖"), strict=True):
        ax.set_ylabel(f"{name} (rad/step)")
        ax.set_yscale("log")
    axes[0].legend(fontsize=7, ncol=3)
    axes[-1].set_xlabel("waypoint")
    fig.suptitle(f"Test query {query}: before and after optimisation")
    fig.tight_layout()
    save_png(fig, path)


EPISODE_TYPES = (
    RecordType(
        "/optimize/path",
        "latentcgan.optimize.Path",
        {
            "description": "One test query's joint path under one optimisation target "
            "('none' = the straight latent line): costs, dense verdict, joint path.",
            "properties": {
                "episode": {"type": "integer"},
                "query": {"type": "integer", "description": "row in data/queries.npz"},
                "condition_index": {"type": "integer"},
                "target": {"type": "string"},
                "v": {"type": "number"},
                "a": {"type": "number"},
                "j": {"type": "number"},
                "dense_free": {"type": "boolean"},
                "joint_path": {**PATH, "description": "radians"},
            },
        },
    ),
)


def log_paths(path, sets: list[PathSet], rows: np.ndarray, queries: Queries, metadata) -> int:
    """Every (target, query) path as one episode of ``logs/episodes/optimize.mcap``."""
    n = 0
    with EpisodeLogger(path, EPISODE_TYPES, metadata) as log:
        for s in sets:
            for b, q in enumerate(rows):
                log.log(
                    "/optimize/path",
                    n,
                    {
                        "query": int(q),
                        "condition_index": int(queries.condition_index[b]),
                        "target": s.name,
                        **{t: float(s.terms[t][b]) for t in TERMS},
                        "dense_free": bool(s.free[b]),
                        "joint_path": s.joint_path[b],
                    },
                )
                n += 1
    return n
