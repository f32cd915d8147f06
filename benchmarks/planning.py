"""Planning benchmark: where the time of "Ours w/o CAG" goes, beside RRT-Connect, in one run.

Run: ``.venv/bin/python benchmarks/planning.py [--model models/full/model.pt] [--queries 12]``.
Without a trained checkpoint, ``--untrained`` builds the ``model`` section of params.yaml with
random weights (same shapes and FLOPs; only the collision verdicts differ). Prints a table and
writes ``benchmarks/results/planning.json``.

Per path of Ours w/o CAG (the straight latent line of ``--steps`` waypoints):
encoder (E at start and goal, condition features included), generator (G on the line, condition
features included), dense collision check of the generated path (step 0.01 rad); for 1 path at a
time and for a batch of K paths of K queries (one E and one G call). The generator's FLOPs per
path are counted from its layer shapes (2 x multiply-adds) and set against the machine's
measured matmul rate (one large float32 GEMM at the same thread count). RRT-Connect runs on the
same queries in the same process, seeded, with the project's defaults (simplification included).

Issue 23: beside it, the whole ``Planner.plan`` once per query (``plan`` section's repair
policy and shortening, CAG cap 5 s): median and mean, its shortening, ratios to RRT-Connect.

Issue 12: the per-query cost of the :class:`latentcgan.motion.planner.Planner` (condition
features cached per condition, one E call, one G call on all K x T codes, the cheap-first
check), for K = 1 and each ``--candidates`` K, median over the queries of each query's median
over ``--repeats``, set against RRT-Connect's median on the same queries (ratios), with the
success rate without CAG. ``--queries`` can be all test queries (``--queries 0``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from latentcgan.files import write_json
from latentcgan.hardware import machine_description
from latentcgan.planning.latent import (
    condition_gates,
    encode_postures,
    generate_paths,
    joint_array,
    latent_line,
)
from latentcgan.planning.repair import plan_ompl, segment_collisions
from latentcgan.world.scene import JOINT_LOWER, JOINT_UPPER, Condition, Scene


def median_time(fn, repeats: int) -> float:
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return float(np.median(out))


def trunk_flops(net: torch.nn.Module, postures: int) -> int:
    """2 x multiply-adds of the FC trunk (and its gating products) for ``postures`` inputs. A
    flow G (no trunk): every linear layer outside the condition branch once per posture (one
    pass of each hyper network: a lower bound)."""
    if not hasattr(net, "layers"):
        feats = {id(m) for m in net.features.modules()}
        linear = [m for m in net.modules() if isinstance(m, torch.nn.Linear) and id(m) not in feats]
        return 2 * sum(m.in_features * m.out_features for m in linear) * postures
    macs = sum(layer.in_features * layer.out_features for layer in net.layers)
    macs += net.out.in_features * net.out.out_features
    gated = sum(net.layers[g].out_features for g in net.gate_layers)
    return 2 * macs * postures + gated * postures


def feature_flops(net: torch.nn.Module) -> int:
    """2 x multiply-adds of one condition image through the conv branch and FC_obs heads."""
    total = 0
    x = torch.zeros(1, 1, 60, 80)

    def hook(module, inputs, output):
        nonlocal total
        if isinstance(module, torch.nn.Conv2d):
            k = module.kernel_size[0] * module.kernel_size[1] * module.in_channels
            total += 2 * k * output.numel()
        elif isinstance(module, torch.nn.Linear):
            total += 2 * module.in_features * module.out_features

    handles = [m.register_forward_hook(hook) for m in net.features.modules()]
    with torch.no_grad():
        net.features(x)
    for h in handles:
        h.remove()
    return total


def matmul_rate(threads: int, n: int = 1024, repeats: int = 5) -> float:
    """Measured float32 GEMM rate (FLOP/s) at this thread count."""
    torch.set_num_threads(threads)
    a, b = torch.randn(n, n), torch.randn(n, n)
    a @ b
    t = median_time(lambda: a @ b, repeats)
    return 2 * n**3 / t


def planner_costs(model, scene, depth, starts, goals, conds, args) -> dict:
    """Per K: median (over queries) of the per-query median wall time of Planner.propose, its
    parts, and the share of queries with a collision-free candidate (no CAG)."""
    import dataclasses

    from latentcgan.config import PlanParams, load_section
    from latentcgan.motion.planner import Planner

    out = {}
    plan = dataclasses.replace(load_section("plan", PlanParams), steps=args.steps, timeout_s=5.0)
    for k in args.candidates:
        planner = Planner(model, dataclasses.replace(plan, candidates=k), scene)
        per, parts, free, feats = [], {"encoder": [], "generator": [], "check": []}, 0, []
        whole, short = [], []
        last = None
        for i in range(len(starts)):
            if last is None or conds[i] != last or not np.array_equal(depth[i], depth[i - 1]):
                scene.set_condition(conds[i])
                planner.set_condition(depth=depth[i])
                feats.append(planner.condition_s)
                last = conds[i]
            planner.propose(starts[i], goals[i])  # first call at a condition: warm caches
            runs = [planner.propose(starts[i], goals[i]) for _ in range(args.repeats)]
            totals = [sum(r.seconds.values()) for r in runs]
            j = int(np.argsort(totals)[len(totals) // 2])
            per.append(totals[j])
            for key in parts:
                parts[key].append(runs[j].seconds[key])
            free += runs[0].free
            r = planner.plan(starts[i], goals[i])  # the whole planner, once (repair, shortening)
            whole.append(r.seconds["total"])
            short.append(r.seconds.get("shorten", 0.0))
        out[str(k)] = {
            "plan_median_ms": 1e3 * float(np.median(whole)),
            "plan_mean_ms": 1e3 * float(np.mean(whole)),
            "plan_shorten_median_ms": 1e3 * float(np.median(short)),
            "median_ms": 1e3 * float(np.median(per)),
            "mean_ms": 1e3 * float(np.mean(per)),
            "parts_median_ms": {key: 1e3 * float(np.median(v)) for key, v in parts.items()},
            "free_without_cag": free / len(starts),
            "condition_features_ms": 1e3 * float(np.median(feats)),
            "queries": len(starts),
        }
        print(f"K={k}: {out[str(k)]}")
    return out


def load(args):
    if args.untrained:
        from latentcgan.config import ModelParams, load_section
        from latentcgan.learning.models import build_model

        return build_model(load_section("model", ModelParams), seed=0), "untrained (params.yaml)"
    from latentcgan.learning.models import load_model

    return load_model(args.model), args.model


def queries_for(args, scene: Scene):
    """(depth (Q, 60, 80), starts, goals, conditions) from data/queries.npz or random postures."""
    path = Path("data/queries.npz")
    if path.is_file() and Path("data/conditions.npz").is_file():
        from latentcgan.files import load_npz
        from latentcgan.world.queries import load_queries

        q = load_queries(path).of_split("test")
        rows = np.arange(len(q) if args.queries == 0 else min(args.queries, len(q)))
        depth = load_npz("data/conditions.npz")["depth"][q.condition_index[rows]]
        conds = [Condition(*map(float, c)) for c in q.condition[rows]]
        return depth, q.start[rows], q.goal[rows], conds, "data/queries.npz (test)"
    rng = np.random.default_rng(0)
    cond = Condition(0.65, 0.0, 0.55)
    scene.set_condition(cond)
    free = []
    while len(free) < 2 * args.queries:
        x = rng.uniform(JOINT_LOWER, JOINT_UPPER)
        if scene.is_free(x):
            free.append(x)
    free = np.array(free)
    depth = np.repeat(scene.depth_image()[None], args.queries, axis=0)
    return depth, free[::2], free[1::2], [cond] * args.queries, "random free postures"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=None, help="default: models/<plan.variant>/model.pt")
    parser.add_argument("--untrained", action="store_true")
    parser.add_argument("--queries", type=int, default=12, help="0 = every test query")
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 8, 32])
    parser.add_argument("--candidates", type=int, nargs="+", default=[1, 16])
    parser.add_argument("--out", default="benchmarks/results/planning.json")
    parser.add_argument("--note", default="", help="what else ran on the machine")
    args = parser.parse_args()
    if args.model is None:
        from latentcgan.config import PlanParams, load_section

        args.model = f"models/{load_section('plan', PlanParams).variant}/model.pt"
    torch.set_num_threads(args.threads)
    model, model_name = load(args)
    scene = Scene()
    depth, starts, goals, conds, source = queries_for(args, scene)
    nq = len(starts)
    planner_rows = planner_costs(model, scene, depth, starts, goals, conds, args)
    one = torch.zeros(1, dtype=torch.long)

    def encoder_one(i):
        gates = condition_gates(model.encoder, depth[i])
        return encode_postures(model.encoder, np.stack([starts[i], goals[i]]), gates, one.repeat(2))

    z_all = [encoder_one(i).clamp(0, 1) for i in range(nq)]

    def generator_one(i):
        gates = condition_gates(model.generator, depth[i])
        with torch.no_grad():
            z = z_all[i]
            return generate_paths(
                model.generator, latent_line(z[:1], z[1:], args.steps), gates, one
            )

    paths = [joint_array(generator_one(i)[0]) for i in range(nq)]

    def check_one(i):
        scene.set_condition(conds[i])
        return segment_collisions(scene, paths[i])

    single = {
        "encoder_ms": 1e3
        * np.median([median_time(lambda i=i: encoder_one(i), args.repeats) for i in range(nq)]),
        "generator_ms": 1e3
        * np.median([median_time(lambda i=i: generator_one(i), args.repeats) for i in range(nq)]),
        "check_ms": 1e3 * np.median([median_time(lambda i=i: check_one(i), 1) for i in range(nq)]),
    }
    single["total_ms"] = single["encoder_ms"] + single["generator_ms"] + single["check_ms"]
    checks = [check_one(i)[2] for i in range(nq)]
    batched = {}
    for k in args.batches:
        rows = np.arange(k) % nq
        index = torch.arange(k)

        def enc_batch(rows=rows, index=index):
            gates = condition_gates(model.encoder, depth[rows])
            x = np.concatenate([starts[rows], goals[rows]])
            return encode_postures(model.encoder, x, gates, torch.cat([index, index]))

        zb = enc_batch().clamp(0, 1)

        def gen_batch(rows=rows, index=index, zb=zb, k=k):
            gates = condition_gates(model.generator, depth[rows])
            with torch.no_grad():
                return generate_paths(
                    model.generator, latent_line(zb[:k], zb[k:], args.steps), gates, index
                )

        batched[k] = {
            "encoder_ms_per_path": 1e3 * median_time(enc_batch, args.repeats) / k,
            "generator_ms_per_path": 1e3 * median_time(gen_batch, args.repeats) / k,
        }
    g = model.generator
    gen_flops = trunk_flops(g, args.steps) + feature_flops(g)
    rate = matmul_rate(args.threads)
    torch.set_num_threads(args.threads)
    rrt = []
    for i in range(nq):
        scene.set_condition(conds[i])
        r = plan_ompl(scene, starts[i], goals[i], "rrtconnect", timeout_s=10.0, seed=i)
        rrt.append((r.time_s, r.solve_s, r.checks, r.solved))
    rrt_med = (
        float(np.median([t for t, _, _, ok in rrt if ok])) * 1e3 if any(x[3] for x in rrt) else None
    )
    rrt_solve_med = float(np.median([s for _, s, _, ok in rrt if ok])) * 1e3 if rrt_med else None
    best_batch = max(batched)
    ours_batched = (
        batched[best_batch]["encoder_ms_per_path"]
        + batched[best_batch]["generator_ms_per_path"]
        + single["check_ms"]
    )
    for row in planner_rows.values():
        row["ratio_to_rrtconnect_median"] = row["median_ms"] / rrt_med if rrt_med else None
        row["plan_ratio_to_rrtconnect_median"] = (
            row["plan_median_ms"] / rrt_med if rrt_med else None
        )
        rrt_mean = float(np.mean([t for t, _, _, ok in rrt if ok])) * 1e3 if rrt_med else None
        row["plan_ratio_to_rrtconnect_mean"] = row["plan_mean_ms"] / rrt_mean if rrt_mean else None
    result = {
        "planner_per_query": planner_rows,
        "load": args.note,
        "machine": machine_description(args.threads),
        "model": model_name,
        "queries": nq,
        "query_source": source,
        "steps": args.steps,
        "ours_wo_cag_single": single,
        "ours_wo_cag_batched": {str(k): v for k, v in batched.items()},
        "dense_check_postures_median": float(np.median(checks)),
        "generator_flops_per_path": gen_flops,
        "generator_trunk_flops_per_path": trunk_flops(g, args.steps),
        "matmul_rate_gflops": rate / 1e9,
        "generator_achieved_gflops_single": gen_flops / (single["generator_ms"] / 1e3) / 1e9,
        "generator_fraction_of_matmul_rate_single": gen_flops
        / (single["generator_ms"] / 1e3)
        / rate,
        "generator_fraction_of_matmul_rate_batched": gen_flops
        / (batched[best_batch]["generator_ms_per_path"] / 1e3)
        / rate,
        "rrtconnect_median_ms": rrt_med,
        "rrtconnect_solve_only_median_ms": rrt_solve_med,
        "rrtconnect_solved": int(sum(x[3] for x in rrt)),
        "rrtconnect_median_checks": float(np.median([c for _, _, c, _ in rrt])),
        "ratio_ours_single_over_rrtconnect": single["total_ms"] / rrt_med if rrt_med else None,
        f"ratio_ours_batch{best_batch}_over_rrtconnect": ours_batched / rrt_med
        if rrt_med
        else None,
    }
    write_json(args.out, result)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
