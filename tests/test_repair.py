"""OMPL baselines and CAG on the real scene."""

from __future__ import annotations

import numpy as np
import pytest

from latentcgan.errors import InputError
from latentcgan.repair import plan_ompl

# Two free postures left and right of the shelf; the straight joint line between them hits it.
START = np.array([1.2, -1.0, 1.2, -0.6, 1.57, 0.0])
GOAL = np.array([-1.2, -1.0, 1.2, -0.6, 1.57, 0.0])


@pytest.mark.parametrize("planner", ["rrtconnect", "rrt"])
def test_ompl_solves_a_simple_query_densely_free_and_seeded(scene, planner):
    assert scene.is_free(START) and scene.is_free(GOAL)
    assert not scene.path_is_free(np.stack([START, GOAL]))
    result = plan_ompl(scene, START, GOAL, planner=planner, timeout_s=20.0, seed=3)
    assert result.solved, result.status
    assert np.allclose(result.path[0], START) and np.allclose(result.path[-1], GOAL)
    assert scene.path_is_free(result.path, max_step=0.01)
    assert result.checks > 0 and 0 < result.solve_s <= result.time_s
    again = plan_ompl(scene, START, GOAL, planner=planner, timeout_s=20.0, seed=3)
    assert again.checks == result.checks and np.array_equal(again.path, result.path)


def test_ompl_reports_colliding_start_and_bad_planner(scene):
    inside_floor = np.array([0.0, 1.9, 0.0, 0.0, 0.0, 0.0])
    assert not scene.is_free(inside_floor)
    result = plan_ompl(scene, inside_floor, GOAL)
    assert not result.solved and "start" in result.status
    with pytest.raises(InputError, match="planner"):
        plan_ompl(scene, START, GOAL, planner="prm")
