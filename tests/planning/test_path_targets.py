"""Path-distillation targets with shared control points (``path_targets.controls``, issue 11)."""

import numpy as np
import pytest

from latentcgan.config import PathTargetsParams
from latentcgan.errors import InputError
from latentcgan.planning import bezier as B
from latentcgan.world.conditions import grid
from latentcgan.world.scene import JOINT_LOWER, JOINT_UPPER, Scene


def test_greedy_cover_takes_the_most_shared_candidate_first():
    free = np.array(
        [
            [1, 1, 0, 0],
            [0, 1, 0, 1],
            [0, 1, 1, 0],
            [1, 0, 0, 0],
            [0, 0, 0, 0],
        ],
        dtype=bool,
    )
    # candidate 1 is free for three queries, then 0 for the one left that has a free candidate
    assert B.greedy_cover(free).tolist() == [1, 1, 1, 0, -1]
    assert B.greedy_cover(np.zeros((0, 4), dtype=bool)).tolist() == []


@pytest.mark.parametrize("controls", ["shared", "shared_offset"])
def test_shared_targets_are_free_in_range_and_share_their_pair_controls(controls):
    params = PathTargetsParams(
        max_conditions=3, rounds=2, candidates=16, steps=41, points=5, controls=controls
    )
    arrays, metrics = B.distillation_targets(params)
    n = len(arrays["condition_index"])
    assert metrics["queries"] == 36 and metrics["targets"] == n > 0
    assert sum(metrics["controls_used"].values()) < n  # queries share control points
    t = arrays["targets"]
    assert np.allclose(t[:, 0], arrays["start"]) and np.allclose(t[:, -1], arrays["goal"])
    assert ((t >= JOINT_LOWER - 1e-12) & (t <= JOINT_UPPER + 1e-12)).all()
    # each target is a quadratic Bezier curve whose control point is the pair's shared one
    draws = B.shared_draws(params)
    # steps 41, points 5: t[:, 2] is the curve at t = 1/2, (start + 2 control + goal) / 4
    mid_ctrl = 2 * t[:, 2] - 0.5 * (arrays["start"] + arrays["goal"])
    scene = Scene()
    by_index = {g.index: g for g in grid()}
    for i in range(n):
        base = 0.5 * (arrays["start"][i] + arrays["goal"][i])
        cands = np.vstack([base, draws.reshape(-1, 6) + (base if controls != "shared" else 0)])
        assert np.abs(cands - mid_ctrl[i]).max(axis=1).min() < 1e-9
        scene.set_condition(by_index[int(arrays["condition_index"][i])].condition)
        assert not scene.collides(t[i]).any()


def test_controls_must_be_a_known_mode():
    with pytest.raises(InputError, match="path_targets.controls"):
        PathTargetsParams(controls="nearest").validate()
