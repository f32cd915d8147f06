"""Issue 25: `.venv/bin/dvc repro` as a user types it, the venv not activated: the stage runs
under the project's interpreter (pipeline/python.sh), and a failing training leaves the shipped
weights and their figures in place. A tiny DVC repository with the real train stage's command
and outputs from dvc.yaml, the training replaced by a stand-in script."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import yaml
from conftest import BIN, REPO

#: pipeline/train.py's stand-in: records its interpreter, fails when dep.txt says so
FAKE_TRAIN = """\
import pathlib, sys
variant = sys.argv[1]
pathlib.Path("interpreter.txt").write_text(sys.executable)
pathlib.Path("pythonpath.txt").write_text(__import__("os").environ.get("PYTHONPATH", ""))
if pathlib.Path("dep.txt").read_text().strip() == "fail":
    sys.exit("training failed")
for path in (f"models/{variant}/model.pt", f"metrics/train/{variant}.json",
             f"metrics/timings/train/{variant}.json", f"logs/train/{variant}/curve.tsv"):
    pathlib.Path(path).parent.mkdir(parents=True, exist_ok=True)
    pathlib.Path(path).write_text("trained " + pathlib.Path("dep.txt").read_text())
"""


def _tiny_repo(root: Path, persist: bool = True) -> Path:
    train = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]["train"]
    stage = dict(train["do"], deps=["pipeline/train.py", "dep.txt"])
    if not persist:  # the control: dvc.yaml's outputs without their persist flags
        for key in ("outs", "metrics"):
            for out in stage[key]:
                for flags in out.values():
                    flags.pop("persist", None)
    (root / "pipeline").mkdir(parents=True)
    shutil.copy(REPO / "pipeline/python.sh", root / "pipeline/python.sh")
    (root / "pipeline/train.py").write_text(FAKE_TRAIN)
    (root / "dep.txt").write_text("1\n")
    item = train["foreach"]["full"]  # full's own deps and params keys (dvc.yaml's mapping)
    (root / "dvc.yaml").write_text(
        yaml.safe_dump({"stages": {"train": {"foreach": {"full": item}, "do": stage}}})
    )
    keys = [k.replace("${item.variant_params}", item["variant_params"]) for k in stage["params"]]
    (root / "params.yaml").write_text(yaml.safe_dump({k: {"x": 1} for k in keys}))
    # the project's venv: a python under .venv/bin of the repository (here the base
    # interpreter behind this venv; the stand-in needs only the standard library)
    (root / ".venv/bin").mkdir(parents=True)
    os.symlink(os.path.realpath(sys.executable), root / ".venv/bin/python")
    subprocess.run([str(BIN / "dvc"), "init", "--no-scm", "-q"], cwd=root, check=True)
    return root


def _dvc_repro(repo: Path) -> subprocess.CompletedProcess:
    # as typed in a shell without the venv: .venv/bin/dvc by its path, no venv on PATH
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH")}
    env.update(PATH="/usr/bin:/bin", DVC_NO_ANALYTICS="1")
    return subprocess.run(
        [str(BIN / "dvc"), "repro"], cwd=repo, env=env, capture_output=True, text=True
    )


def test_dvc_repro_uses_the_project_interpreter_and_keeps_weights_on_failure(tmp_path):
    repo = _tiny_repo(tmp_path / "repo")
    done = _dvc_repro(repo)
    assert done.returncode == 0, done.stdout + done.stderr
    assert (repo / "interpreter.txt").read_text() == str(repo / ".venv/bin/python")
    assert (repo / "pythonpath.txt").read_text() == str(repo / "src")
    shipped = {
        p: (repo / p).read_bytes()
        for p in (
            "models/full/model.pt",
            "metrics/train/full.json",
            "metrics/timings/train/full.json",
        )
    }
    assert shipped["models/full/model.pt"] == b"trained 1\n"
    (repo / "dep.txt").write_text("fail\n")
    failed = _dvc_repro(repo)
    assert failed.returncode != 0 and "training failed" in failed.stderr + failed.stdout
    for path, data in shipped.items():
        assert (repo / path).read_bytes() == data, f"{path} was deleted or changed"
    # and once it trains again, the new weights replace them
    (repo / "dep.txt").write_text("2\n")
    assert _dvc_repro(repo).returncode == 0
    assert (repo / "models/full/model.pt").read_bytes() == b"trained 2\n"


def test_without_persist_dvc_deletes_the_weights_of_a_failing_stage(tmp_path):
    """The control: what persist prevents (DVC removes a stage's outputs before running it)."""
    repo = _tiny_repo(tmp_path / "repo", persist=False)
    assert _dvc_repro(repo).returncode == 0
    (repo / "dep.txt").write_text("fail\n")
    assert _dvc_repro(repo).returncode != 0
    assert not (repo / "models/full/model.pt").exists()


def test_every_stage_runs_under_the_project_interpreter():
    stages = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]
    cmds = {name: (s.get("do") or s)["cmd"] for name, s in stages.items()}
    assert all(c.startswith("sh pipeline/python.sh pipeline/") for c in cmds.values()), cmds
