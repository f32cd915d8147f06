"""A profile's own workspace: ``make repro PROFILE=<name>`` runs there, never in the checkout.

``.profiles/<name>/`` (ignored by git and DVC) is a copy of the checkout's files (``git ls-files
--cached --others --exclude-standard``: everything but the ignored outputs) with
``profiles/<name>.yaml`` merged into its ``params.yaml``, its own git repository (DVC and
DVCLive want one) and the checkout's DVC cache (``.dvc/config.local``: a stage whose inputs the
profile leaves alone, e.g. ``conditions``, comes back from DVC's run cache). The pipeline runs
in it exactly as ``make repro`` runs in the checkout; its report stays there
(``.profiles/<name>/reports/REPORT.md``). The checkout's ``models/``, ``reports/``,
``metrics/``, ``dvc.lock`` and ``params.yaml`` are never written.

Run again, the workspace is brought up to date with the checkout's files, except its own
results (``dvc.lock`` and every output it lists), so DVC reruns only what changed since (an
interrupted training resumes from the workspace's ``checkpoints/``)::

    python -m latentcgan.experiments.profile_workspace prepare tiny   # prints the folder
    make -C .profiles/tiny pipeline VENV=$PWD/.venv                   # what make repro runs
    python -m latentcgan.experiments.profile_workspace report tiny    # says where things are
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import yaml

from latentcgan.config import PARAMS_FILE, load_raw, merge
from latentcgan.errors import InputError
from latentcgan.files import write_text

FOLDER = ".profiles"
_GIT_ID = ["-c", "user.name=latentcgan", "-c", "user.email=latentcgan@localhost"]


def profile_file(name: str, root: Path) -> Path:
    """``profiles/<name>.yaml`` of the checkout, or :class:`InputError` naming the profiles."""
    path = root / "profiles" / f"{name}.yaml"
    if not name or "/" in name or not path.is_file():
        known = sorted(p.stem for p in (root / "profiles").glob("*.yaml"))
        raise InputError(f"PROFILE={name!r}: expected one of {', '.join(known)} (profiles/*.yaml)")
    return path


def workspace(name: str, root: str | Path = ".") -> Path:
    return Path(root) / FOLDER / name


def _git_files(root: Path) -> list[str]:
    out = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
        cwd=root,
        capture_output=True,
        text=True,
    )
    if out.returncode != 0:
        raise InputError(f"{root.resolve()}: not a git checkout ({out.stderr.strip()})")
    return [f for f in out.stdout.split("\0") if f]


def results(ws: Path) -> list[str]:
    """The workspace's own results: ``dvc.lock`` and every output path it records."""
    lock = ws / "dvc.lock"
    if not lock.is_file():
        return []
    stages = (yaml.safe_load(lock.read_text()) or {}).get("stages") or {}
    outs = {o["path"] for entry in stages.values() for o in entry.get("outs") or []}
    return ["dvc.lock", *sorted(outs)]


def _is_result(rel: str, kept: list[str]) -> bool:
    return any(rel == k or rel.startswith(k.rstrip("/") + "/") for k in kept)


def prepare(name: str, root: str | Path = ".") -> Path:
    """Create or update ``.profiles/<name>/`` from the checkout at ``root``; return it."""
    root = Path(root).resolve()
    profile = profile_file(name, root)
    params = merge(load_raw(root / PARAMS_FILE), load_raw(profile))
    ws = workspace(name, root)
    kept = results(ws)  # [] the first time: the checkout's own files are the starting point
    files = _git_files(root)
    for rel in files:
        src, dst = root / rel, ws / rel
        if not src.is_file() or rel == PARAMS_FILE or _is_result(rel, kept):
            continue
        data = src.read_bytes()
        if dst.is_file() and dst.read_bytes() == data:
            continue
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.write_bytes(data)
        dst.chmod(src.stat().st_mode & 0o777)
    listed = set(files)
    if (ws / ".git").is_dir():  # files the checkout no longer has (not the results)
        for rel in _git_files(ws):
            if rel not in listed and rel != PARAMS_FILE and not _is_result(rel, kept):
                (ws / rel).unlink(missing_ok=True)
    header = f"# profiles/{name}.yaml merged into the checkout's params.yaml (do not edit here)\n"
    write_text(ws / PARAMS_FILE, header + yaml.safe_dump(params, sort_keys=False))
    cache = root / ".dvc" / "cache"
    write_text(ws / ".dvc" / "config.local", f"[cache]\n    dir = {cache}\n")
    if not (ws / ".git").is_dir():
        for cmd in (["init", "-q"], ["add", "-A"], [*_GIT_ID, "commit", "-qm", f"profile {name}"]):
            subprocess.run(["git", *cmd], cwd=ws, check=True, capture_output=True)
    return ws


def report_lines(name: str, root: str | Path = ".") -> list[str]:
    """Where a finished profile run left its results (relative to ``root``)."""
    ws = workspace(name, root)
    report = ws / "reports" / "REPORT.md"
    if not report.is_file():
        raise InputError(f"{report}: no report yet (run `make repro PROFILE={name}`)")
    variant = ((load_raw(ws / PARAMS_FILE).get("plan") or {}).get("variant")) or "full"
    return [
        f"profile {name}: the pipeline ran in {ws}/ (profiles/{name}.yaml applied there); this "
        "checkout's models/, reports/, metrics/, dvc.lock and params.yaml are untouched",
        f"  report:  {report}",
        f"  tables:  {ws}/reports/table1.md, table2.md, table3.md; timings {ws}/reports/timings.md",
        f"  models:  {ws}/models/ (latentcgan plan --model {ws}/models/{variant} ...)",
    ]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m latentcgan.experiments.profile_workspace",
        description="The workspace .profiles/<name>/ that `make repro PROFILE=<name>` runs in.",
    )
    sub = ap.add_subparsers(dest="command", required=True)
    for cmd, text in (("prepare", "create or update it; print its path"), ("report", "say where")):
        sub.add_parser(cmd, help=text).add_argument("profile", help="tiny, quick, paper, ...")
    args = ap.parse_args(argv)
    try:
        if args.command == "prepare":
            print(prepare(args.profile))
        else:
            print(*report_lines(args.profile), sep="\n")
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
