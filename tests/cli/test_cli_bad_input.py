"""Bad input at every entry point (`check`, `plan`, `show`): docs/cli.md's table, row by row.

Each case runs the command in-process and asserts one line ``error: ...`` naming the problem,
exit code 2, and no file written (the folder's listing is unchanged, no temporary left behind).
"""

from __future__ import annotations

import numpy as np
import pytest

from latentcgan.cli import main

CONDITION = "0.65,0,0.55"
START = "0.9413,-1.2464,1.6022,-0.5386,2.5371,-2.1708"  # 10.3 cm from floor/pedestal
GOAL = "-0.9527,-1.0745,-0.0377,0.1396,-0.1317,0.2585"  # 7.3 cm from the shelf
UPRIGHT = "0,-1.5708,0,-1.5708,0,0"

GOOD = {
    "check": {"--condition": CONDITION, "--posture": UPRIGHT},
    "plan": {
        "--condition": CONDITION,
        "--start": START,
        "--goal": GOAL,
        "--planner": "rrtconnect",
        "--out": "OUT/x.mcap",
        "--rrd": "OUT/x.rrd",
    },
    "show": {"--condition": CONDITION, "--posture": UPRIGHT, "--out": "OUT/x.rrd"},
}

# (command, case) -> (options replacing the good ones, a word the one-line error must contain);
# None as a value drops the option. docs/cli.md "Bad input" lists the same rows.
BAD = {
    ("check", "NaN angle"): ({"--posture": "0,nan,0,0,0,0"}, "finite"),
    ("check", "angle out of range"): ({"--posture": "0,0,4,0,0,0"}, "outside"),
    ("check", "wrong length"): ({"--posture": "0,0,0,0,0"}, "6 joint angles"),
    ("check", "not a number"): ({"--posture": "0,a,0,0,0,0"}, "radians"),
    ("check", "condition out of range"): ({"--condition": "0.65,0,9"}, "condition h=9.0"),
    ("check", "condition wrong length"): ({"--condition": "0.65,0"}, "three numbers"),
    ("check", "missing postures file"): (
        {"--posture": None, "--postures": "OUT/none.npy"},
        "no such file",
    ),
    ("check", "corrupt postures file"): (
        {"--posture": None, "--postures": "CORRUPT.npy"},
        "unreadable",
    ),
    ("check", "postures file of wrong width"): (
        {"--posture": None, "--postures": "WIDE.csv"},
        "6 joint angles",
    ),
    ("check", "NaN in postures file"): ({"--posture": None, "--postures": "NAN.npy"}, "finite"),
    ("check", "missing option"): ({"--condition": None}, "required"),
    ("check", "unknown option"): ({"--frobnicate": "1"}, "unrecognized"),
    ("plan", "NaN angle"): ({"--goal": "nan,0,0,0,0,0"}, "finite"),
    ("plan", "angle out of range"): ({"--start": "2.0,0,0,0,0,0"}, "outside"),
    ("plan", "wrong length"): ({"--goal": "0,0,0"}, "6 joint angles"),
    ("plan", "start in collision"): ({"--start": "0,0,0,0,0,0"}, "collides"),
    ("plan", "goal closer than the margin"): ({"--clearance": "0.08"}, "clearance margin"),
    ("plan", "margin not a distance"): ({"--clearance": "nan"}, "--clearance"),
    ("plan", "negative margin"): ({"--clearance": "-0.01"}, "--clearance"),
    ("plan", "condition out of range"): ({"--condition": "5,0,0.55"}, "condition x=5.0"),
    ("plan", "unknown objective"): ({"--objective": "fastest"}, "objective"),
    ("plan", "unknown planner"): ({"--planner": "prm"}, "planner"),
    ("plan", "objective without the latent planner"): ({"--objective": "mix"}, "latent"),
    ("plan", "missing model"): (
        {"--planner": "latent", "--model": "OUT/nonexistent"},
        "no such model",
    ),
    ("plan", "corrupt model"): ({"--planner": "latent", "--model": "CORRUPT.pt"}, "readable"),
    ("plan", "non-positive time cap"): ({"--timeout": "0"}, "--timeout"),
    ("plan", "time cap not a number"): ({"--timeout": "abc"}, "--timeout"),
    ("plan", "negative iterations"): ({"--iterations": "-1"}, "--iterations"),
    ("plan", "wrong output suffix"): ({"--out": "OUT/x.txt"}, ".mcap"),
    ("plan", "output is a folder"): ({"--out": "DIR.mcap"}, "directory"),
    ("plan", "unwritable output path"): ({"--out": "CORRUPT.pt/x.mcap"}, "cannot write"),
    ("plan", "unwritable recording path"): ({"--rrd": "CORRUPT.pt/x.rrd"}, "cannot write"),
    ("show", "NaN angle"): ({"--posture": "0,nan,0,0,0,0"}, "finite"),
    ("show", "angle out of range"): ({"--posture": "0,0,9,0,0,0"}, "outside"),
    ("show", "wrong length"): ({"--posture": "0,0,0"}, "6 joint angles"),
    ("show", "condition out of range"): ({"--condition": "0.65,0,9"}, "condition"),
    ("show", "wrong output suffix"): ({"--out": "OUT/x.mcap"}, ".rrd"),
    ("show", "unwritable output path"): ({"--out": "CORRUPT.pt/x.rrd"}, "cannot write"),
}


@pytest.fixture
def workdir(tmp_path):
    (tmp_path / "CORRUPT.npy").write_bytes(b"garbage")
    (tmp_path / "CORRUPT.pt").write_bytes(b"not a checkpoint")
    (tmp_path / "WIDE.csv").write_text("1,2,3\n")
    np.save(tmp_path / "NAN.npy", np.full((2, 6), np.nan))
    (tmp_path / "DIR.mcap").mkdir()
    return tmp_path


def _listing(root):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


@pytest.mark.parametrize("key", sorted(BAD), ids=[f"{c}: {n}" for c, n in sorted(BAD)])
def test_bad_input_is_one_line_exit_2_and_no_file(key, workdir, capsys):
    command, _ = key
    changes, word = BAD[key]
    options = {**GOOD[command], **changes}
    args = [command]
    for opt, value in options.items():
        if value is None:
            continue
        for name in ("OUT", "CORRUPT", "WIDE", "NAN", "DIR"):
            if value.startswith(name):
                value = str(workdir / value)
        args.append(f"{opt}={value}")
    before = _listing(workdir)
    try:
        rc = main(args)
    except SystemExit as exc:  # argparse
        rc = exc.code
    captured = capsys.readouterr()
    err = captured.err
    assert rc == 2, (rc, err)
    assert err.startswith("error:") and err.strip().count("\n") == 0, err
    assert word in err, err
    assert _listing(workdir) == before  # nothing written, no temporary left behind
