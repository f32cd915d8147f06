"""make repro's tail: the stale stages side by side in dependency order, each recorded in
dvc.lock as `dvc repro` records it; a failed stage's downstream stages are not run. A tiny DVC
repository of shell stages (the tiny pipeline test runs it on the real stages)."""

from __future__ import annotations

import subprocess
import sys

import yaml
from conftest import BIN

from latentcgan.experiments import parallel_stages

# a and b each wait for the other to have started: they finish only when run side by side
# (one at a time, a gives up after 20 s and fails the test)
WAIT_FOR = (
    "import pathlib, sys, time; me, other = sys.argv[1:3]; pathlib.Path(me + '.started').touch(); "
    "t = time.time()\nwhile not pathlib.Path(other + '.started').exists():\n"
    "    time.sleep(0.05)\n    if time.time() - t > 20: sys.exit(3)\n"
    "pathlib.Path(me + '.out').write_text(me)"
)


def _repo(tmp_path):
    py = sys.executable
    (tmp_path / "wait.py").write_text(WAIT_FOR)
    (tmp_path / "src.txt").write_text("1")
    stages = {
        "a": {"cmd": f"{py} wait.py a b", "deps": ["src.txt", "wait.py"], "outs": ["a.out"]},
        "b": {"cmd": f"{py} wait.py b a", "deps": ["src.txt", "wait.py"], "outs": ["b.out"]},
        "c": {
            "cmd": "cat a.out b.out > c.out",
            "deps": ["a.out", "b.out"],
            "outs": [{"c.out": {"cache": False}}],
        },
        "d": {"cmd": "exit 1", "deps": ["src.txt"], "outs": ["d.out"]},
        "e": {"cmd": "cp d.out e.out", "deps": ["d.out"], "outs": ["e.out"]},
    }
    (tmp_path / "dvc.yaml").write_text(yaml.safe_dump({"stages": stages}))
    subprocess.run([str(BIN / "dvc"), "init", "--no-scm", "-q"], cwd=tmp_path, check=True)
    return tmp_path


def test_independent_stages_run_side_by_side_and_are_committed(tmp_path, monkeypatch, capsys):
    repo = _repo(tmp_path)
    monkeypatch.chdir(repo)
    monkeypatch.setenv("DVC_NO_ANALYTICS", "1")
    jobs = parallel_stages.pipeline()
    assert jobs["c"].upstream == {"a", "b"} and jobs["e"].upstream == {"d"}
    assert parallel_stages.downstream_closure(jobs, {"d"}) == {"d", "e"}
    assert parallel_stages.run(2, dvc=str(BIN / "dvc")) == 1  # d fails
    out, err = capsys.readouterr()
    assert (repo / "c.out").read_text() == "ab"
    assert "d failed" in err and "not run (upstream failed): e" in err
    assert not (repo / "e.out").exists()
    status = subprocess.run(
        [str(BIN / "dvc"), "status", "a", "b", "c"], capture_output=True, text=True, check=True
    ).stdout
    assert "up to date" in status, status  # dvc.lock records them as `dvc repro` would
    lock = yaml.safe_load((repo / "dvc.lock").read_text())["stages"]
    assert set(lock) == {"a", "b", "c"}
    assert lock["c"]["cmd"] == "cat a.out b.out > c.out"
    assert parallel_stages.run(2, dvc=str(BIN / "dvc"), dry=True) == 0
    out = capsys.readouterr().out
    assert "changed: d e\n" in out, out  # (e never ran: no dvc.lock entry)
    # nothing left for the runner once d is fixed... except d and e themselves
    (repo / "dvc.yaml").write_text(
        (repo / "dvc.yaml").read_text().replace("cmd: exit 1", "cmd: echo d > d.out")
    )
    assert parallel_stages.run(2, dvc=str(BIN / "dvc")) == 0
    out = capsys.readouterr().out
    assert "2 with those downstream" in out and "a:" not in out, out
    assert (repo / "e.out").read_text() == "d\n"
