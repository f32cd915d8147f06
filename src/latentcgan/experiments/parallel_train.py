"""Train the stale ``train@<variant>`` stages side by side, then record them in ``dvc.lock``.

``dvc repro`` runs one stage at a time, and one training uses one core (``train.threads: 1``),
so on this 2-core machine half the CPU would idle through the longest part of ``make repro``.
This runs each stale train stage's own command (``sh pipeline/python.sh pipeline/train.py
<variant>``, exactly what ``dvc repro`` would run) in up to ``--jobs`` worker processes, longest
first, and then ``dvc commit``\\ s each finished stage, so that ``dvc.lock`` holds the same hashes
a sequential ``dvc repro`` would have written (training is seeded and single-threaded: the bytes
do not depend on what runs beside it). Each worker's output goes to
``checkpoints/<variant>/train.log``. Upstream stages must be up to date (``make repro`` runs
``dvc repro conditions collect path_targets`` first)::

    python -m latentcgan.experiments.parallel_train --jobs 2
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

import yaml

from latentcgan.errors import InputError


def train_variants(dvc_yaml: str | Path = "dvc.yaml") -> list[str]:
    """The ``foreach`` items of the ``train`` stage in ``dvc.yaml`` (a list of variants, or a
    mapping variant -> its per-variant deps and params: its keys)."""
    stages = (yaml.safe_load(Path(dvc_yaml).read_text()) or {}).get("stages") or {}
    items = (stages.get("train") or {}).get("foreach")
    if not isinstance(items, (list, dict)) or not items:
        raise InputError(
            f"{dvc_yaml}: expected a `train` stage with a foreach list or mapping of variants"
        )
    return [str(v) for v in items]


def dvc_status(*args: str, dvc: str = "dvc") -> dict:
    """``dvc status --json ARGS`` parsed: {stage: [changes]} of the changed stages."""
    out = subprocess.run([dvc, "status", "--json", *args], capture_output=True, text=True)
    if out.returncode != 0:
        raise InputError(f"dvc status failed: {out.stderr.strip() or out.stdout.strip()}")
    return json.loads(out.stdout or "{}")


def stale(variants: list[str]) -> list[str]:
    """The variants whose ``train@<variant>`` stage ``dvc status`` reports as changed."""
    changed = dvc_status(*[f"train@{v}" for v in variants])
    return [v for v in variants if f"train@{v}" in changed]


def costs(variants: list[str]) -> dict[str, float]:
    """Relative training cost of each variant from its resolved params (steps x per-step cost,
    measured in the default run on this 2-core machine: a two-trunk step 1, flow_pathdistill's
    flow + path-distillation step ~1.65, 8.0 against 4.85 steps/s), params.yaml read once."""
    from latentcgan.config import ModelParams, TrainParams, load_section, load_variants
    from latentcgan.learning.train import variant_model_params, variant_params

    ext = load_variants()
    train, model = load_section("train", TrainParams), load_section("model", ModelParams)
    out = {}
    for v in variants:
        params = variant_params(train, v, ext)
        flow = variant_model_params(model, v, ext).kind == "flow"
        per_step = 1.0 + (0.25 if params.lambda_path > 0 else 0.0) + (0.4 if flow else 0.0)
        out[v] = params.steps * per_step
    return out


def run_one(variant: str) -> tuple[str, int, float, Path]:
    log = Path("checkpoints") / variant / "train.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    # the stage's own command (dvc.yaml), run by this interpreter (pipeline/python.sh)
    env = {"LATENTCGAN_PYTHON": sys.executable, **os.environ}
    start = time.perf_counter()
    with open(log, "w") as f:
        rc = subprocess.run(
            ["sh", "pipeline/python.sh", "pipeline/train.py", variant],
            stdout=f,
            stderr=subprocess.STDOUT,
            env=env,
        ).returncode
    return variant, rc, time.perf_counter() - start, log


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m latentcgan.experiments.parallel_train",
        description="Run the stale train@<variant> DVC stages in parallel worker processes "
        "(longest first), then `dvc commit` them. Upstream stages must be up to date.",
    )
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        print(f"error: --jobs: expected >= 1, got {args.jobs}", file=sys.stderr)
        return 2
    try:
        todo = stale(train_variants())
        cost = costs(todo)
        todo.sort(key=cost.get, reverse=True)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not todo:
        print("parallel_train: every train stage is up to date")
        return 0
    print(
        f"parallel_train: {len(todo)} stale train stage(s), {args.jobs} at a time: "
        + ", ".join(todo)
    )
    failed = []
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        futures = [pool.submit(run_one, v) for v in todo]
        for future in as_completed(futures):
            variant, rc, seconds, log = future.result()
            print(
                f"  train@{variant}: {'ok' if rc == 0 else f'FAILED (exit {rc})'} "
                f"after {seconds / 60:.1f} min; log {log}"
            )
            if rc != 0:
                failed.append((variant, log))
                continue
            done = subprocess.run(["dvc", "commit", "--force", f"train@{variant}"])
            if done.returncode != 0:
                failed.append((variant, log))
    for variant, log in failed:
        tail = log.read_text().splitlines()[-15:] if log.is_file() else []
        print(
            f"error: train@{variant} failed; last lines of {log}:",
            *tail,
            sep="\n  ",
            file=sys.stderr,
        )
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
