"""Run the stale DVC stages side by side, in dependency order, then record each in ``dvc.lock``.

``dvc repro`` runs one stage at a time, and the stages after the trainings (``evaluate@*``,
``curves@*``, ``curves_joint``, ``table1``, ``optimize``, ``timing``, ``export``, ``report``:
~21 min one at a time in a fresh clone's ``make repro``) use one core each and mostly do not
depend on each other. This takes the stages ``dvc status`` reports as changed and every stage
downstream of them (DVC's own graph, ``dvc.yaml`` resolved by DVC), and runs each, once the
stages it depends on are done, by its own resolved command in its working directory with the
environment ``dvc repro`` gives it (``DVC_ROOT``, ``DVC_STAGE``), up to ``--jobs`` at a time,
longest first among those ready. Then it ``dvc commit --force``\\ s the stage, so ``dvc.lock``
holds what a sequential ``dvc repro`` would have written: the same commands on the same inputs,
and the stages are seeded (their bytes do not depend on what runs beside them; the wall-clock
figures differ as between any two runs, and ``timing`` measures Table 3 with the other core
busy). As ``dvc repro`` does, a stage whose inputs are unchanged once its upstream stages ran
is skipped, and a stage's directory outputs are removed before it runs (its file outputs are
replaced when it succeeds, so a failing stage leaves them in place); a failed stage's
downstream stages are not run. Each stage's output goes to ``checkpoints/stages/<stage>.log``::

    python -m latentcgan.experiments.parallel_stages --jobs 2

``make repro`` runs it after ``parallel_train`` (the trainings), then ``dvc repro`` (nothing
left to do unless a stage failed).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

from latentcgan.errors import InputError
from latentcgan.experiments.parallel_train import dvc_status

#: Rough minutes of the long stages in the default run (reports/timings.md, one at a time on
#: this 2-core machine): the ready stages start longest first, so the longest chain ends first.
MINUTES = {"optimize": 15.0, "timing": 6.0, "curves@flow_pathdistill": 4.0, "export": 3.0}

_DVC = threading.Lock()  # one dvc command at a time (each takes the repository's lock)


@dataclass(frozen=True)
class StageJob:
    """One stage of ``dvc.yaml`` as ``dvc repro`` would run it."""

    name: str
    """DVC's address: ``evaluate@full``, ``table1``."""
    cmd: str
    """The resolved command (``${item}`` and params interpolated)."""
    wdir: str
    dir_outs: tuple[str, ...]
    """Outputs that are directories now and not ``persist`` (removed before the run)."""
    upstream: frozenset[str]
    """Stages whose outputs it depends on."""


def pipeline(root: str | Path = ".") -> dict[str, StageJob]:
    """Every stage with a command, from DVC's own index of ``root``."""
    from dvc.exceptions import DvcException
    from dvc.repo import Repo

    try:
        with Repo(str(root)) as repo:
            graph = repo.index.graph  # edges: stage -> a stage it depends on
            jobs = {}
            for stage in repo.index.stages:
                if not stage.cmd:
                    continue
                dirs = tuple(
                    str(o.fs_path) for o in stage.outs if not o.persist and Path(o.fs_path).is_dir()
                )
                upstream = frozenset(s.addressing for s in graph.successors(stage) if s.cmd)
                jobs[stage.addressing] = StageJob(
                    stage.addressing, stage.cmd, str(stage.wdir), dirs, upstream
                )
    except DvcException as exc:
        raise InputError(f"dvc.yaml of {Path(root).resolve()}: {exc}") from None
    return jobs


def downstream_closure(jobs: dict[str, StageJob], names: set[str]) -> set[str]:
    """``names`` and every stage that depends on one of them, directly or not."""
    out = set(names)
    grew = True
    while grew:
        more = {n for n, j in jobs.items() if n not in out and j.upstream & out}
        out |= more
        grew = bool(more)
    return out


def _changed(name: str, dvc: str) -> bool:
    with _DVC:
        return name in dvc_status(name, dvc=dvc)


def _log_path(name: str) -> Path:
    return Path("checkpoints") / "stages" / f"{name.replace('@', '_')}.log"


def run_stage(job: StageJob) -> tuple[str, int, float, Path]:
    """Run one stage's command as ``dvc repro`` does (its shell, directory and environment)."""
    for d in job.dir_outs:
        shutil.rmtree(d, ignore_errors=True)
    log = _log_path(job.name)
    log.parent.mkdir(parents=True, exist_ok=True)
    env = {"LATENTCGAN_PYTHON": sys.executable, **os.environ}  # pipeline/python.sh: this one
    env.update(DVC_ROOT=str(Path.cwd()), DVC_STAGE=job.name)
    start = time.perf_counter()
    with open(log, "w") as f:
        rc = subprocess.run(
            job.cmd, shell=True, cwd=job.wdir, env=env, stdout=f, stderr=subprocess.STDOUT
        ).returncode
    return job.name, rc, time.perf_counter() - start, log


def run(jobs_at_once: int = 2, dvc: str = "dvc", dry: bool = False) -> int:
    """Run the stale stages and their downstream ones; 0 when all succeeded, 1 when one failed.
    ``dry``: only print them (changed ones first), run nothing."""
    jobs = pipeline()
    with _DVC:
        changed = set(dvc_status(dvc=dvc)) & set(jobs)
    todo = downstream_closure(jobs, changed)
    if not todo:
        print("parallel_stages: every stage is up to date")
        return 0
    print(
        f"parallel_stages: {len(changed)} changed stage(s), {len(todo)} with those downstream, "
        f"{jobs_at_once} at a time"
    )
    if dry:
        print("  changed:", *sorted(changed))
        print("  downstream:", *sorted(todo - changed))
        return 0
    finished, failed, blocked = set(), [], set()
    pending = set(todo)
    running = {}
    with ThreadPoolExecutor(max_workers=jobs_at_once) as pool:
        while pending or running:
            bad = {name for name, _ in failed} | blocked
            for name in sorted(pending):
                if jobs[name].upstream & bad:
                    pending.discard(name)
                    blocked.add(name)
            ready = [n for n in pending if not (jobs[n].upstream & todo) - finished]
            ready.sort(key=lambda n: (-MINUTES.get(n, 1.0), n))
            for name in ready:
                if len(running) >= jobs_at_once:
                    break
                pending.discard(name)
                if not _changed(name, dvc):
                    print(f"  {name}: up to date once its inputs were made, skipped")
                    finished.add(name)
                    continue
                running[pool.submit(run_stage, jobs[name])] = name
            if not running:
                continue
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                running.pop(future)
                name, rc, seconds, log = future.result()
                ok = rc == 0
                if ok:
                    with _DVC:
                        ok = subprocess.run([dvc, "commit", "--force", name]).returncode == 0
                print(
                    f"  {name}: {'ok' if ok else f'FAILED (exit {rc})'} after "
                    f"{seconds / 60:.1f} min; log {log}"
                )
                if ok:
                    finished.add(name)
                else:
                    failed.append((name, log))
    for name, log in failed:
        tail = log.read_text().splitlines()[-15:] if log.is_file() else []
        print(f"error: {name} failed; last lines of {log}:", *tail, sep="\n  ", file=sys.stderr)
    if blocked:
        print(f"not run (upstream failed): {', '.join(sorted(blocked))}", file=sys.stderr)
    return 1 if failed else 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m latentcgan.experiments.parallel_stages",
        description="Run the changed DVC stages and those downstream of them, --jobs at a time "
        "in dependency order, each `dvc commit`ted when done (as `dvc repro` records it).",
    )
    ap.add_argument("--jobs", type=int, default=2, help="stages at a time (default 2)")
    ap.add_argument("--dry", action="store_true", help="say what would run, run nothing")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        print(f"error: --jobs: expected >= 1, got {args.jobs}", file=sys.stderr)
        return 2
    try:
        return run(args.jobs, dry=args.dry)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
