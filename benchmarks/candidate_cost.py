"""Candidate-pass cost (issue 23, item 3): the flow's E and G through zuko against
``planning.flow_kernel``, side by side in one process, as Table 3 times them; and the kernel's
E of start and goal in NumPy, float64 (``FlowKernel.encode_array``, session 15) against its
tensor E before (``kernel, tensor E``). (Session 14 compared the forward in one spline call
with two here: the same bits, G x0.89; reports/candidate_cost.md of that commit.)

Run: ``.venv/bin/python benchmarks/candidate_cost.py [--queries 40] [--note "..."]``.
Every ``--every``-th test query of data/queries.npz (the first ``--queries``), ``--trials`` times:
"Ours w/o CAG" at K = 1 and at K = ``timing.candidates`` exactly as the timing race runs it
(``timing_race.LatentTimer.without_cag``: ``Planner.propose``, the race's scene and params), once
with zuko's E and G (``Planner.use_flow_kernel = False``) and once with the kernel, the order
alternating per trial. Per variant: ms per query (mean and median) for the encoder, the generator,
the check and their sum; and what the kernel changed: the max abs difference of E's codes
(latent cube) and of the generated paths (rad), and how many queries chose another candidate or
saw other collision counts. The condition features' set-up (``Planner.condition_s``) per
condition, with and without the kernel. Writes ``reports/candidate_cost.md``.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
import torch

from latentcgan.config import PlanParams, TimingParams, load_section
from latentcgan.experiments.timing_race import LatentTimer
from latentcgan.files import load_npz, write_text
from latentcgan.hardware import machine_description
from latentcgan.learning.models import load_model
from latentcgan.world.queries import load_queries
from latentcgan.world.scene import Condition, Scene

VARIANTS = ("zuko", "kernel, tensor E", "kernel")
#: what was tried beside the kernel and dropped (measured while writing it, same machine)
NOTES = """Tried and dropped: `torch.jit.trace` of the kernel per batch shape gave E (2 postures)
1.3 -> 0.6 ms and G (200) 1.8 -> 1.4 ms, but costs 30-45 ms to trace and 70-150 ms over the
first three calls per shape and per condition (the condition's tensors are baked in): with the
K = 16 pass's several shapes, about a second per `latentcgan plan` run. Tracing zuko's own
path fails (its weights require grad; they would have to be detached into constants the same
way).
`torch.compile` not tried: its compile time (seconds) is what the one-shot CLI cannot pay.
Not done here: the collision check of one batch beside G on the next (one core), fewer couplings.
Session 14, measured and dropped for the check: MuJoCo's legacy libccd against its native CCD
(`mjDSBL_NATIVECCD`): the same verdicts on 24,234 postures at margins 0 and 1 cm, the same
time (x1.01); a coarse-to-fine (bisection) order of the dense postures: on the committed model's
330 K = 1 lines a colliding one costs 31 checked postures already (bisection 10), a free one 612
either way, so the median does not move. E and G cost 0.3-0.5 ms more each when a collision
check runs between their calls (caches) than in a tight loop: the race's figures include it."""
PARTS = ("encoder", "generator", "check")


def tensor_e(timer) -> None:
    """Session 14's E for a timer's planner at its condition: the kernel without its NumPy
    arrays, so ``Planner.encode`` takes the tensor kernel (``FlowKernel.encode``)."""
    ours = timer.ours
    ours._kernel = dataclasses.replace(ours._kernel, arrays=())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--queries", type=int, default=40)
    parser.add_argument("--every", type=int, default=8, help="take every n-th test query")
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--out", default="reports/candidate_cost.md")
    parser.add_argument(
        "--model", default=None, help="checkpoint (default: models/<plan.variant>/model.pt)"
    )
    parser.add_argument("--note", default="", help="what else ran on the machine")
    args = parser.parse_args()
    torch.set_num_threads(1)
    plan = load_section("plan", PlanParams)
    timing = load_section("timing", TimingParams)
    model = load_model(args.model or f"models/{plan.variant}/model.pt")
    queries = load_queries("data/queries.npz").of_split("test")
    depth = load_npz("data/conditions.npz")["depth"]
    scene = Scene()
    timers = {v: LatentTimer(model, timing, scene, plan) for v in VARIANTS}
    timers["zuko"].ours.use_flow_kernel = False
    rows = list(range(0, len(queries.start), args.every))[: args.queries]
    times = {(v, m): [] for v in VARIANTS for m in ("k1", "k")}  # per trial: (enc, gen, check)
    setup = {v: [] for v in VARIANTS}
    diff = {"latent": 0.0, "path": 0.0, "chosen": 0, "colliding": 0}
    diff.update({"tensor_latent": 0.0, "tensor_path": 0.0, "tensor_passes": 0})
    current = None
    for n, q in enumerate(rows):
        scene.set_condition(Condition(*map(float, queries.condition[q])))
        if queries.condition_index[q] != current:
            current = queries.condition_index[q]
            for v in VARIANTS:
                timers[v].set_condition(depth[current])
                setup[v].append(timers[v].ours.condition_s)
            tensor_e(timers["kernel, tensor E"])
        start, goal = queries.start[q], queries.goal[q]
        if n == 0:  # warm-up outside the record (first torch calls)
            for v in VARIANTS:
                timers[v].ours.propose(start, goal)
        for trial in range(args.trials):
            order = VARIANTS if (n + trial) % 2 == 0 else VARIANTS[::-1]
            for method, key in (("ours_wo_cag_k1", "k1"), ("ours_wo_cag", "k")):
                for v in order:
                    t = timers[v].without_cag(scene, start, goal, q, trial, method)
                    d = t.detail
                    times[v, key].append([d[f"{p}_s"] for p in PARTS])
        # what the kernel changed (untimed): E's codes, the K = 1 path, the K-candidate pass
        ours = {v: timers[v].ours for v in VARIANTS}
        z = {v: ours[v].encode(start, goal).numpy() for v in VARIANTS}
        diff["latent"] = max(diff["latent"], float(np.abs(z["zuko"] - z["kernel"]).max()))
        err = float(np.abs(z["kernel, tensor E"] - z["kernel"]).max())
        diff["tensor_latent"] = max(diff["tensor_latent"], err)
        # the K = 1 pass and the K-candidate pass of every variant, once each
        passes = [
            {v: ours[v].propose(start, goal, candidates=k) for v in VARIANTS} for k in (1, None)
        ]
        for props in passes:
            a, b = props["kernel, tensor E"], props["kernel"]
            diff["tensor_passes"] += not (
                a.chosen == b.chosen
                and np.array_equal(a.colliding, b.colliding)
                and (a.path is None) == (b.path is None)
            )
            if a.path is not None and b.path is not None:
                err = float(np.abs(a.path - b.path).max())
                diff["tensor_path"] = max(diff["tensor_path"], err)
            if props["zuko"].path is not None and b.path is not None:
                err = float(np.abs(props["zuko"].path - b.path).max())
                diff["path"] = max(diff["path"], err)
        props = passes[1]  # the K-candidate pass: chosen candidate and collision counts
        diff["chosen"] += props["zuko"].chosen != props["kernel"].chosen
        diff["colliding"] += not np.array_equal(props["zuko"].colliding, props["kernel"].colliding)
    write_text(args.out, report(times, setup, diff, rows, args, timing.candidates, timing.steps))
    print(open(args.out).read())


def report(times, setup, diff, rows, args, k: int, steps: int) -> str:
    lines = [
        "# Candidate-pass cost: the flow's E and G through zuko and through the kernel",
        "",
        f"Machine: {machine_description(torch.get_num_threads())}. {args.note}".rstrip(),
        "",
        f"`benchmarks/candidate_cost.py --queries {args.queries} --every {args.every} "
        f"--trials {args.trials}`: {len(rows)} test queries (every {args.every}-th), "
        f"{args.trials} trials each, the variants in one process, the order alternating; "
        "Ours w/o CAG as the timing race times it (`LatentTimer.without_cag`). "
        "ms per query, mean (median).",
        "",
        "| K | E and G | encoder | generator | check | total | total / zuko's | encoder / "
        "tensor E's |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for key, label in (("k1", "1"), ("k", str(k))):
        base = np.asarray(times["zuko", key]).sum(axis=1).mean()
        enc_tensor = np.asarray(times["kernel, tensor E", key])[:, 0].mean()
        for v in VARIANTS:
            a = 1e3 * np.asarray(times[v, key])
            cells = [f"{a[:, i].mean():.2f} ({np.median(a[:, i]):.2f})" for i in range(3)]
            total = a.sum(axis=1)
            ratio = total.mean() / (1e3 * base)
            enc = a[:, 0].mean() / (1e3 * enc_tensor)
            lines.append(
                f"| {label} | {v} | {' | '.join(cells)} | {total.mean():.2f} "
                f"({np.median(total):.2f}) | {ratio:.2f} | {enc:.2f} |"
            )
    per = 1e6 * np.asarray(times["kernel", "k1"])[:, 1].mean() / steps
    lines += [
        "",
        f"G's cost per posture, the kernel at K = 1 (one {steps}-waypoint line, the candidate "
        f"curve built in the clock): {per:.1f} µs.",
    ]
    s = {v: 1e3 * np.asarray(setup[v]) for v in VARIANTS}
    lines += [
        "",
        f"Condition set-up (`Planner.set_condition`'s features, {len(s['zuko'])} conditions): "
        f"zuko {s['zuko'].mean():.2f} ms, with the kernel {s['kernel'].mean():.2f} ms (mean).",
        "",
        "What the kernel changed (float32 rounding: its sums add in another order): "
        f"max |E(start, goal)| difference {diff['latent']:.1e} (latent cube), max generated "
        f"path difference {diff['path']:.1e} rad (K = 1 and the chosen K = {k} candidate); "
        f"queries with another chosen candidate: {diff['chosen']}, with other collision counts: "
        f"{diff['colliding']} (of {len(rows)}). E in NumPy (float64) against the tensor E: "
        f"max |E(start, goal)| difference {diff['tensor_latent']:.1e}, max path difference "
        f"{diff['tensor_path']:.1e} rad; {diff['tensor_passes']} of {2 * len(rows)} K = 1 and "
        f"K = {k} passes with another chosen candidate or other collision counts.",
        "",
        NOTES.replace("\n", " "),
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    t0 = time.perf_counter()
    main()
    print(f"{time.perf_counter() - t0:.0f} s")
