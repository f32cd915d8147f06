"""Training-step benchmark: samples per second per profile, as a fraction of the matmul rate.

Run: ``.venv/bin/python benchmarks/train_step.py [--profiles tiny,cpu,paper,flow_pathdistill]
[--threads 1] [--steps N] [--probes threads2,two_runs,compile,batch [--probe-profile cpu]]``.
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

Throughput probes (issue 11: more steps per budget), for the one profile or variant named by
``--probe-profile``; each probe times its own 1-thread baseline in the same run, right before its
other rows, and quotes every row as ``ratio`` = samples/s over the baseline's (= the ratio of
steps/s where the batch is the same). Tables per probe; rows under ``probes`` in the JSON.

- ``threads2``: the step with ``torch.set_num_threads(2)`` instead of 1.
- ``two_runs``: two independent 1-thread training processes at once (spawned; each builds its
  own data and state and warms up, then both time their steps from a shared barrier): the rate of
  each and their sum, i.e. "2 threads in one run" (``threads2``) against "two runs".
- ``compile``: ``torch.compile`` on each network's ``condition_features`` and
  ``forward_features`` (what ``train_step`` calls), inductor backend; the first (compiling)
  steps are left out of the timing and reported as ``warmup_s``. A backend that fails gives a
  failed row with its error; if inductor fails, ``aot_eager`` is tried as a fallback row.
- ``batch``: ``train.batch_size`` x1, x2, x4 (512, 1024, 2048 for cpu; ``conditions_per_batch``
  as is), with the linearly scaled lr (lr x batch / baseline batch) recorded for information
  only: this measures throughput, not whether a larger batch trains as well per sample. That
  needs an experiment row, e.g. ``make experiment NAME=b1024 SET="-S train.batch_size=1024
  -S train.lr=0.002 -S train.steps=..."``.

Every time is the best of n steps (n: ``STEPS`` per profile, or ``--steps``); the mean rate
(``steps_per_second_mean``) is in the JSON rows of the probes too."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import multiprocessing
import platform
import time
from concurrent.futures import ProcessPoolExecutor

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
from latentcgan.errors import InputError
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


def synthetic_data() -> T.TrainingData:
    depth = np.random.default_rng(0).random((495, 60, 80))
    return T.prepare_data(synthetic_dataset(), depth, synthetic_path_targets())


def bench(name: str, data: T.TrainingData, steps: int, separate: bool = False) -> dict:
    """One profile's (or variant's) step rate; ``separate``: with one network call per loss
    term (``train._together`` off), the baseline of a flow's single concatenated call."""
    model_params, params = profile_params(name)
    together = T._together
    if separate:
        T._together = lambda net: False
    try:
        return _bench(name + ("/separate" if separate else ""), model_params, params, data, steps)
    finally:
        T._together = together


def _fresh_state(model_params: ModelParams, params: TrainParams) -> T.TrainState:
    state = T.init_state(model_params, params)
    for m in state.modules().values():
        m.train()
    return state


def _time_steps(state, params: TrainParams, data, steps: int, warmup: int = 0, start=None) -> dict:
    """``warmup`` untimed steps (their total time is ``warmup_s``), then best-of-``steps``
    step times; ``start``: a barrier to wait at between the two."""
    t0 = time.perf_counter()
    for _ in range(warmup):
        T.train_step(state, T.sample_batch(data, params, state.rng), params)
    warm = time.perf_counter() - t0
    if start is not None:
        start.wait()
    best, total = float("inf"), 0.0
    for _ in range(steps):
        batch = T.sample_batch(data, params, state.rng)
        t = time.perf_counter()
        T.train_step(state, batch, params)
        dt = time.perf_counter() - t
        best, total = min(best, dt), total + dt
    return {
        "step_ms_best": best * 1e3,
        "steps_per_second": 1 / best,
        "samples_per_second": params.batch_size / best,
        "steps_per_second_mean": steps / total,
        "warmup_s": warm,
    }


def _bench(name: str, model_params: ModelParams, params: TrainParams, data, steps: int) -> dict:
    state = _fresh_state(model_params, params)
    batch = T.sample_batch(data, params, state.rng)
    with FlopCounterMode(display=False) as counter:
        T.train_step(state, batch, params)  # also the warm-up step
    flops = counter.get_total_flops()
    timed = _time_steps(state, params, data, steps)
    return {
        "profile": name,
        "batch_size": params.batch_size,
        "conditions_per_batch": params.conditions_per_batch,
        "kind": model_params.kind,
        "trunk": list(model_params.trunk),
        **{k: timed[k] for k in ("step_ms_best", "steps_per_second", "samples_per_second")},
        "gflop_per_step": flops / 1e9,
        "achieved_gflops": flops * timed["steps_per_second"] / 1e9,
    }


# ------------------------------------------------------------------------------------ probes
PROBES = ("threads2", "two_runs", "compile", "batch")
COMPILE_WARMUP = 3  # steps: the first compiles, later ones may recompile for new shapes


@contextlib.contextmanager
def _num_threads(n: int):
    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _compile(state: T.TrainState, backend: str) -> None:
    """``torch.compile`` the methods ``train_step`` calls on each network, in place."""
    for m in state.modules().values():
        for method in ("condition_features", "forward_features"):
            setattr(m, method, torch.compile(getattr(m, method), backend=backend))


def _measure(
    label: str,
    name: str,
    data,
    steps: int,
    threads: int = 1,
    batch_factor: int = 1,
    backend: str | None = None,
    start=None,
) -> dict:
    """One probe row: ``name``'s step at ``threads`` threads, batch x ``batch_factor`` (lr
    scaled alike), compiled with ``backend``; a compile failure gives a row with ``failed``."""
    model_params, params = profile_params(name)
    batch_size = params.batch_size * batch_factor
    params = dataclasses.replace(params, batch_size=batch_size, lr=params.lr * batch_factor)
    row = {"label": label, "profile": name, "threads": threads, "batch_size": batch_size}
    row["lr"] = params.lr
    with _num_threads(threads):
        state = _fresh_state(model_params, params)
        if backend is None:
            return row | _time_steps(state, params, data, steps, warmup=1, start=start)
        try:
            _compile(state, backend)
            return row | _time_steps(state, params, data, steps, COMPILE_WARMUP, start)
        except Exception as exc:  # any compile error is the probe's finding
            return row | {"failed": f"{type(exc).__name__}: {str(exc).strip().splitlines()[0]}"}


_barrier = None  # the two_runs workers' start barrier (set by _init_worker)


def _init_worker(barrier) -> None:
    global _barrier
    _barrier = barrier


def _worker(name: str, steps: int, index: int) -> dict:
    return _measure(f"run {index + 1} of 2", name, synthetic_data(), steps, start=_barrier)


def _two_runs(name: str, steps: int) -> list[dict]:
    """Two spawned 1-thread processes that time their steps together; their rows and the sum."""
    ctx = multiprocessing.get_context("spawn")
    barrier = ctx.Barrier(2, timeout=600)  # a worker that dies before it breaks the other's wait
    with ProcessPoolExecutor(2, ctx, initializer=_init_worker, initargs=(barrier,)) as pool:
        rows = list(pool.map(_worker, [name] * 2, [steps] * 2, range(2)))
    total = {k: sum(r[k] for r in rows) for k in ("steps_per_second", "samples_per_second")}
    sum_row = {"label": "two runs, sum", "profile": name, "threads": 1}
    return [*rows, sum_row | {"batch_size": rows[0]["batch_size"]} | total]


def probe(kind: str, name: str, data, steps: int) -> list[dict]:
    """The rows of one probe, the 1-thread baseline first, each with ``ratio`` (samples/s over
    the baseline's; None for a failed row)."""
    rows = [_measure("baseline", name, data, steps)]
    if kind == "threads2":
        rows.append(_measure("2 threads", name, data, steps, threads=2))
    elif kind == "two_runs":
        rows += _two_runs(name, steps)
    elif kind == "compile":
        rows.append(_measure("compile (inductor)", name, data, steps, backend="inductor"))
        if "failed" in rows[-1]:
            label = "compile (aot_eager, fallback)"
            rows.append(_measure(label, name, data, steps, backend="aot_eager"))
    elif kind == "batch":
        rows += [_measure(f"batch x{f}", name, data, steps, batch_factor=f) for f in (2, 4)]
    else:
        raise ValueError(f"unknown probe {kind!r}")
    base = rows[0]["samples_per_second"]
    for r in rows:
        r["probe"] = kind
        r["ratio"] = r["samples_per_second"] / base if "samples_per_second" in r else None
    return rows


def print_probe(kind: str, rows: list[dict]) -> None:
    print(f"\nprobe {kind}: {rows[0]['profile']}, ratio = samples/s over the baseline's")
    print(
        "| row | threads | batch | lr | step ms (best) | steps/s | samples/s | warm-up s | ratio |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if "failed" in r:
            cells = f"failed: {r['failed']} | | | |"
        else:
            ms = f"{r['step_ms_best']:.1f}" if "step_ms_best" in r else ""
            warm = f"{r['warmup_s']:.1f}" if "warmup_s" in r else ""
            cells = (
                f"{ms} | {r['steps_per_second']:.2f} | {r['samples_per_second']:.0f} | {warm} | "
                f"{r['ratio']:.2f}x"
            )
        lr = f"{r['lr']:g}" if "lr" in r else ""
        print(f"| {r['label']} | {r['threads']} | {r.get('batch_size', '')} | {lr} | {cells} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profiles", default="tiny,cpu,paper", help="comma list; '' for none")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--steps", type=int, help="timed steps per row (default: STEPS)")
    parser.add_argument("--probes", default="", help=f"comma list of {', '.join(PROBES)}")
    parser.add_argument("--probe-profile", default="cpu", help="profile or variant of the probes")
    parser.add_argument("--out", default="benchmarks/results/train_step.json")
    args = parser.parse_args()
    profiles = [p for p in args.profiles.split(",") if p]
    probes = [p for p in args.probes.split(",") if p]
    if args.threads < 1:
        parser.error(f"--threads {args.threads}: must be at least 1")
    if args.steps is not None and args.steps < 1:
        parser.error(f"--steps {args.steps}: must be at least 1")
    for p in probes:
        if p not in PROBES:
            parser.error(f"--probes: unknown probe {p!r} (known: {', '.join(PROBES)})")
    for p in profiles + ([args.probe_profile] if probes else []):
        try:
            profile_params(p)
        except InputError as exc:
            parser.error(f"unknown profile or variant {p!r}: {exc}")
    torch.set_num_threads(args.threads)
    data = synthetic_data()
    peak = matmul_gflops()
    rows = []
    for p in profiles:
        rows.append(bench(p, data, args.steps or STEPS.get(p, 5)))
        if profile_params(p)[0].kind == "flow":
            rows.append(bench(p, data, args.steps or STEPS.get(p, 5), separate=True))
            rows[-2]["speedup"] = rows[-2]["steps_per_second"] / rows[-1]["steps_per_second"]
    for r in rows:
        r["fraction_of_matmul"] = r["achieved_gflops"] / peak
    print(f"float32 torch.mm 2048^2, {args.threads} thread(s): {peak:.1f} GFLOP/s")
    if rows:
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
    out = {
        "machine": platform.processor() or platform.machine(),
        "threads": args.threads,
        "matmul_gflops": peak,
        "rows": rows,
        "note": "best-of-n step times; the machine is shared, so medians would be noisier",
    }
    if probes:
        steps = args.steps or STEPS.get(args.probe_profile, 5)
        out["probes"] = {}
        for kind in probes:
            out["probes"][kind] = probe(kind, args.probe_profile, data, steps)
            print_probe(kind, out["probes"][kind])
    write_json(args.out, out)


if __name__ == "__main__":
    main()
