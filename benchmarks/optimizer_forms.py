"""Optimiser forms benchmark (issue 22): which form, step rule and iteration count to use.

Run: ``.venv/bin/python benchmarks/optimizer_forms.py [--model models/flow_pathdistill]
[--queries 40]``. Writes ``reports/optimizer_forms.md`` and ``reports/optimizer_forms.json``.
One core (``torch.set_num_threads(1)``), all rows in one process on the same lines.

The first ``--queries`` test queries of ``data/queries.npz``: their straight latent lines (E at
start and goal, 200 waypoints, G), densely checked. On the free lines, every configuration
(form, step rule, bases, iterations) optimises every objective from the same lines with
``path_optimizer.optimize_paths``, its result densely verified (a colliding iterate falls back):
% of the paths whose own criterion went down, mean cost after / mean before - 1, the median of
the per-path ratios, reverted paths, iterations run, and wall time per path (optimisation +
verification, the batch's time / its paths). On the colliding lines: the discriminator's
collision term (``velocity`` + w mean softplus(-D)) in the paper's form and ours: how many end
densely free, at what median velocity ratio. The paper's form is Adam on the 198 interior
waypoints, 30 iterations at lr 3e-4 (cosine), as ``metrics/optimize.json`` has it.
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import time
from pathlib import Path

import numpy as np
import torch

from latentcgan.experiments.optimization import _dense_free
from latentcgan.files import load_npz, write_json, write_text
from latentcgan.learning.models import load_model
from latentcgan.planning.latent import (
    condition_gates,
    cost_terms,
    encode_postures,
    generate_paths,
    joint_array,
    latent_line,
)
from latentcgan.planning.path_optimizer import optimize_paths
from latentcgan.world.queries import load_queries
from latentcgan.world.scene import Scene

OBJECTIVES = ("velocity", "acceleration", "jerk", "mix")
PAPER = {"form": "waypoints", "method": "adam", "iterations": 30, "lr": 3e-4, "tol": 0.0}
#: (label, optimize_paths keywords, objectives)
CONFIGS = [
    ("paper: waypoints, Adam 30 it, lr 3e-4", PAPER, OBJECTIVES),
    ("basis 4, L-BFGS <= 20 it", {"bases": 4, "iterations": 20}, OBJECTIVES),
    ("basis 8, L-BFGS <= 20 it", {"bases": 8, "iterations": 20}, (*OBJECTIVES, "length", "user")),
    ("basis 16, L-BFGS <= 20 it", {"bases": 16, "iterations": 20}, ("velocity", "mix")),
    (
        "basis 8, L-BFGS <= 50 it, tol 1e-4",
        {"bases": 8, "iterations": 50, "tol": 1e-4},
        ("velocity", "jerk"),
    ),
    ("waypoints, L-BFGS <= 20 it", {"form": "waypoints", "iterations": 20}, OBJECTIVES),
    (
        "basis 8, L-BFGS <= 20 it, then the paper's Adam",
        {"then_paper": True},
        ("acceleration", "jerk"),
    ),
    ("basis+waypoints, L-BFGS <= 20 + 20 it", {"form": "basis+waypoints"}, (*OBJECTIVES, "user")),
]
COLLISION = [
    ("paper: waypoints, Adam 30 it + D, w 1", {**PAPER, "collision_weight": 1.0}),
    ("basis 8, L-BFGS <= 20 it + D, w 1", {"bases": 8, "iterations": 20, "collision_weight": 1.0}),
    (
        "basis 8, L-BFGS <= 20 it + D, w 10",
        {"bases": 8, "iterations": 20, "collision_weight": 10.0},
    ),
    ("basis 8, L-BFGS <= 20 it, no term", {"bases": 8, "iterations": 20}),
]


def arm_up(theta: torch.Tensor) -> torch.Tensor:
    """The README's user criterion: smooth, the shoulder lift at most -0.6 rad (arm raised)."""
    v = theta[1:] - theta[:-1]
    return (v**2).sum() + 10.0 * torch.relu(theta[:, 1] + 0.6).pow(2).sum()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", default="models/flow_pathdistill")
    ap.add_argument("--queries", type=int, default=40)
    ap.add_argument("--out", default="reports/optimizer_forms")
    args = ap.parse_args()
    torch.set_num_threads(1)
    model_path = Path(args.model)
    model = load_model(model_path / "model.pt" if model_path.is_dir() else model_path)
    queries = load_queries("data/queries.npz")
    depth = load_npz("data/conditions.npz")["depth"]
    test = queries.select(np.flatnonzero(queries.split == "test")[: args.queries])
    conditions, index = np.unique(test.condition_index, return_inverse=True)
    images = depth[conditions]
    index_t = torch.as_tensor(index, dtype=torch.long)
    e_gates = condition_gates(model.encoder, images)
    g_gates = condition_gates(model.generator, images)
    d_gates = condition_gates(model.discriminator, images)
    z_s = encode_postures(model.encoder, test.start, e_gates, index_t).clamp(0, 1)
    z_g = encode_postures(model.encoder, test.goal, e_gates, index_t).clamp(0, 1)
    line = latent_line(z_s, z_g, 200)
    with torch.no_grad():
        theta = joint_array(generate_paths(model.generator, line, g_gates, index_t))
    scene = Scene()
    free = _dense_free(scene, test.condition, theta, 0.01)
    terms = cost_terms(theta)
    t_start = time.perf_counter()

    def run(rows, objective, kw):
        def verify(paths, rows, sub=rows):
            return _dense_free(scene, test.condition[sub[rows]], paths, 0.01)

        kw = dict(kw)
        if kw.get("collision_weight", 0) > 0:
            kw.update(discriminator=model.discriminator, discriminator_gates=d_gates)
        if kw.pop("then_paper", False):  # the basis first, the paper's Adam from its result
            first = optimize_paths(
                model.generator, g_gates, index[rows], line[rows], objective, verify=verify
            )
            second = optimize_paths(
                model.generator, g_gates, index[rows], first.latent_path, objective,
                verify=verify, **PAPER,
            )  # fmt: skip
            return dataclasses.replace(
                second,
                cost_before=first.cost_before,
                reverted=first.reverted | second.reverted,
                iterations=first.iterations + second.iterations,
                seconds=first.seconds + second.seconds,
            )
        return optimize_paths(
            model.generator, g_gates, index[rows], line[rows], objective, verify=verify, **kw
        )

    results = []
    free_rows = np.flatnonzero(free)
    for label, kw, objectives in CONFIGS:
        for objective in objectives:
            r = run(free_rows, arm_up if objective == "user" else objective, kw)
            keep = r.free
            ratio = r.cost[keep] / np.maximum(r.cost_before[keep], 1e-300)
            results.append(
                {
                    "config": label,
                    "objective": objective,
                    "paths": int(len(free_rows)),
                    "improved_rate": float(np.mean(r.cost < r.cost_before * (1 - 1e-9))),
                    "mean_change": float(r.cost.mean() / r.cost_before.mean() - 1),
                    "median_ratio": float(np.median(ratio)),
                    "reverted": int(r.reverted.sum()),
                    "free": int(r.free.sum()),
                    "iterations": int(r.iterations),
                    "converged": bool(r.converged),
                    "ms_per_path": 1e3 * r.seconds / len(free_rows),
                }
            )
            print(results[-1], flush=True)
    collision = []
    colliding = np.flatnonzero(~free)
    for label, kw in COLLISION:
        r = run(colliding, "velocity", kw)
        ratio = r.cost[r.free] / np.maximum(r.cost_before[r.free], 1e-300)
        collision.append(
            {
                "config": label,
                "colliding": int(len(colliding)),
                "freed": int(r.free.sum()),
                "median_velocity_ratio_freed": float(np.median(ratio)) if len(ratio) else None,
                "ms_per_path": 1e3 * r.seconds / max(1, len(colliding)),
            }
        )
        print(collision[-1], flush=True)
    seconds = time.perf_counter() - t_start
    line_terms = {k: float(np.median(v[free])) for k, v in terms.items()}
    out = {
        "model": str(args.model),
        "queries": int(len(test)),
        "line_free": int(free.sum()),
        "line_median_terms_free": line_terms,
        "machine": f"{platform.processor() or platform.machine()}, torch threads 1",
        "seconds": seconds,
        "rows": results,
        "collision": collision,
    }
    write_json(f"{args.out}.json", out)
    write_text(f"{args.out}.md", markdown(out))
    print(markdown(out))


def markdown(out: dict) -> str:
    t = out["line_median_terms_free"]
    lines = [
        "# Optimiser forms (issue 22): form, step rule, iterations",
        "",
        f"`benchmarks/optimizer_forms.py --model {out['model']} --queries {out['queries']}`: the "
        f"first {out['queries']} test queries, {out['line_free']} straight latent lines densely "
        f"free (median Σ‖v‖² {t['v']:.3g}, Σ‖a‖² {t['a']:.3g}, Σ‖j‖² {t['j']:.3g}; 200 "
        "waypoints, radians). Every row starts from the same lines; every returned path is "
        "densely verified (a colliding iterate falls back to the latest free one: *reverted*). "
        "*improved*: paths whose own criterion went down at all; *mean Δ*: mean after / mean "
        "before − 1; *median ratio*: of the per-path after / before; ms per path: optimisation "
        "+ verification of the batch / its paths, one torch thread; `user`: the README's "
        f"criterion. Total {out['seconds']:.0f} s on {out['machine']}.",
        "",
        "| configuration | objective | improved | mean Δ | median ratio | reverted | iterations "
        "| ms / path |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in out["rows"]:
        conv = " (conv.)" if r["converged"] else ""
        lines.append(
            f"| {r['config']} | {r['objective']} | {100 * r['improved_rate']:.0f} % | "
            f"{100 * r['mean_change']:+.1f} % | {r['median_ratio']:.3f} | {r['reverted']} | "
            f"{r['iterations']}{conv} | {r['ms_per_path']:.0f} |"
        )
    lines += [
        "",
        "## Collision term on the colliding lines",
        "",
        "| configuration | freed / colliding | median Σ‖v‖² ratio of the freed | ms / path |",
        "|---|---|---|---|",
    ]
    for r in out["collision"]:
        ratio = r["median_velocity_ratio_freed"]
        lines.append(
            f"| {r['config']} | {r['freed']} / {r['colliding']} | "
            f"{'–' if ratio is None else f'{ratio:.2f}'} | {r['ms_per_path']:.0f} |"
        )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
