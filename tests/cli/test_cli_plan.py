"""`latentcgan plan` and `latentcgan show`: verified files from the real entry points, Rerun
recordings with the expected content, and bad input refused with no file left behind."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
import torch
from conftest import BIN

from latentcgan.cli import main
from latentcgan.config import ModelParams
from latentcgan.learning.models import build_model, save_model

CONDITION = "0.65,0,0.55"
START = "0.9413,-1.2464,1.6022,-0.5386,2.5371,-2.1708"
GOAL = "-0.9527,-1.0745,-0.0377,0.1396,-0.1317,0.2585"


def run_cli(args: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(BIN / "latentcgan"), *args], capture_output=True, text=True, timeout=300
    )


def run_main(args: list[str], capsys) -> tuple[int, str]:
    """In-process ``latentcgan`` (argparse errors exit via SystemExit)."""
    try:
        rc = main(args)
    except SystemExit as exc:
        rc = exc.code
    return rc, capsys.readouterr().err


@pytest.fixture(scope="module")
def identity_model(tmp_path_factory):
    """A tiny model whose E and G are the identity (residual nets with zeroed outputs): the
    latent line is the joint-space line, which CAG then repairs."""
    m = build_model(ModelParams(trunk=(8,) * 7, conv_channels=(1,) * 5, obs_width=8, residual=True))
    with torch.no_grad():
        for net in (m.encoder, m.generator):
            net.out.weight.zero_()
            net.out.bias.zero_()
    path = tmp_path_factory.mktemp("model") / "model.pt"
    save_model(path, m)
    return path


def _rrd_content(path):
    import rerun as rr

    reader = rr.chunk.RrdReader(path)
    chunks = reader.stream().to_chunks()
    return (
        reader.recordings(),
        reader.blueprints(),
        {c.entity_path for c in chunks},
        {t for c in chunks for t in c.timeline_names},
    )


def test_plan_rrtconnect_works_without_a_model_and_repeats_bytes(tmp_path, capsys):
    out, rrd = tmp_path / "a.mcap", tmp_path / "a.rrd"
    args = ["plan", "--condition", CONDITION, "--start", START, "--goal", GOAL]
    args += ["--planner", "rrtconnect", "--model", str(tmp_path / "no_model")]
    proc = run_cli([*args, "--out", str(out), "--rrd", str(rrd)])
    assert proc.returncode == 0, proc.stderr
    for field in (
        "stages:",
        "CAG:",
        "duration:",
        "peak speed:",
        "peak accel:",
        "min clearance:",
        "planning time:",
    ):
        assert field in proc.stdout
    assert out.stat().st_size > 10_000
    # the same query again (in-process) gives the same bytes
    again = tmp_path / "b.mcap"
    rc, _ = run_main([*args, "--out", str(again)], capsys)
    assert rc == 0 and again.read_bytes() == out.read_bytes()

    recordings, blueprints, entities, timelines = _rrd_content(rrd)
    assert recordings[0].recording_id.startswith("plan-") and len(blueprints) == 1
    assert timelines == {"time", "waypoint"}  # no log_time / log_tick (wall clock)
    for entity in (
        "/world/shelf",
        "/world/camera/depth",
        "/world/robot/wrist_3_link",
        "/plots/qd/limit_upper",
        "/plots/qdd/wrist_1_joint",
        "/path/joint/elbow_joint",
    ):
        assert entity in entities
    assert any(e.startswith("/world/robot/forearm_link/mesh_") for e in entities)


def test_plan_latent_with_cag_writes_a_verified_trajectory(tmp_path, capsys, identity_model):
    out, rrd = tmp_path / "l.mcap", tmp_path / "l.rrd"
    args = ["plan", "--condition", CONDITION, "--start", START, "--goal", GOAL]
    args += ["--model", str(identity_model), "--objective", "mix", "--iterations", "5"]
    rc, err = run_main([*args, "--out", str(out), "--rrd", str(rrd)], capsys)
    assert rc == 0, err
    assert out.stat().st_size > 10_000
    _, _, entities, _ = _rrd_content(rrd)
    assert "/path/latent/z1" in entities


def test_plan_objective_prints_the_criterion_before_and_after(tmp_path, capsys, identity_model):
    import re

    args = ["plan", "--condition", CONDITION, "--start", START, "--goal", GOAL, "--objective"]
    args += ["jerk", "--model", str(identity_model), "--out", str(tmp_path / "j.mcap")]
    assert main(args) == 0
    printed = capsys.readouterr().out
    found = re.search(r"^jerk: +(\S+) -> (\S+) ", printed, re.M)
    assert found and float(found[2]) <= float(found[1])
    # objective jerk is timed jerk-limited (issue 22), and the stages say so
    assert "TOPP-RA, jerk-limited (box filters 0.1 + 0.05 s" in printed


# case -> (arguments replacing the good ones, a word the one-line error must contain)
BAD = {
    "start in collision": (["--start", "0,0,0,0,0,0"], "collides"),
    "start out of range": (["--start", "2.0,0,0,0,0,0"], "outside"),
    "goal NaN": (["--goal", "nan,0,0,0,0,0"], "finite"),
    "goal too short": (["--goal", "0,0,0"], "6 joint angles"),
    "unknown objective": (["--objective", "fastest"], "objective"),
    "unknown planner": (["--planner", "prm"], "planner"),
    "objective without latent planner": (["--objective", "mix"], "latent"),
    "condition out of range": (["--condition", "5,0,0.55"], "condition"),
    "missing model": (["--planner", "latent", "--model", "/nonexistent/full"], "no such model"),
    "corrupt model": (["--planner", "latent", "--model", "CORRUPT"], "not a readable"),
    "wrong output suffix": (["--out", "OUT.txt"], ".mcap"),
    "no candidates": (["--candidates", "0"], "candidates"),
    "no threads": (["--threads", "0"], "threads"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_plan_bad_input_exits_nonzero_with_one_line_and_no_file(case, tmp_path, capsys):
    corrupt = tmp_path / "corrupt" / "model.pt"
    corrupt.parent.mkdir()
    corrupt.write_bytes(b"not a checkpoint")
    out, rrd = tmp_path / "x.mcap", tmp_path / "x.rrd"
    changes, word = BAD[case]
    subst = {"CORRUPT": str(corrupt.parent), "OUT.txt": str(tmp_path / "x.txt")}
    changes = [subst.get(a, a) for a in changes]
    values = {"--condition": CONDITION, "--start": START, "--goal": GOAL}
    values.update({"--planner": "rrtconnect", "--objective": "none", "--out": str(out)})
    values.update({"--rrd": str(rrd), "--model": str(tmp_path / "no_model")})
    values.update(zip(changes[::2], changes[1::2], strict=True))
    rc, err = run_main(["plan"] + [x for kv in values.items() for x in kv], capsys)
    assert rc != 0
    assert err.strip().count("\n") == 0 and err.startswith("error:") and word in err, err
    assert not out.exists() and not rrd.exists() and not (tmp_path / "x.txt").exists()
    assert not list(tmp_path.glob(".*.tmp"))


def test_plan_bad_input_through_the_real_command(tmp_path):
    out = tmp_path / "x.mcap"
    proc = run_cli(
        [
            "plan",
            "--condition",
            CONDITION,
            "--start",
            "0,0,0,0,0,0",
            "--goal",
            GOAL,
            "--planner",
            "rrtconnect",
            "--out",
            str(out),
        ]
    )
    assert proc.returncode == 2 and "start posture collides" in proc.stderr
    assert not out.exists()


def test_show_writes_a_scene_recording(tmp_path):
    out = tmp_path / "scene.rrd"
    proc = run_cli(["show", "--condition", "0.6,-0.1,0.5", "--out", str(out)])
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size > 100_000  # the robot's meshes
    recordings, _, entities, timelines = _rrd_content(out)
    assert recordings[0].recording_id.startswith("show-") and not timelines
    assert {"/world/shelf", "/world/camera/depth", "/world/robot/base"} <= entities
    assert sum(e.startswith("/world/robot/") and "/mesh_" in e for e in entities) == 20


@pytest.mark.parametrize(
    "args",
    [
        ["--condition", "0.65,0"],
        ["--condition", "0.65,0,9"],
        ["--condition", CONDITION, "--posture", "0,0,0"],
        ["--condition", CONDITION, "--posture", "0,nan,0,0,0,0"],
        ["--condition", CONDITION, "--posture", "0,0,9,0,0,0"],
    ],
)
def test_show_bad_input_leaves_no_file(args, tmp_path, capsys):
    out = tmp_path / "scene.rrd"
    rc, err = run_main(["show", *args, "--out", str(out)], capsys)
    assert rc != 0 and err.startswith("error:")
    assert not out.exists()


def test_show_refuses_a_wrong_suffix(tmp_path, capsys):
    rc, _ = run_main(["show", "--condition", CONDITION, "--out", str(tmp_path / "s.mcap")], capsys)
    assert rc != 0 and not (tmp_path / "s.mcap").exists()


def test_identity_model_reconstructs_postures(identity_model):
    from latentcgan.learning.models import load_model

    m = load_model(identity_model)
    theta = np.array([[0.9413, -1.2464, 1.6022, -0.5386, 2.5371, -2.1708]])
    depth = np.ones((60, 80), dtype=np.float32)
    assert np.allclose(m.generate(m.encode(theta, depth), depth), theta, atol=1e-5)


@pytest.mark.parametrize("planner", ["latent", "rrtconnect"])
def test_plan_start_equal_goal_stays_put_and_a_tiny_step_goes_straight(
    planner, tmp_path, capsys, identity_model
):
    """start = goal: a trajectory of one sample, zero duration; a goal within one dense step
    (0.01 rad per joint): the straight joint segment, timed in a fraction of a second."""
    shift = [0.005, 0, 0, 0, 0, -0.008]
    near = ",".join(f"{float(v) + d:.4f}" for v, d in zip(START.split(","), shift, strict=True))
    for goal, name in ((START, "same"), (near, "near")):
        out = tmp_path / f"{name}-{planner}.mcap"
        args = ["plan", "--condition", CONDITION, "--start", START, "--goal", goal]
        args += ["--planner", planner, "--model", str(identity_model), "--out", str(out)]
        rc = main(args)
        printed = capsys.readouterr().out
        assert rc == 0 and out.stat().st_size > 1000
        duration = float(printed.split("duration:")[1].split(" s ")[0])
        samples = int(printed.split("s (")[1].split(" samples")[0])
        if name == "same":
            assert duration == 0.0 and samples == 1
            assert planner == "rrtconnect" or "start = goal" in printed.split("stages:")[1]
            assert planner == "rrtconnect" or "CAG:             not needed" in printed
        else:
            assert 0 < duration < 0.2
