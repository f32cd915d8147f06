"""Planner.plan(objective=...) with path_optimizer (issue 22): the criterion before and after,
the budget, a densely free result, a user criterion, and the paper's form as an option."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from latentcgan.config import ModelParams, PlanParams
from latentcgan.errors import InputError
from latentcgan.learning.models import build_model
from latentcgan.motion.planner import Planner
from latentcgan.world.scene import Condition

# clear of the shelf: the tiny flow's candidates for it are free, so the result is verified
START = np.array([0.0, -1.57, 0.0, -1.57, 0.0, 0.0])
GOAL = np.array([-0.8, -1.2, 0.6, -1.2, 0.8, 0.5])
CONDITION = Condition(0.65, 0.0, 0.55)

pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def flow():
    """A tiny flow G (E = G^-1) bent away from the identity, so its latent lines are curved."""
    params = ModelParams(
        conv_channels=(2,) * 5, obs_width=8, kind="flow", flow_transforms=2, flow_bins=4,
        flow_hidden=(8,), flow_context=4,
    )  # fmt: skip
    m = build_model(params, seed=2)
    with torch.no_grad():
        gen = torch.Generator().manual_seed(0)
        for p in m.generator.parameters():
            p.add_(0.3 * torch.randn(p.shape, generator=gen))
    return m


def planner_for(model, scene, **params) -> Planner:
    p = PlanParams(steps=40, candidates=4, timeout_s=20.0, **params)
    planner = Planner(model, p, scene)
    planner.set_condition(CONDITION)
    return planner


@pytest.mark.parametrize("objective", ["velocity", "jerk", "mix"])
def test_objective_lowers_the_criterion_and_stays_free(flow, scene, objective):
    planner = planner_for(flow, scene, optimize_budget_s=None)
    plain = planner.plan(START, GOAL)
    result = planner.plan(START, GOAL, objective=objective)
    assert plain.cost is None and plain.cost_before is None
    assert result.solved and scene.path_is_free(result.path, max_step=0.01)
    assert result.free_without_cag and result.status == "free"  # verified: no repair needed
    assert result.cost < result.cost_before
    assert result.seconds["optimize"] > 0


def test_a_user_criterion_converges_in_the_planner(flow, scene):
    def low_wrist(theta):  # (T, 6) radians: joint 5 near 0.1 rad, smoothly
        return ((theta[:, 4] - 0.1) ** 2).sum() + ((theta[1:] - theta[:-1]) ** 2).sum()

    planner = planner_for(flow, scene, criterion_budget_s=None, optimize_iterations=40)
    result = planner.plan(START, GOAL, objective=low_wrist)
    assert result.solved and result.cost < 0.9 * result.cost_before
    # a callable's clock is plan.criterion_budget_s, not optimize_budget_s (session 16)
    tiny = planner_for(flow, scene, criterion_budget_s=1e-6, optimize_budget_s=None)
    assert tiny.plan(START, GOAL, objective=low_wrist).cost == result.cost_before


def test_the_budget_and_the_paper_form(flow, scene):
    tiny = planner_for(flow, scene, optimize_budget_s=1e-6).plan(START, GOAL, objective="jerk")
    assert tiny.solved and tiny.cost == tiny.cost_before  # no iteration fitted: the candidate
    paper = planner_for(flow, scene, optimize_form="waypoints", iterations=5)
    result = paper.plan(START, GOAL, objective="velocity")
    assert result.solved and result.cost <= result.cost_before


def test_bad_plan_params_raise_input_error():
    for bad in ({"optimize_form": "spline"}, {"optimize_budget_s": 0.0}, {"optimize_bases": 0}):
        with pytest.raises(InputError, match="optimize_"):
            PlanParams(**bad).validate()
    with pytest.raises(InputError, match="criterion_budget_s"):
        PlanParams(criterion_budget_s=-1.0).validate()


def test_a_colliding_candidate_gets_the_collision_term_then_the_repair(flow, scene):
    """Left and right of the shelf: no candidate is free, so the optimiser adds D's term (its
    features computed once per condition) and the repair makes whatever still collides free."""
    start = np.array([1.2, -1.0, 1.2, -0.6, 1.57, 0.0])
    goal = np.array([-1.2, -1.0, 1.2, -0.6, 1.57, 0.0])
    for weight in (10.0, 0.0):
        planner = planner_for(flow, scene, optimize_collision_weight=weight)
        result = planner.plan(start, goal, objective="velocity")
        assert not result.free_without_cag
        assert result.solved and scene.path_is_free(result.path, max_step=0.01)
        assert ("discriminator" in planner._gates) == (weight > 0)


def test_objective_jerk_shortens_and_smooths_the_path(flow, scene):
    from latentcgan.planning.repair import joint_length
    from latentcgan.planning.smoothing import third_difference_cost

    planner = planner_for(flow, scene, optimize_budget_s=None)
    result = planner.plan(START, GOAL, objective="jerk")
    kept = planner_for(flow, scene, optimize_budget_s=None, shorten="none", jerk_smoothing=0.0)
    raw = kept.plan(START, GOAL, objective="jerk")  # the optimised path as it was (issue 22)
    assert result.solved and scene.path_is_free(result.path, max_step=0.01)
    assert result.seconds["shorten"] > 0 and result.seconds["smooth"] > 0
    assert raw.seconds["smooth"] == 0.0
    assert joint_length(result.path) < joint_length(raw.path)
    assert np.array_equal(result.path[[0, -1]], np.stack([START, GOAL]))
    dense = np.diff(result.path, axis=0)  # smoothed knots: 0.05 rad apart at most
    assert np.abs(dense).max() <= 0.05 + 1e-9 and third_difference_cost(result.path) < 1e-3


def test_which_objectives_are_shortened_and_smoothed_is_a_plan_key(flow, scene):
    """``plan.shorten_objectives`` / ``smooth_objectives`` (issue 23, session 16): velocity left
    out of them goes to the timing as optimised (its shortening time is exactly 0, so the
    stage line does not claim it); named there (the default), it is shortened and smoothed."""
    from latentcgan.planning.repair import joint_length

    kept = planner_for(
        flow, scene, optimize_budget_s=None, shorten_objectives=("none",), smooth_objectives=()
    )
    raw = kept.plan(START, GOAL, objective="velocity")
    assert raw.seconds["shorten"] == 0.0 and raw.seconds["smooth"] == 0.0
    assert len(raw.path) == 40 + 2  # G's waypoints and the exact ends
    both = ("none", "velocity")
    planner = planner_for(flow, scene, optimize_budget_s=None, smooth_objectives=both)
    assert "velocity" in planner.params.shorten_objectives  # the default
    done = planner.plan(START, GOAL, objective="velocity")
    assert done.solved and scene.path_is_free(done.path, max_step=0.01)
    assert done.seconds["shorten"] > 0 and done.seconds["smooth"] > 0
    assert joint_length(done.path) < joint_length(raw.path)
    assert np.array_equal(done.path[[0, -1]], np.stack([START, GOAL]))
    plain = planner.plan(START, GOAL)  # objective None is "none" in these lists
    assert plain.seconds["shorten"] > 0 and plain.seconds["smooth"] > 0


@pytest.mark.parametrize("key", ["shorten_objectives", "smooth_objectives"])
def test_unknown_objective_names_in_the_lists_raise_input_error(key):
    with pytest.raises(InputError, match=f"plan.{key}.*'speed'"):
        PlanParams(**{key: ("none", "speed")}).validate()
