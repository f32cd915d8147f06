"""Data-parallel speed-up: training steps/s of N torchrun processes against 1, same global batch.

Run: ``.venv/bin/python benchmarks/train_ddp.py [--profile cpu] [--steps 200] [--nprocs 1,2]``.
For each N it launches ``torchrun --standalone --nproc_per_node N`` on this script's worker
mode, which runs the real ``train.train`` loop (gloo on CPU; ``--device cuda`` for NCCL, one GPU
per process) on the synthetic labelled postures of ``benchmarks/train_step.py`` with the
profile's model and train params (``steps`` from ``--steps``, one validation at the end, no
quality figures, no checkpoints), and reads rank 0's ``steps_per_second`` (the loop only, not the
start-up). Prints a table and writes ``benchmarks/results/train_ddp.json`` with the ratios.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def worker(args) -> None:
    sys.path.insert(0, str(HERE))
    from train_step import profile_params, synthetic_dataset

    from latentcgan.learning import train as T

    model_params, params = profile_params(args.profile)
    params = dataclasses.replace(
        params,
        steps=args.steps,
        validate_every=args.steps,
        validation_conditions=1,
        validation_samples=16,
        checkpoint_every=args.steps,
        quality_conditions=0,
        device=args.device,
    )
    out = Path(args.out)
    depth = np.random.default_rng(0).random((495, 60, 80)).astype(np.float32)
    result = T.train(
        model_params,
        params,
        "full",
        synthetic_dataset(),
        depth,
        out / "model.pt",
        None,
        out / "resume.pt",
    )
    if int(os.environ.get("RANK", "0")) == 0:
        (out / "result.json").write_text(json.dumps(result, default=str))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="cpu")
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--nprocs", default="1,2")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--out", default="benchmarks/results/train_ddp.json")
    parser.add_argument("--note", default="", help="what else ran on the machine")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args)
        return
    rows = []
    for n in [int(x) for x in args.nprocs.split(",")]:
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [
                sys.executable,
                "-m",
                "torch.distributed.run",
                "--standalone",
                "--nproc_per_node",
                str(n),
                __file__,
                "--worker",
                "--profile",
                args.profile,
                "--steps",
                str(args.steps),
                "--device",
                args.device,
                "--out",
                tmp,
            ]
            subprocess.run(cmd, check=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
            result = json.loads((Path(tmp) / "result.json").read_text())
        rows.append({"processes": n, "steps_per_second": result["steps_per_second"]})
    base = rows[0]["steps_per_second"]
    for r in rows:
        r["speedup"] = r["steps_per_second"] / base
    from train_step import profile_params

    model_params, params = profile_params(args.profile)
    print(
        f"profile {args.profile}: global batch {params.batch_size}, {args.steps} steps, "
        f"{args.device}, 1 thread per process"
    )
    print("| processes | steps/s | speed-up over 1 |")
    print("|---|---|---|")
    for r in rows:
        print(f"| {r['processes']} | {r['steps_per_second']:.2f} | {r['speedup']:.2f} |")
    from latentcgan.files import write_json

    write_json(
        args.out,
        {
            "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
            "profile": args.profile,
            "global_batch": params.batch_size,
            "trunk": list(model_params.trunk),
            "steps": args.steps,
            "device": args.device,
            "rows": rows,
            "note": args.note,
        },
    )


if __name__ == "__main__":
    main()
