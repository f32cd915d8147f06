"""Training-step benchmark: samples per second per profile, as a fraction of the matmul rate.

Run: ``.venv/bin/python benchmarks/train_step.py [--profiles tiny,cpu,paper,flow_pathdistill]
[--threads 1]``.
Prints a table and writes ``benchmarks/results/train_step.json``. Each profile's model and train
params (``params.yaml`` with ``profiles/<name>.yaml`` overlaid; ``cpu`` is params.yaml itself) run
real ``train.train_step`` calls on synthetic labelled postures (no dataset needed). FLOPs per step
are counted by ``torch.utils.flop_counter`` on one step; the machine's float32 rate is measured in
the same run with a large ``torch.mm`` on the same thread count. Samples = free postures per
step (``train.batch_size``; each step also sees as many colliding postures and codes).

A name from ``variants`` in params.yaml (``flow_pathdistill``) is the cpu profile with that
variant's overrides, with synthetic path targets where it distils paths. For a flow variant the
same process also times its baseline, ``<name>/separate``: the G/E step with one network call per
loss term (the trunks' way, which batch norm needs) instead of one call on their concatenation;
``speedup`` is the ratio of the two steps/s.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from latentcgan.config import (
    ModelParams,
    TrainParams,
    from_mapping,
    load_raw,
    load_variants,
    merge,
)
from latentcgan.files import write_json
from latentcgan.learning import train as T
from latentcgan.world.conditions import conditions
from latentcgan.world.dataset import Dataset

STEPS = {"tiny": 30, "cpu": 15, "paper": 3}


def synthetic_dataset(n: int = 4000, seed: int = 0) -> Dataset:
    """Random postures with random labels for the 138 training conditions (timing only)."""
    rng = np.random.default_rng(seed)
    c = len(conditions("train"))
    x = rng.random((n, 6))
    from latentcgan.world.scene import unscale_joints

    return Dataset(
        joints=unscale_joints(x),
        joints_scaled=x.astype(np.float32),
        self_collision=rng.random(n) < 0.2,
        env_collision=rng.random(n) < 0.2,
        env_clearance=rng.random(n).astype(np.float32) * 0.15,
        shelf_collision=rng.random((n, c)) < 0.1,
        clearance=(rng.random((n, c)) * 0.3 - 0.05).astype(np.float32),
        condition_index=np.array([g.index for g in conditions("train")]),
    )


def synthetic_path_targets(n: int = 2000, points: int = 17, seed: int = 0) -> dict:
    """Random start/goal pairs on the training conditions with straight joint-space targets."""
    from latentcgan.world.scene import unscale_joints

    rng = np.random.default_rng(seed)
    index = np.array([g.index for g in conditions("train")])
    a, b = rng.random((n, 6)), rng.random((n, 6))
    t = np.linspace(0.0, 1.0, points)[None, :, None]
    return {
        "condition_index": rng.choice(index, n),
        "start": unscale_joints(a),
        "goal": unscale_joints(b),
        "targets": unscale_joints(a[:, None] + t * (b - a)[:, None]),
    }


def profile_params(name: str) -> tuple[ModelParams, TrainParams]:
    raw = load_raw()
    variants = load_variants()
    model = from_mapping(ModelParams, "model", raw["model"])
    train = from_mapping(TrainParams, "train", raw["train"])
    if name in variants:
        return T.variant_model_params(model, name, variants), T.variant_params(
            train, name, variants
        )
    if name != "cpu":
        raw = merge(raw, load_raw(f"profiles/{name}.yaml"))
    return from_mapping(ModelParams, "model", raw["model"]), from_mapping(
        TrainParams, "train", raw["train"]
    )


def matmul_gflops(n: int = 2048, repeats: int = 5) -> float:
    a, b = torch.rand(n, n), torch.rand(n, n)
    torch.mm(a, b)
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        torch.mm(a, b)
        best = min(best, time.perf_counter() - t)
    return 2 * n**3 / best / 1e9


def bench(name: str, data: T.TrainingData, separate: bool = False) -> dict:
    """One profile's (or variant's) step rate; ``separate``: with one network call per loss
    term (``train._together`` off), the baseline of a flow's single concatenated call."""
    model_params, params = profile_params(name)
    together = T._together
    if separate:
        T._together = lambda net: False
    try:
        return _bench(name + ("/separate" if separate else ""), model_params, params, data)
    finally:
        T._together = together


def _bench(name: str, model_params: ModelParams, params: TrainParams, data) -> dict:
    state = T.init_state(model_params, params)
    for m in state.modules().values():
        m.train()
    batch = T.sample_batch(data, params, state.rng)
    with FlopCounterMode(display=False) as counter:
        T.train_step(state, batch, params)
    flops = counter.get_total_flops()
    n = STEPS.get(name, 5)
    best = float("inf")
    for _ in range(n):
        batch = T.sample_batch(data, params, state.rng)
        t = time.perf_counter()
        T.train_step(state, batch, params)
        best = min(best, time.perf_counter() - t)
    return {
        "profile": name,
        "batch_size": params.batch_size,
        "conditions_per_batch": params.conditions_per_batch,
        "kind": model_params.kind,
        "trunk": list(model_params.trunk),
        "step_ms_best": best * 1e3,
        "steps_per_second": 1 / best,
        "samples_per_second": params.batch_size / best,
        "gflop_per_step": flops / 1e9,
        "achieved_gflops": flops / best / 1e9,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profiles", default="tiny,cpu,paper")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", default="benchmarks/results/train_step.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    depth = np.random.default_rng(0).random((495, 60, 80))
    data = T.prepare_data(synthetic_dataset(), depth, synthetic_path_targets())
    peak = matmul_gflops()
    rows = []
    for p in args.profiles.split(","):
        rows.append(bench(p, data))
        if profile_params(p)[0].kind == "flow":
            rows.append(bench(p, data, separate=True))
            rows[-2]["speedup"] = rows[-2]["steps_per_second"] / rows[-1]["steps_per_second"]
    for r in rows:
        r["fraction_of_matmul"] = r["achieved_gflops"] / peak
    print(f"float32 torch.mm 2048^2, {args.threads} thread(s): {peak:.1f} GFLOP/s")
    print(
        "| profile | batch | step ms (best) | steps/s | samples/s | GFLOP/step | GFLOP/s "
        "| of matmul | speedup |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        speedup = f"{r['speedup']:.2f}x" if "speedup" in r else ""
        print(
            f"| {r['profile']} | {r['batch_size']} | {r['step_ms_best']:.1f} | "
            f"{r['steps_per_second']:.2f} | {r['samples_per_second']:.0f} | "
            f"{r['gflop_per_step']:.3f} | {r['achieved_gflops']:.2f} | "
            f"{r['fraction_of_matmul']:.1%} | {speedup} |"
        )
    write_json(
        args.out,
        {
            "machine": platform.processor() or platform.machine(),
            "threads": args.threads,
            "matmul_gflops": peak,
            "rows": rows,
            "note": "best-of-n step times; the machine is shared, so medians would be noisier",
        },
    )


if __name__ == "__main__":
    main()
