"""Planning on arbitrary criteria (paper §Planning on Arbitrary Optimization Criteria, Table 2).

On the test queries: the straight latent line of each query (E at start and goal, ``steps``
waypoints, G), densely checked. Two optimisers run from the same lines
(``planning.path_optimizer.optimize_paths``), each on every objective:

- the **paper's form**: Adam on the interior waypoints (``iterations`` at ``lr``, cosine);
- **ours** (issue 22): the line plus ``basis_bases`` sine bases per latent dimension, L-BFGS
  with a strong-Wolfe line search, up to ``basis_iterations``, stopping when converged; with
  ``basis_form: basis+waypoints`` then as many L-BFGS iterations on every waypoint.

Both densely verify what they return (a path that became colliding returns its last densely
free iterate, else its line: *reverted*), so every optimised path is free. The objectives run
on the lines that are densely free (Table 2's rows are over those, as the paper's: "only those
trajectories that avoided obstacles before and after optimization"); each row reports sum
||v||^2, sum ||a||^2, sum ||j||^2 (radians per step, v_t = theta_t - theta_{t-1}) as mean +- sd
after, and before on the same paths, their relative change, the share of paths whose own
criterion went down, the reverted count and the wall time per path.

The **collision term** runs on the lines that collide: ``collision_objective`` plus
``weight * mean_t softplus(-D(theta_t, c))`` (the paper's form at ``collision_weight``, ours at
``basis_collision_weight``; ours also without the term, the control): how many end densely free
(CAG spared) and what the objective paid for it.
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
)
from latentcgan.planning.path_optimizer import optimize_paths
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


#: The two optimisers of the table: the paper's form and ours.
FORMS = ("paper", "ours")
FORM_LABELS = {"paper": "paper's form: Adam on the waypoints", "ours": "ours: basis + L-BFGS"}


@dataclass(frozen=True)
class PathSet:
    """Joint paths of some queries under one method, with their verdicts."""

    name: str  # "none", "<objective>" (ours), "paper/<objective>", "...+collision", "...@colliding"
    form: str | None  # None for the straight lines
    objective: str | None
    weight: float  # collision term weight (0: none)
    rows: np.ndarray  # (m,) rows of the test queries these paths answer
    joint_path: np.ndarray  # (m, T, 6) radians
    latent_path: np.ndarray  # (m, T, 6)
    free: np.ndarray  # (m,) densely collision-free
    terms: dict[str, np.ndarray]  # v, a, j -> (m,)
    seconds: float  # optimisation + verification wall time (all m paths)
    history: np.ndarray | None  # (iterations + 1,) mean objective cost
    cost_before: np.ndarray | None = None  # (m,) the objective of the lines
    cost: np.ndarray | None = None  # (m,) the objective after
    reverted: np.ndarray | None = None  # (m,) a colliding iterate fell back to a free one
    iterations: int = 0
    converged: bool = False


def _dense_free(scene: Scene, conditions: np.ndarray, paths: np.ndarray, step: float) -> np.ndarray:
    out = np.zeros(len(paths), dtype=bool)
    for b, path in enumerate(paths):
        scene.set_condition(Condition(*map(float, conditions[b])))
        out[b] = not segment_collisions(scene, path, step)[1].any()
    return out


def dense_free(scene: Scene, queries: Queries, paths: np.ndarray, max_step: float) -> np.ndarray:
    """(B,) True where path b is densely collision-free in its query's condition."""
    return _dense_free(scene, queries.condition, paths, max_step)


def _batches(rows: np.ndarray, size: int | None):
    size = size or max(1, len(rows))
    return [rows[i : i + size] for i in range(0, len(rows), size)]


def _runs(params: OptimizeParams) -> list[tuple[str, str, float, str]]:
    """(form, objective, collision weight, which lines) of every optimisation run."""
    runs = [(f, o, 0.0, "free") for f in FORMS for o in params.objectives]
    co = params.collision_objective
    if params.collision_weight > 0:
        runs.append(("paper", co, params.collision_weight, "colliding"))
    if params.basis_collision_weight > 0:
        runs.append(("ours", co, params.basis_collision_weight, "colliding"))
        runs.append(("ours", co, 0.0, "colliding"))  # the control: the objective alone
    return runs


def set_name(form: str, objective: str, weight: float, lines: str) -> str:
    """The row name of a run in ``metrics/optimize.json`` (ours: the bare objective)."""
    name = objective if form == "ours" else f"{form}/{objective}"
    if weight > 0:
        return f"{name}+collision"
    return name if lines == "free" else f"{name}@colliding"


def run_optimize(
    model, scene: Scene, queries: Queries, depth: np.ndarray, params: OptimizeParams
) -> list[PathSet]:
    """The straight lines (``none``, every query) and one set per run of :func:`_runs`: the
    objectives on the free lines, the collision term on the colliding ones. ``depth``
    (495, 60, 80)."""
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
    n = len(queries)
    line_free = dense_free(scene, queries, theta, params.dense_max_step)
    sets = [
        PathSet(
            "none", None, None, 0.0, np.arange(n), theta, line.double().cpu().numpy(),
            line_free, cost_terms(theta), 0.0, None,
        )
    ]  # fmt: skip
    runs = _runs(params)
    d_gates = None
    if any(w > 0 for _, _, w, _ in runs):
        d_gates = condition_gates(model.discriminator, images)
    for form, objective, weight, lines in runs:
        rows = np.flatnonzero(line_free if lines == "free" else ~line_free)
        parts = []
        for b in _batches(rows, params.batch_paths):

            def verify(paths, rows, b=b):  # the dense check, each path in its condition
                return _dense_free(scene, queries.condition[b[rows]], paths, params.dense_max_step)

            ours = form == "ours"
            parts.append(
                optimize_paths(
                    model.generator,
                    g_gates,
                    index[b],
                    line[b],
                    objective,
                    form=params.basis_form if ours else "waypoints",
                    bases=params.basis_bases,
                    method="lbfgs" if ours else "adam",
                    iterations=params.basis_iterations if ours else params.iterations,
                    lr=1.0 if ours else params.lr,
                    tol=params.basis_tol if ours else 0.0,
                    alpha=params.alpha,
                    beta=params.beta,
                    verify=verify,
                    discriminator=model.discriminator if weight > 0 else None,
                    discriminator_gates=d_gates if weight > 0 else None,
                    collision_weight=weight,
                    schedule=params.schedule,
                )
            )
        joint = np.concatenate([r.joint_path for r in parts]) if parts else theta[:0]
        history = None
        if parts:
            longest = max(len(r.history) for r in parts)
            padded = [np.pad(r.history, (0, longest - len(r.history)), mode="edge") for r in parts]
            weights = np.array([len(r.cost) for r in parts], dtype=float)
            history = np.average(np.stack(padded), axis=0, weights=weights)

        def cat(key, parts=parts):
            return np.concatenate([getattr(r, key) for r in parts]) if parts else np.zeros(0)

        sets.append(
            PathSet(
                set_name(form, objective, weight, lines),
                form,
                objective,
                weight,
                rows,
                joint,
                cat("latent_path") if parts else line[:0].double().numpy(),
                cat("free").astype(bool),
                cost_terms(joint),
                float(sum(r.seconds for r in parts)),
                history,
                cost_before=cat("cost_before"),
                cost=cat("cost"),
                reverted=cat("reverted").astype(bool),
                iterations=max((r.iterations for r in parts), default=0),
                converged=all(r.converged for r in parts) if parts else False,
            )
        )
    return sets


def _mean_sd(x: np.ndarray) -> list[float | None]:
    if len(x) == 0:
        return [None, None]
    return [float(np.mean(x)), float(np.std(x, ddof=1)) if len(x) > 1 else 0.0]


def _rate(k: int, n: int) -> float | None:
    return float(k / n) if n else None


def summarize(sets: list[PathSet], params: OptimizeParams) -> dict:
    """Metrics of Table 2 (both forms) and the collision-term runs (JSON-ready)."""
    line = sets[0]
    n = len(line.free)
    out: dict = {
        "queries": n,
        "line_free": int(line.free.sum()),
        "line_free_rate": float(line.free.mean()) if n else None,
        "rows": {"none": {t: _mean_sd(line.terms[t][line.free]) for t in TERMS}},
        "forms": {
            "paper": {"iterations": params.iterations, "lr": params.lr, "method": "adam"},
            "ours": {
                "form": params.basis_form,
                "bases": params.basis_bases,
                "iterations": params.basis_iterations,
                "tol": params.basis_tol,
                "method": "lbfgs",
            },
        },
        "iterations": params.iterations,
        "lr": params.lr,
    }
    for s in sets[1:]:
        keep = s.free  # every returned path is verified: all True unless a line collided
        before = {t: line.terms[t][s.rows] for t in TERMS}
        row = {t: _mean_sd(s.terms[t][keep]) for t in TERMS}
        row["before"] = {t: _mean_sd(before[t][keep]) for t in TERMS}
        row["relative_change"] = {
            t: float(s.terms[t][keep].mean() / before[t][keep].mean() - 1.0)
            if keep.any() and before[t][keep].mean() > 0
            else None
            for t in TERMS
        }
        m = len(s.rows)
        improved = keep & (s.cost < s.cost_before * (1 - 1e-9))
        ratio = s.cost[keep] / np.maximum(s.cost_before[keep], 1e-300)
        row.update(
            form=s.form,
            objective=s.objective,
            collision_weight=s.weight,
            paths=int(keep.sum()),
            paths_run=m,
            improved=int(improved.sum()),
            improved_rate=_rate(int(improved.sum()), int(keep.sum())),
            median_cost_ratio=float(np.median(ratio)) if len(ratio) else None,
            reverted=int(s.reverted.sum()),
            free_after=int(s.free.sum()),
            broken=int((line.free[s.rows] & ~s.free).sum()),
            iterations=s.iterations,
            converged=bool(s.converged),
            seconds=s.seconds,
            seconds_per_path=s.seconds / m if m else None,
        )
        out["rows"][s.name] = row
    colliding = int((~line.free).sum())
    term = {"objective": params.collision_objective, "line_colliding": colliding}
    for s in sets[1:]:
        if s.weight > 0 or s.name.endswith("@colliding"):
            key = s.form if s.weight > 0 else f"{s.form}_without_term"
            ratio = s.cost[s.free] / np.maximum(s.cost_before[s.free], 1e-300)
            term[key] = {
                "weight": s.weight,
                "freed": int(s.free.sum()),
                "freed_rate": _rate(int(s.free.sum()), colliding),
                "median_cost_ratio_freed": float(np.median(ratio)) if len(ratio) else None,
                "seconds_per_path": s.seconds / len(s.rows) if len(s.rows) else None,
            }
    if len(term) > 2:
        out["collision_term"] = term
    return out


def _fmt(ms: list[float | None]) -> str:
    m, s = ms
    if m is None:
        return "–"
    return f"{m:.3g} ± {s:.2g}"


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:+.1f} %"


#: The wall-clock keys of ``metrics/optimize.json`` (they go to ``metrics/timings/optimize.json``).
OPTIMIZE_WALL_CLOCK = [
    "machine",
    "rows.*.seconds",
    "rows.*.seconds_per_path",
    "collision_term.*.seconds_per_path",
]


def table2_markdown(metrics: dict, params: OptimizeParams) -> str:
    """reports/table2.md: both forms beside the paper's figures, with relative changes (no
    wall-clock figures: the per-path times are in ``metrics/timings/optimize.json`` and
    ``reports/timings.md``)."""
    rows = metrics["rows"]
    lines = [
        "# Table 2 — planning on arbitrary optimisation criteria",
        "",
        f"Test queries: {metrics['queries']}; straight latent lines densely collision-free: "
        f"{metrics['line_free']}. Every objective runs from those free lines; each row is over "
        "its paths densely free after (column *paths*; every returned path is densely verified "
        "and a colliding one falls back to its last free iterate, column *reverted*). Sums over "
        f"the path of squared per-step joint differences in radians ({params.steps} waypoints); "
        "the paper does not state its units, so compare the relative changes. *improved*: the "
        "share of paths whose own criterion went down.",
        "",
        f"- {FORM_LABELS['paper']}: {params.iterations} iterations (paper: 500–2,500), lr "
        f"{params.lr:g} ({params.schedule}), all paths as one batch.",
        f"- {FORM_LABELS['ours']}: the line plus {params.basis_bases} sine bases per latent "
        f"dimension, ≤ {params.basis_iterations} L-BFGS iterations (strong Wolfe), stop at a "
        f"relative improvement < {params.basis_tol:g}"
        + (
            f"; then as many on every waypoint from its result (`{params.basis_form}`)."
            if params.basis_form == "basis+waypoints"
            else "."
        ),
        f"- α = {params.alpha:g}, β = {params.beta:g}. Wall times: `reports/timings.md`.",
        "",
        "| Target | form | paths (improved) | reverted | Σ‖v‖² | Σ‖a‖² | Σ‖j‖² | Δv | Δa | Δj | "
        "paper Σ‖v‖² | paper Σ‖a‖² | paper Σ‖j‖² | paper Δv | paper Δa | paper Δj |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    paper0 = PAPER_TABLE2["none"]
    pap0 = [f"{m:g} ± {s:g}" for m, s in paper0]
    none = rows["none"]
    lines.append(
        f"| {LABELS['none']} | – | {metrics['line_free']} | – | "
        f"{' | '.join(_fmt(none[t]) for t in TERMS)} | – | – | – | {' | '.join(pap0)} | – | – | – |"
    )
    for objective in params.objectives:
        paper = PAPER_TABLE2[objective]
        pap = [f"{m:g} ± {s:g}" for m, s in paper]
        prel = [_pct(paper[i][0] / paper0[i][0] - 1) for i in range(3)]
        for form in FORMS:
            row = rows.get(set_name(form, objective, 0.0, "free"))
            if row is None:
                continue
            ours = [_fmt(row[t]) for t in TERMS]
            rel = [_pct(row["relative_change"][t]) for t in TERMS]
            rate = _pct(row["improved_rate"])[1:] if row["improved_rate"] is not None else "–"
            paths = f"{row['paths']} ({row['improved']}, {rate})"
            lines.append(
                f"| {LABELS[objective]} | {form} | {paths} | {row['reverted']} | "
                f"{' | '.join(ours)} | {' | '.join(rel)} | {' | '.join(pap)} | "
                f"{' | '.join(prel)} |"
            )
    lines += [
        "",
        "Δ = mean after / mean before − 1 on the same paths; for the paper, its row against its "
        "w/o-Opt. row. Each path keeps its best iterate, so none ends worse than its line. The "
        "paper's Adam steps have about the size of the learning rate whatever the gradient, so a "
        "line smoother than that noise floor stays as it was; ours changes a few smooth "
        "functions of the whole curve, so it can only remove what G does not add back.",
    ]
    ct = metrics.get("collision_term")
    if ct:
        lines += [
            "",
            "## Collision term from the discriminator",
            "",
            f"On the {ct['line_colliding']} straight lines that collide: `{ct['objective']}` + "
            "w · mean softplus(−D(θ, c)), the returned path densely verified (the latest free "
            "iterate is kept). *freed*: densely free at the end (CAG spared); *cost*: the "
            f"median {ct['objective']} of the freed paths relative to their lines.",
            "",
            "| run | w | freed | freed / colliding | cost (median ratio) |",
            "|---|---|---|---|---|",
        ]
        for key, label in (
            ("paper", "paper's form + term"),
            ("ours", "ours + term"),
            ("ours_without_term", "ours, objective alone"),
        ):
            r = ct.get(key)
            if r is None:
                continue
            ratio = r["median_cost_ratio_freed"]
            lines.append(
                f"| {label} | {r['weight']:g} | {r['freed']} | {_pct(r['freed_rate'])[1:]} | "
                f"{'–' if ratio is None else f'{ratio:.2f}×'} |"
            )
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
    """PNG like the paper's figure: |v|, |a|, |j| along one path (test query ``query``) before
    and after each target that ran on it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from latentcgan.files import save_png

    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for s in sets:
        at = np.flatnonzero(s.rows == query)
        if not len(at):
            continue
        theta = s.joint_path[at[0]]
        v = np.diff(theta, axis=0)
        a = np.diff(v, axis=0)
        j = np.diff(a, axis=0)
        for ax, d in zip(axes, (v, a, j), strict=True):
            ax.plot(np.linalg.norm(d, axis=1), label=LABELS.get(s.name, s.name), lw=1)
    for ax, name in zip(axes, ("‖v‖", "‖a‖", "‖j‖"), strict=True):
        ax.set_ylabel(f"{name} (rad/step)")
        ax.set_yscale("log")
    axes[0].legend(fontsize=6, ncol=3)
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
            for b, r in enumerate(s.rows):
                log.log(
                    "/optimize/path",
                    n,
                    {
                        "query": int(rows[r]),
                        "condition_index": int(queries.condition_index[r]),
                        "target": s.name,
                        **{t: float(s.terms[t][b]) for t in TERMS},
                        "dense_free": bool(s.free[b]),
                        "joint_path": s.joint_path[b],
                    },
                )
                n += 1
    return n
