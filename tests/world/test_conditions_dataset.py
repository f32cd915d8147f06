"""The 248 conditions and the `collect` stage."""

import json

import numpy as np
import pytest
from conftest import BIN, run_in

from latentcgan.config import CollectParams
from latentcgan.errors import InputError
from latentcgan.world.conditions import conditions, grid, split_of
from latentcgan.world.dataset import collect, load_dataset


def test_split_counts_and_chessboard():
    assert len(grid()) == 495
    assert (len(conditions("train")), len(conditions("test")), len(conditions("unused"))) == (
        138,
        110,
        247,
    )
    assert split_of(0, 0, 0) == "train" and split_of(0, 1, 1) == "test"
    assert split_of(0, 1, 0) == "unused" and split_of(1, 1, 1) == "unused"
    train_xy = {(g.i, g.j) for g in conditions("train")}
    test_xy = {(g.i, g.j) for g in conditions("test")}
    assert len(train_xy) == 23 and len(test_xy) == 22 and not train_xy & test_xy
    c = conditions("train")[0].condition
    assert (c.x, c.y, c.h) == (0.6, -0.1, 0.5)


def _collect(tmp_path, name, workers):
    params = CollectParams(n_postures=120, seed=7, workers=workers, shard_size=50, chunk_size=40)
    metrics = collect(params, tmp_path / name)
    return metrics, sorted((tmp_path / name).glob("*.npz"))


def test_same_seed_same_bytes_whatever_the_workers(tmp_path):
    m1, a = _collect(tmp_path, "a", workers=1)
    _, b = _collect(tmp_path, "b", workers=2)
    assert [p.name for p in a] == ["shard_000.npz", "shard_001.npz", "shard_002.npz"]
    assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]
    ds = load_dataset(tmp_path / "a")
    assert ds.joints.shape == (120, 6) and ds.shelf_collision.shape == (120, 138)
    assert np.all((ds.joints_scaled >= 0) & (ds.joints_scaled <= 1))
    assert m1["labels"] == 120 * 138
    assert 0 < m1["fraction"]["shelf"] < m1["fraction"]["any"] < 1
    # labels agree with the scene
    from latentcgan.world.scene import Scene

    scene = Scene(conditions("train")[5].condition)
    assert np.array_equal(scene.check(ds.joints).shelf_collision, ds.shelf_collision[:, 5])


def test_load_dataset_errors(tmp_path):
    with pytest.raises(InputError, match="no shard_"):
        load_dataset(tmp_path)
    (tmp_path / "shard_000.npz").write_bytes(b"not a zip")
    with pytest.raises(InputError, match="not a readable"):
        load_dataset(tmp_path)


def test_collect_stage_through_dvc(repo_copy):
    run_in(repo_copy, [str(BIN / "dvc"), "repro", "collect"])
    metrics = json.loads((repo_copy / "metrics/collect.json").read_text())
    assert metrics["postures"] == 300 and metrics["conditions"] == 138
    assert len(list((repo_copy / "data/dataset").glob("shard_*.npz"))) == 2
