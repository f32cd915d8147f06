"""Regions, queries, the straight-line evaluator, episode logs and the Table-1 report."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import left_right_queries
from mcap.reader import make_reader

from latentcgan.config import EvaluateParams, QueriesParams
from latentcgan.experiments.evaluation import (
    EPISODE_TYPES,
    evaluate_model,
    log_episodes,
    success_rule,
    table1_markdown,
    wrong_condition_pairing,
)
from latentcgan.world.queries import Queries, make_queries
from latentcgan.world.regions import (
    NO_REGION,
    REGIONS,
    RegionUnreachable,
    SamplerLimits,
    classify,
    is_clear,
    region_of_postures,
    sample_region_postures,
)
from latentcgan.world.scene import JOINT_LOWER, JOINT_UPPER, Condition, scale_joints, unscale_joints

NOMINAL = Condition(0.65, 0.0, 0.55)
FAR = Condition(5.0, 0.0, 0.55)  # the shelf out of the arm's reach (set_condition skips bounds)
DEPTH = np.zeros((495, 60, 80), dtype=np.float32)


class Oracle:
    """G and E the identity (in the scaled joint units of the latent space)."""

    def encode(self, theta, depth):
        return scale_joints(theta)

    def generate(self, z, depth):
        return unscale_joints(z)


@pytest.fixture
def nominal(scene):
    scene.set_condition(NOMINAL)
    yield scene
    scene.set_condition(NOMINAL)


@pytest.fixture
def far(scene):
    scene.set_condition(FAR)
    yield scene
    scene.set_condition(NOMINAL)


# ------------------------------------------------------------------------------------ regions
def test_hand_picked_postures_are_classified(nominal):
    postures = np.array(
        [
            [0.9, -0.5, 0.0, -0.3, -1.8, -2.9],  # flange beside the left panel
            [-1.0, -0.3, -0.2, -2.1, -1.6, 0.5],  # beside the right panel
            [-0.1, -1.4, 1.5, -2.4, -0.7, 0.1],  # inside, above the centre board
            [-0.4, -1.0, 2.1, -2.2, -1.8, 1.3],  # inside, below it
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],  # stretched along +x: near the back panel, no region
        ]
    )
    codes = region_of_postures(nominal, postures)
    assert codes.tolist() == [0, 1, 2, 3, NO_REGION]
    assert [REGIONS[c] for c in codes[:4]] == ["left", "right", "upper", "bottom"]


def test_upper_and_bottom_follow_the_board():
    point = np.array([[0.65, 0.0, 0.61]])  # 1 cm above a 0.60 board, 6 cm above a 0.55 one
    assert classify(point, Condition(0.65, 0.0, 0.55))[0] == REGIONS.index("upper")
    assert classify(point, Condition(0.65, 0.0, 0.60))[0] == NO_REGION
    low = np.array([[0.65, 0.0, 0.53]])
    assert classify(low, Condition(0.65, 0.0, 0.60))[0] == REGIONS.index("bottom")
    assert classify(low, Condition(0.65, 0.0, 0.55))[0] == NO_REGION
    # the boxes move with the shelf's (x, y)
    beside = np.array([[0.55, 0.47, 0.6]])
    assert classify(beside, Condition(0.65, 0.0, 0.55))[0] == REGIONS.index("left")
    assert classify(beside, Condition(0.65, 0.1, 0.55))[0] == NO_REGION


def test_sampler_is_deterministic_and_keeps_the_margins(nominal):
    wanted = ["bottom", "left", "bottom"]
    a = sample_region_postures(nominal, wanted, np.random.default_rng(7))
    b = sample_region_postures(nominal, wanted, np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)
    assert region_of_postures(nominal, a).tolist() == [3, 0, 3]
    assert not np.array_equal(a[0], a[2])
    for theta in a:
        r = nominal.check(theta)
        assert not r.collision and min(r.clearance, r.env_clearance) >= 0.05
        assert nominal.min_distance(theta) >= 0.02
        assert is_clear(nominal, theta)


def test_unreachable_region_is_a_clear_error(far):
    with pytest.raises(RegionUnreachable, match=r"region\(s\) upper at condition .* 2000"):
        sample_region_postures(
            far, ["upper"], np.random.default_rng(0), SamplerLimits(max_samples=2000)
        )


# ------------------------------------------------------------------------------------ queries
def test_queries_are_deterministic_and_independent_per_condition(nominal):
    params = QueriesParams(max_conditions=1, splits=("train", "test"))
    a, metrics = make_queries(params, nominal)
    b, _ = make_queries(params, nominal)
    for field in ("start", "goal", "condition_index", "start_region", "goal_region"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert len(a) == 6 and metrics["splits"]["test"] == {"conditions": 1, "queries": 3}
    pairs = [frozenset(p) for p in zip(a.start_region[:3], a.goal_region[:3], strict=True)]
    assert len(set(pairs)) == 3 and all(len(p) == 2 for p in pairs)
    # a condition's queries do not depend on how many conditions are drawn
    more, _ = make_queries(QueriesParams(max_conditions=2, splits=("train",)), nominal)
    np.testing.assert_array_equal(more.start[:3], a.start[:3])
    # the flanges really are in the named regions
    for q in range(len(a)):
        nominal.set_condition(Condition(*a.condition[q]))
        codes = region_of_postures(nominal, np.stack([a.start[q], a.goal[q]]))
        assert [REGIONS[c] for c in codes] == [a.start_region[q], a.goal_region[q]]


# ---------------------------------------------------------------------------------- evaluator
def _free_line_queries(scene, n: int, split: str = "test") -> Queries:
    """n queries whose straight joint-space line is free (densely) with the shelf far away."""
    rng = np.random.default_rng(1)
    starts, goals = [], []
    while len(starts) < n:
        a, b = rng.uniform(JOINT_LOWER, JOINT_UPPER, (2, 6))
        a[0], b[0] = rng.uniform(JOINT_LOWER[0], 0.8, 2)  # room for Shifted's turn
        if np.linalg.norm(scene.flange_position(np.stack([a, b]))[:, :2], axis=1).min() < 0.15:
            continue
        if is_clear(scene, a) and is_clear(scene, b) and scene.path_is_free(np.stack([a, b])):
            starts.append(a)
            goals.append(b)
    test_index = wrong_condition_pairing()  # any test grid indices
    idx = np.array(sorted(test_index)[:n], dtype=np.int64)
    return left_right_queries(starts, goals, idx, FAR.as_array(), split)


def test_oracle_scores_100_percent_with_the_shelf_out_of_reach(far):
    queries = _free_line_queries(far, 4)
    metrics, episodes, wrong = evaluate_model(Oracle(), queries, DEPTH, EvaluateParams(), far)
    test = metrics["splits"]["test"]
    assert test["n"] == 4
    assert test["success_pct"] == 100.0 and test["collision_free_pct"] == 100.0
    assert test["dense_free_of_success"] == 4
    assert test["reconstruction_error_mean_m"] == 0.0 and test["codes_outside_cube_pct"] == 0.0
    assert test["by_region_pair"] == {"left-right": {"n": 4, "success": 4, "success_pct": 100.0}}
    assert all(e.joint_path.shape == (200, 6) for e in episodes)
    np.testing.assert_allclose(episodes[0].joint_path[0], queries.start[0], atol=1e-12)
    np.testing.assert_allclose(episodes[0].joint_path[-1], queries.goal[0], atol=1e-12)
    # the oracle ignores the image: the wrong condition changes nothing
    assert len(wrong) == 4 and metrics["wrong_condition"]["drop_points"] == 0.0


def test_success_rule_rejects_one_collision_and_a_6cm_error():
    free = np.zeros(200, dtype=bool)
    one = free.copy()
    one[117] = True
    assert success_rule(free, 0.0, 0.049, 0.05) == (True, True)
    assert success_rule(one, 0.0, 0.0, 0.05) == (False, False)
    assert success_rule(free, 0.06, 0.0, 0.05) == (False, True)
    assert success_rule(free, 0.0, 0.06, 0.05) == (False, True)


class OneCollision(Oracle):
    """The oracle, but waypoint 100 of every line is a posture folded into the floor."""

    def generate(self, z, depth):
        theta = super().generate(z, depth)
        theta[100::200] = [0.0, 1.5, 0.0, 0.0, 0.0, 0.0]  # upper arm pointing down: floor
        return theta


class Shifted(Oracle):
    """The oracle with the whole arm turned about the base axis so the flange moves 6 cm.

    A turn about the vertical axis keeps floor, pedestal and self collisions as they are, so with
    the shelf far away only the reconstruction error changes."""

    def __init__(self, scene):
        self.scene = scene

    def generate(self, z, depth):
        theta = super().generate(z, depth)
        radius = np.linalg.norm(self.scene.flange_position(theta)[:, :2], axis=1)
        turn = 2 * np.arcsin(np.minimum(0.03 / np.maximum(radius, 0.03), 1.0))
        theta[:, 0] = np.clip(theta[:, 0] + turn, JOINT_LOWER[0], JOINT_UPPER[0])
        return theta


def test_evaluator_rejects_a_colliding_posture_and_a_reconstruction_error(far):
    queries = _free_line_queries(far, 3)
    assert far.collides(np.array([[0.0, 1.5, 0.0, 0.0, 0.0, 0.0]]))[0]
    params = EvaluateParams(wrong_condition=False)
    m, eps, _ = evaluate_model(OneCollision(), queries, DEPTH, params, far)
    assert m["splits"]["test"]["success"] == 0 and m["splits"]["test"]["collision_free"] == 0
    assert m["splits"]["test"]["by_region_pair"]["left-right"]["success"] == 0
    assert all(e.colliding.sum() == 1 and e.colliding[100] for e in eps)
    m, eps, _ = evaluate_model(Shifted(far), queries, DEPTH, params, far)
    errors = np.array([[e.start_error, e.goal_error] for e in eps])
    np.testing.assert_allclose(errors, 0.06, atol=1e-9)
    assert m["splits"]["test"]["success"] == 0 and m["splits"]["test"]["collision_free"] == 3


def test_wrong_condition_pairing_is_a_mismatch_within_test():
    pairing = wrong_condition_pairing()
    assert len(pairing) == 110
    assert all(a != b for a, b in pairing.items())
    test = set(pairing)
    assert set(pairing.values()) <= test


# ------------------------------------------------------------------------------ episode logs
def test_episode_log_reads_with_the_mcap_reader_and_is_reproducible(far, tmp_path):
    queries = _free_line_queries(far, 2)
    _, episodes, wrong = evaluate_model(Oracle(), queries, DEPTH, EvaluateParams(), far)
    paths = [tmp_path / "a.mcap", tmp_path / "b.mcap"]
    for p in paths:
        n = log_episodes(p, queries, episodes, wrong, {"run": {"stage": "evaluate"}})
        assert n == 4
    assert paths[0].read_bytes() == paths[1].read_bytes()
    with open(paths[0], "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {c.topic for c in summary.channels.values()}
        assert topics == {t.topic for t in EPISODE_TYPES}
        assert {s.encoding for s in summary.schemas.values()} == {"jsonschema"}
        results = [
            json.loads(m.data) for _, c, m in reader.iter_messages(topics=["/evaluate/result"])
        ]
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert [r["episode"] for r in results] == [0, 1, 2, 3]
    assert all(r["success"] for r in results)
    assert metadata["run"] == {"stage": "evaluate"}


def test_table1_puts_the_paper_beside_ours():
    split = {
        "n": 3,
        "success_pct": 33.3,
        "collision_free_pct": 66.7,
        "reached_pct": 50.0,
        "reconstruction_error_median_m": 0.02,
        "dense_free_of_success": 1,
        "success": 1,
        "paths_with_self_collision": 0,
        "paths_with_env_collision": 0,
        "paths_with_shelf_collision": 1,
    }
    wrong = {"matched_success_pct": 33.3, "success_pct": 0.0, "drop_points": -33.3}
    metrics = {"full": {"splits": {"train": split, "test": split}, "wrong_condition": wrong}}
    text = table1_markdown(metrics)
    assert "| full | 33.3 (66.7) | 72.7 (85.3) | 33.3 (66.7) | 70.9 (89.4) | – |" in text
    split["by_region_pair"] = {"upper-bottom": {"n": 3, "success": 1, "success_pct": 33.3}}
    text = table1_markdown(metrics)
    assert "| full | – | – | – | – | – | 33.3 (3) |" in text
    assert "-33.3 | -18.5 |" in text
