"""`latentcgan check`: output and bad input (one-line error, exit code != 0)."""

import json
import subprocess

import numpy as np
import pytest
from conftest import BIN

CLI = str(BIN / "latentcgan")
COND = ["--condition", "0.65,0,0.55"]


def run(*args):
    return subprocess.run([CLI, *args], capture_output=True, text=True, timeout=120)


def test_check_json_one_and_many(tmp_path):
    r = run("check", *COND, "--posture", "0,-1.5708,0,-1.5708,0,0", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["postures"][0]["collision"] is False and doc["postures"][0]["kinds"] == []
    f = tmp_path / "q.csv"
    np.savetxt(
        f,
        [[0, -1.5708, 0, -1.5708, 0, 0], [0, -0.5, 0, 0, 0, 0], [0, 1.2, 0, 0, 0, 0]],
        delimiter=",",
    )
    doc = json.loads(run("check", *COND, "--postures", str(f), "--json").stdout)
    assert [p["kinds"] for p in doc["postures"]] == [[], ["shelf"], ["env"]]
    assert doc["postures"][1]["clearance_m"] < 0 < doc["postures"][0]["clearance_m"]
    npy = tmp_path / "q.npy"
    np.save(npy, np.zeros((2, 6)))
    table = run("check", *COND, "--postures", str(npy))
    assert table.returncode == 0 and "shelf" in table.stdout


@pytest.mark.parametrize(
    "args, message",
    [
        (["--posture", "0,0,0,0,0"], "expected 6 joint angles"),
        (["--posture", "0,nan,0,0,0,0"], "shoulder_lift_joint is nan"),
        (["--posture", "0,0,4,0,0,0"], "elbow_joint = 4.0000 rad is outside"),
        (["--postures", "/nonexistent.npy"], "no such file"),
    ],
)
def test_check_bad_input(args, message):
    r = run("check", *COND, *args)
    assert r.returncode == 2
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_check_bad_condition_and_corrupt_file(tmp_path):
    r = run("check", "--condition", "0.65,0,9", "--posture", "0,0,0,0,0,0")
    assert r.returncode == 2 and "condition h=9.0 is outside" in r.stderr
    bad = tmp_path / "bad.npy"
    bad.write_bytes(b"garbage")
    r = run("check", *COND, "--postures", str(bad))
    assert r.returncode == 2 and "unreadable" in r.stderr
    wrong = tmp_path / "wrong.csv"
    wrong.write_text("1,2,3\n")
    r = run("check", *COND, "--postures", str(wrong))
    assert r.returncode == 2 and "expected 6 joint angles" in r.stderr
