"""Issue 25 (7): do pinned CPU kernels give a training the same bytes whatever the CPU offers?

Run: ``.venv/bin/python benchmarks/cpu_determinism.py [--part bytes|speed|all] [--steps 10]
[--speed-steps 60] [--rounds 2] [--variant full]``. Prints tables and writes
``benchmarks/results/cpu_determinism_<part>.json``; the figures of the last run are in
``reports/cpu_determinism.md``.

Each row is one training in its own process (the variables are read when torch and its
libraries load): the real ``learning.train.train`` with the CPU profile's networks and train
params from ``params.yaml`` (the ``--variant``'s overrides), ``--steps`` steps on
``data/dataset`` (validation once at the end, no quality set, no DVCLive), one thread; the row
gives the md5 of the ``model.pt`` it writes, the capability torch reports and the steps/s.

Three libraries pick their kernels by what the CPU offers: ATen's vectorised kernels
(``ATEN_CPU_CAPABILITY``: default = no SIMD, avx2, avx512), MKL's BLAS (instruction set cap
``MKL_ENABLE_INSTRUCTIONS``; conditional numerical reproducibility ``MKL_CBWR``: one code path
whatever the CPU) and oneDNN's convolutions (``ONEDNN_MAX_CPU_ISA``). A machine without AVX-512
is simulated on this one (AMD EPYC, AVX-512) by capping all three at AVX2; each cap alone shows
which library moves the bytes. A pin sets the same variables (to a level every x86-64 server of
this kind has), so pinned on either "machine" is the same setting: the rows check that no other
capability-dependent code is on the training path, and what the pin costs in steps/s
(``--speed-steps`` steps, unpinned and each pin, one after another in one run).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: A CPU without AVX-512 (simulated here by capping every dispatcher at AVX2).
AVX2_MACHINE = {
    "ATEN_CPU_CAPABILITY": "avx2",
    "MKL_ENABLE_INSTRUCTIONS": "AVX2",
    "ONEDNN_MAX_CPU_ISA": "AVX2",
}
PINS = {
    "avx2": {
        "ATEN_CPU_CAPABILITY": "avx2",
        "MKL_CBWR": "AVX2,STRICT",
        "ONEDNN_MAX_CPU_ISA": "AVX2",
    },
    "default": {
        "ATEN_CPU_CAPABILITY": "default",
        "MKL_CBWR": "COMPATIBLE,STRICT",
        "ONEDNN_MAX_CPU_ISA": "SSE41",
    },
}
KNOBS = ("ATEN_CPU_CAPABILITY", "MKL_ENABLE_INSTRUCTIONS", "MKL_CBWR", "ONEDNN_MAX_CPU_ISA")

#: (name, machine, pin or extra variables): the byte rows
ROWS = [
    ("unpinned, this CPU (avx512)", {}, {}),
    ("unpinned, this CPU again", {}, {}),
    ("unpinned, avx2 machine", AVX2_MACHINE, {}),
    ("only ATen capped at avx2", {}, {"ATEN_CPU_CAPABILITY": "avx2"}),
    ("only MKL capped at AVX2", {}, {"MKL_ENABLE_INSTRUCTIONS": "AVX2"}),
    ("only oneDNN capped at AVX2", {}, {"ONEDNN_MAX_CPU_ISA": "AVX2"}),
    ("pinned avx2, this CPU", {}, PINS["avx2"]),
    ("pinned avx2, avx2 machine", AVX2_MACHINE, PINS["avx2"]),
    ("pinned default, this CPU", {}, PINS["default"]),
    ("pinned default, avx2 machine", AVX2_MACHINE, PINS["default"]),
]


def child(steps: int, variant: str, out: Path) -> dict:
    """One training in this process (its environment already set); its model's md5."""
    import torch

    from latentcgan.config import ModelParams, TrainParams, load_section, load_variants
    from latentcgan.files import load_npz
    from latentcgan.learning.train import train
    from latentcgan.world.dataset import load_dataset

    params = dataclasses.replace(
        load_section("train", TrainParams),
        steps=steps,
        ablation_steps=steps,
        threads=1,
        validate_every=steps,
        checkpoint_every=steps + 1,
        quality_conditions=0,
        validation_conditions=1,
        validation_samples=16,
    )
    ext = load_variants()
    if variant in ext:  # the variant's own step count would override ours
        ext = {**ext, variant: {**ext[variant], "steps": steps}}
    targets = load_npz("data/path_targets.npz") if Path("data/path_targets.npz").is_file() else None
    start = time.perf_counter()
    metrics = train(
        load_section("model", ModelParams),
        params,
        variant,
        load_dataset("data/dataset"),
        load_npz("data/conditions.npz")["depth"],
        out_model=out / "model.pt",
        log_dir=None,
        checkpoint=out / "resume.pt",
        path_targets=targets,
        extensions=ext,
    )
    return {
        "md5": hashlib.md5((out / "model.pt").read_bytes()).hexdigest(),
        "capability": torch.backends.cpu.get_cpu_capability(),
        "steps_per_second": metrics["steps_per_second"],
        "seconds": time.perf_counter() - start,
    }


def run_row(env_vars: dict, steps: int, variant: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in KNOBS}
    env.update(env_vars, PYTHONPATH="src", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, __file__, "--child", tmp, "--steps", str(steps)]
        proc = subprocess.run([*cmd, "--variant", variant], env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        return {"error": (proc.stderr.strip().splitlines() or ["?"])[-1]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", choices=("bytes", "speed", "all"), default="all")
    ap.add_argument("--steps", type=int, default=10, help="training steps of the byte rows")
    ap.add_argument("--speed-steps", type=int, default=60, help="steps of the speed rows")
    ap.add_argument("--rounds", type=int, default=2, help="unpinned / avx2 alternations")
    ap.add_argument("--variant", default="full")
    ap.add_argument("--out", help="default: benchmarks/results/cpu_determinism_<part>.json")
    ap.add_argument("--child", metavar="DIR", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args.steps, args.variant, Path(args.child))))
        return

    import platform

    from latentcgan.files import write_json
    from latentcgan.hardware import machine_description

    out = {"machine": machine_description(1), "python": platform.python_version()}
    out.update(variant=args.variant, part=args.part)
    if args.part in ("bytes", "all"):
        out.update(steps=args.steps, **byte_rows(args.steps, args.variant))
    if args.part in ("speed", "all"):
        speed = speed_rows(args.speed_steps, args.variant, args.rounds)
        out.update(speed_steps=args.speed_steps, rounds=args.rounds, speed=speed)
    write_json(args.out or f"benchmarks/results/cpu_determinism_{args.part}.json", out)


def byte_rows(steps: int, variant: str) -> dict:
    rows = []
    print(f"{variant}, {steps} steps per row, each in its own process")
    print("| row | variables | capability | model.pt md5 | steps/s |\n|---|---|---|---|---|")
    for name, machine, extra in ROWS:
        env_vars = {**machine, **extra}
        r = {"row": name, "env": env_vars, **run_row(env_vars, steps, variant)}
        rows.append(r)
        shown = " ".join(f"{k}={v}" for k, v in env_vars.items()) or "(none)"
        print(
            f"| {name} | {shown} | {r.get('capability', '-')} | {r.get('md5', r.get('error'))} "
            f"| {r.get('steps_per_second', float('nan')):.2f} |",
            flush=True,
        )
    by = {r["row"]: r.get("md5") for r in rows}
    verdict = {
        "unpinned_run_to_run_same": by[ROWS[0][0]] == by[ROWS[1][0]],
        "unpinned_same_across_capability": by[ROWS[0][0]] == by[ROWS[2][0]],
        "pinned_avx2_same_across_capability": by[ROWS[6][0]] == by[ROWS[7][0]],
        "pinned_default_same_across_capability": by[ROWS[8][0]] == by[ROWS[9][0]],
        "pinned_avx2_same_as_unpinned": by[ROWS[6][0]] == by[ROWS[0][0]],
    }
    print(json.dumps(verdict, indent=1))
    return {"rows": rows, "verdict": verdict}


def speed_rows(steps: int, variant: str, rounds: int) -> list[dict]:
    """Unpinned and the avx2 pin alternately (``rounds`` times), then the default pin once, one
    process after another: steps/s, and each pinned row's ratio to the unpinned row before it
    (the machine is shared: the alternation spreads its load over both)."""
    speed = []
    for i in range(rounds):
        for name, pin in (("unpinned", {}), ("pinned avx2", PINS["avx2"])):
            speed.append({"row": name, "round": i + 1, **run_row(pin, steps, variant)})
    speed.append(
        {"row": "pinned default", "round": rounds, **run_row(PINS["default"], steps, variant)}
    )
    print(f"\n{variant}, {steps} steps per run: steps/s, ratio to the unpinned run before it")
    print("| run | round | steps/s | ratio |\n|---|---|---|---|")
    base = float("nan")
    for r in speed:
        rate = r.get("steps_per_second") or float("nan")
        if r["row"] == "unpinned":
            base = rate
        r["ratio"] = rate / base
        print(f"| {r['row']} | {r['round']} | {rate:.2f} | {r['ratio']:.3f} |", flush=True)
    return speed


if __name__ == "__main__":
    main()
