"""The export stage's library function on a small synthetic query set, and the stage in DVC."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from latentcgan.config import ExportParams, ModelParams, PlanParams, TrajectoryParams
from latentcgan.experiments.sample_exports import export_samples
from latentcgan.files import save_npz
from latentcgan.learning.models import build_model, save_model
from latentcgan.world.conditions import conditions
from latentcgan.world.queries import FIELDS
from latentcgan.world.scene import Scene

START = np.array([0.9413, -1.2464, 1.6022, -0.5386, 2.5371, -2.1708])
GOAL = np.array([-0.9527, -1.0745, -0.0377, 0.1396, -0.1317, 0.2585])


@pytest.fixture
def inputs(tmp_path):
    """A test condition near (0.65, 0, 0.55) with the module's free start/goal pair, the
    grid's condition file (only that depth image filled), and an identity-like model."""
    grid = conditions("test")
    c = min(grid, key=lambda g: np.abs(g.condition.as_array() - [0.65, 0.0, 0.55]).sum())
    scene = Scene(c.condition)
    assert scene.is_free(START) and scene.is_free(GOAL)
    depth = np.ones((495, 60, 80), dtype=np.float32)
    depth[c.index] = scene.depth_image(1)
    save_npz(tmp_path / "conditions.npz", depth=depth)
    q = {
        "split": np.array(["train", "test"]),
        "condition_index": np.array([0, c.index]),
        "condition": np.stack([c.condition.as_array()] * 2),
        "query_index": np.array([0, 0]),
        "start": np.stack([START, START]),
        "goal": np.stack([GOAL, GOAL]),
        "start_region": np.array(["left", "left"]),
        "goal_region": np.array(["upper", "upper"]),
    }
    assert set(q) == set(FIELDS)
    save_npz(tmp_path / "queries.npz", **q)
    m = build_model(ModelParams(trunk=(8,) * 7, conv_channels=(1,) * 5, obs_width=8, residual=True))
    with torch.no_grad():
        for net in (m.encoder, m.generator):
            net.out.weight.zero_()
            net.out.bias.zero_()
    save_model(tmp_path / "model.pt", m)
    return tmp_path, c.index


def test_export_writes_verified_files_and_a_deterministic_index(inputs):
    tmp, index = inputs
    kwargs = dict(
        queries_path=tmp / "queries.npz",
        conditions_path=tmp / "conditions.npz",
        model_path=tmp / "model.pt",
        export_dir=tmp / "exports",
        rrd_dir=tmp / "rerun",
    )
    params = ExportParams(conditions=1, objectives=("none", "mix"))
    plan = PlanParams(steps=40, iterations=10, timeout_s=10.0)
    metrics = export_samples(params, plan, TrajectoryParams(), **kwargs)
    assert metrics["export/exported"] == 2 and metrics["export/failed"] == 0
    assert metrics["export/peak_velocity_fraction_max"] <= 1 + 1e-6
    index_json = json.loads((tmp / "exports" / "index.json").read_text())
    stems = [e["stem"] for e in index_json["trajectories"]]
    assert stems == [f"c{index:03d}_q0_none", f"c{index:03d}_q0_mix"]  # the train query is skipped
    for stem in stems:
        assert (tmp / "exports" / f"{stem}.mcap").stat().st_size > 10_000
        assert (tmp / "rerun" / f"{stem}.rrd").stat().st_size > 100_000
    # every exported sample keeps the clearance margin, by an independent distance query
    from conftest import joint_samples, obstacle_distances

    from latentcgan.world.scene import Condition

    margin = TrajectoryParams().clearance
    assert metrics["export/min_clearance_m"] >= margin
    assert metrics["export/peak_jerk_rad_s3_max"] > 0
    for entry in index_json["trajectories"]:
        samples, meta = joint_samples((tmp / "exports" / f"{entry['stem']}.mcap").read_bytes())
        assert float(meta["clearance_margin_m"]) == margin
        dist = obstacle_distances(Condition(*entry["condition"]), samples)
        assert dist.min() >= margin - 1e-6
    first = {p.name: p.read_bytes() for p in (tmp / "exports").iterdir()}
    export_samples(params, plan, TrajectoryParams(), **kwargs)
    assert {p.name: p.read_bytes() for p in (tmp / "exports").iterdir()} == first


def test_export_stage_runs_in_dvc(repo_copy):
    """``dvc repro`` of the stage in a tiny copy; an untrained tiny model stands in for the
    train stage's checkpoint (as in the evaluate pipeline test)."""
    from conftest import BIN, run_in

    run_in(repo_copy, [str(BIN / "dvc"), "repro", "conditions", "queries"])
    code = "from latentcgan.learning.models import build_model, save_model\n"
    code += "save_model('models/full/model.pt', build_model())\n"
    subprocess.run([sys.executable, "-c", code], cwd=repo_copy, check=True)
    run_in(repo_copy, [str(BIN / "dvc"), "repro", "--single-item", "export"])
    index_json = json.loads((repo_copy / "exports" / "index.json").read_text())
    entries = index_json["trajectories"]
    assert len(entries) == 6  # tiny: 1 condition x 3 queries x (none, mix)
    assert {e["objective"] for e in entries} == {"none", "mix"}
    metrics = json.loads((repo_copy / "metrics" / "export.json").read_text())
    assert metrics["export/exported"] + metrics["export/failed"] == len(entries)
    assert metrics["export/exported"] >= 5
    ok = [e for e in entries if e["ok"]]
    for e in ok:
        assert all((repo_copy / f).stat().st_size > 0 for f in e["files"])
