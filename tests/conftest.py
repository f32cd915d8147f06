"""Shared fixtures: a scene, and a throw-away copy of the repository for end-to-end DVC runs.

Test modules import the helpers with `from conftest import BIN, copy_repo, run_in` (pytest puts
tests/ on sys.path, see pyproject.toml).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


@pytest.fixture(scope="session")
def scene():
    from latentcgan.world.scene import Condition, Scene

    return Scene(Condition(0.65, 0.0, 0.55))


def copy_repo(dest: Path, profile: str | None = "tiny") -> Path:
    """Copy the working tree's tracked and non-ignored files to ``dest``, git-init it and apply
    ``profiles/<profile>.yaml`` to its params.yaml; return ``dest``."""
    files = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard", "-z"],
        cwd=REPO,
        check=True,
        capture_output=True,
        text=True,
    ).stdout.split("\0")
    for rel in filter(None, files):
        src = REPO / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    env = {
        **os.environ,
        "GIT_AUTHOR_NAME": "t",
        "GIT_AUTHOR_EMAIL": "t@t",
        "GIT_COMMITTER_NAME": "t",
    }
    env["GIT_COMMITTER_EMAIL"] = "t@t"
    subprocess.run(["git", "init", "-q"], cwd=dest, check=True, env=env)
    # DVCLive and `dvc exp` want a commit to hang their results on
    subprocess.run(["git", "add", "-A"], cwd=dest, check=True, env=env)
    subprocess.run(["git", "commit", "-qm", "copy"], cwd=dest, check=True, env=env)
    if profile:
        run_in(
            dest,
            [str(BIN / "python"), "-m", "latentcgan.config", "apply", f"profiles/{profile}.yaml"],
        )
    return dest


def run_in(cwd: Path, cmd: list[str], timeout: float = 900) -> subprocess.CompletedProcess:
    """Run ``cmd`` in ``cwd`` with the venv first on PATH; fail the test with its output."""
    env = {**os.environ, "DVC_NO_ANALYTICS": "1", "PATH": f"{BIN}:{os.environ['PATH']}"}
    env.update(
        GIT_AUTHOR_NAME="t",
        GIT_AUTHOR_EMAIL="t@t",
        GIT_COMMITTER_NAME="t",
        GIT_COMMITTER_EMAIL="t@t",
    )
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        pytest.fail(
            f"{' '.join(cmd)} exited {proc.returncode}\n"
            f"{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}"
        )
    return proc


@pytest.fixture
def repo_copy(tmp_path):
    """A tiny-profile copy of the repository, ready for `dvc repro`."""
    return copy_repo(tmp_path / "repo")


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    """(dataset of 200 postures labelled for the training conditions, (495, 60, 80) depth)."""
    import numpy as np

    from latentcgan.config import CollectParams
    from latentcgan.world.dataset import collect, load_dataset

    out = tmp_path_factory.mktemp("dataset")
    collect(CollectParams(n_postures=200, seed=3, workers=1, shard_size=200, chunk_size=200), out)
    depth = np.random.default_rng(0).random((495, 60, 80)).astype(np.float32)
    return load_dataset(out), depth


def joint_samples(data: bytes):
    """Positions (T, 6) of the /joint_states messages and the latentcgan metadata of an MCAP."""
    import io

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    reader = make_reader(io.BytesIO(data), decoder_factories=[DecoderFactory()])
    rows = [
        list(msg.position)
        for _, channel, _, msg in reader.iter_decoded_messages(topics=["/joint_states"])
    ]
    meta = {m.name: m.metadata for m in reader.iter_metadata()}["latentcgan"]
    import numpy as np

    return np.array(rows), meta


def obstacle_distances(condition, thetas):
    """Min distance (N,) from the robot's collision geoms to shelf, floor and pedestal geoms by
    ``mj_geomDistance`` on a fresh margin-free model (pairs MuJoCo excludes left out); an
    independent check of the clearance margin (tests/motion/test_clearance.py)."""
    import mujoco
    import numpy as np

    from latentcgan.world.scene import JOINT_NAMES, build_spec

    model = build_spec(condition).compile()
    model.geom_margin[:] = 0.0
    data = mujoco.MjData(model)
    base = model.body("base").id
    robot = [
        g
        for g in range(model.ngeom)
        if model.body_rootid[model.geom_bodyid[g]] == base
        and (model.geom_contype[g] or model.geom_conaffinity[g])
    ]
    obstacles = [model.geom(n).id for n in ("floor", "pedestal")]
    obstacles += [g for g in range(model.ngeom) if model.geom(g).name.startswith("shelf_")]
    shoulder = model.body("shoulder_link").id
    pairs = [
        (r, o)
        for r in robot
        for o in obstacles
        if not (model.geom_bodyid[r] == shoulder and model.geom(o).name in ("floor", "pedestal"))
    ]
    assert len(pairs) >= 60  # 9 robot geoms x 8 obstacles, less the shoulder's two exclusions
    qadr = [model.joint(n).qposadr[0] for n in JOINT_NAMES]
    fromto = np.zeros(6)
    out = np.empty(len(thetas))
    for i, q in enumerate(thetas):
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        out[i] = min(mujoco.mj_geomDistance(model, data, r, o, 1.0, fromto) for r, o in pairs)
    return out


def tiny_train_params():
    """(model, train params) of the tiny training tests: BN and spectral norm on, region-rich
    batches, 25 % of z on latent lines with the classifier penalty; 8 steps."""
    from latentcgan.config import ModelParams, TrainParams

    model = ModelParams(trunk=(16,) * 7, conv_channels=(2, 2, 2, 2, 2), obs_width=16)
    params = TrainParams(
        steps=8,
        batch_size=32,
        conditions_per_batch=4,
        lr=1e-3,
        validate_every=2,
        validation_conditions=1,
        validation_samples=8,
        checkpoint_every=2,
        quality_conditions=1,
        region_fraction=0.5,
        line_fraction=0.25,
        lambda_line=1.0,
    )
    return model, params


@pytest.fixture(scope="module")
def one_thread():
    """The machine's 2 cores are shared: torch's default of 2 threads thrashes under load."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def left_right_queries(starts, goals, condition_index, condition, split: str = "test"):
    """``Queries`` of the given start and goal postures (n, 6), all Left -> Right in ``split``,
    on grid indices ``condition_index`` (n,) with the one ``condition`` (x, y, h) for all."""
    import numpy as np

    from latentcgan.world.queries import Queries

    n = len(starts)
    return Queries(
        split=np.array([split] * n),
        condition_index=np.asarray(condition_index, dtype=np.int64),
        condition=np.tile(np.asarray(condition, dtype=float), (n, 1)),
        query_index=np.zeros(n, dtype=np.int64),
        start=np.array(starts),
        goal=np.array(goals),
        start_region=np.array(["left"] * n),
        goal_region=np.array(["right"] * n),
    )
