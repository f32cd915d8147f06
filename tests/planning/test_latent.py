"""Latent planning: lines, batched Adam on each objective, user costs, the collision term."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from latentcgan.config import ModelParams
from latentcgan.errors import InputError
from latentcgan.learning.models import build_model
from latentcgan.planning.latent import (
    OBJECTIVES,
    condition_gates,
    cost_terms,
    latent_line,
    optimize_latent_paths,
    path_lengths,
    plan_latent,
)

# every joint moves (an untrained G barely mixes its inputs, so this makes every cost non-zero)
START = np.array([0.8, -0.5, 1.0, -1.0, 1.0, 0.5])
GOAL = np.array([-0.8, -1.2, 1.8, -2.0, -1.0, -0.5])
STEPS = 80  # waypoints (paper: 200; fewer keep the tests fast)
COST_KEY = {"velocity": "v", "acceleration": "a", "jerk": "j"}


pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def model():
    """A tiny untrained model: E is the identity (scaled joints), G a clearly non-linear warp of
    it, so that the straight latent line is not already optimal in joint space."""
    params = ModelParams(trunk=(32,) * 7, conv_channels=(2,) * 5, obs_width=16, residual=True)
    m = build_model(params, seed=1)
    with torch.no_grad():
        m.encoder.out.weight.zero_()
        m.encoder.out.bias.zero_()
        m.generator.out.weight.mul_(10.0)
        m.generator.out.bias.zero_()
    return m


@pytest.fixture(scope="module")
def depth(scene):
    return scene.depth_image(1)


def test_latent_line_is_evenly_spaced_with_exact_ends():
    zs, zg = np.array([[0.1] * 6]), np.array([[0.9] * 6])
    line = latent_line(zs, zg, 5)
    assert line.shape == (1, 5, 6)
    assert np.allclose(line[0, :, 0], [0.1, 0.3, 0.5, 0.7, 0.9])
    with pytest.raises(InputError):
        latent_line(zs, zg, 1)


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_each_objective_lowers_its_cost_with_ends_unchanged(model, depth, objective):
    line = plan_latent(model, depth, START, GOAL, steps=STEPS)
    opt = plan_latent(
        model, depth, START, GOAL, objective=objective, iterations=150, lr=3e-4, steps=STEPS
    )
    before, after = cost_terms(line.joint_path), cost_terms(opt.joint_path)
    if objective == "mix":
        c0 = before["v"] + 0.5 * before["a"] + 0.5 * before["j"]
        c1 = after["v"] + 0.5 * after["a"] + 0.5 * after["j"]
    elif objective == "length":
        c0, c1 = path_lengths(line.joint_path), path_lengths(opt.joint_path)
    else:
        c0, c1 = before[COST_KEY[objective]], after[COST_KEY[objective]]
    assert c1 < c0
    assert np.isclose(opt.cost, c1, rtol=1e-3)
    assert np.array_equal(opt.latent_path[[0, -1]], line.latent_path[[0, -1]])
    assert np.allclose(opt.joint_path[[0, -1]], line.joint_path[[0, -1]], atol=1e-6)
    assert opt.latent_path.min() >= 0.0 and opt.latent_path.max() <= 1.0


def test_user_cost_is_honoured(model, depth):
    """A cost of joint 5 alone: the optimiser must lower it (a built-in would not target it)."""
    target = torch.tensor(0.5)

    def wrist2_near_half(theta):  # (T, 6) radians
        return ((theta[:, 4] - target) ** 2).sum()

    line = plan_latent(model, depth, START, GOAL, steps=STEPS)
    opt = plan_latent(
        model, depth, START, GOAL, objective=wrist2_near_half, iterations=100, lr=3e-3, steps=STEPS
    )
    before = float(((line.joint_path[:, 4] - 0.5) ** 2).sum())
    after = float(((opt.joint_path[:, 4] - 0.5) ** 2).sum())
    assert after < 0.9 * before
    assert np.isclose(opt.cost, after, rtol=1e-3)


class _PreferJoint1Low(torch.nn.Module):
    """A stand-in discriminator with D's interface: scores postures with a low (scaled) joint 1
    as free. An untrained D is nearly constant; this one makes the collision term testable."""

    def condition_features(self, depth):
        return [torch.zeros(len(depth), 1)]

    def forward_features(self, x, gates, index=None):
        return 4.0 * (0.5 - x[:, :1])  # (B, 1) logit


def test_batch_matches_one_by_one_and_collision_term_raises_d_logit(model, depth):
    gates = condition_gates(model.generator, np.stack([depth, depth]))
    rng = np.random.default_rng(0)
    zs, zg = rng.uniform(0.2, 0.8, (3, 6)), rng.uniform(0.2, 0.8, (3, 6))
    lines = latent_line(zs, zg, 40)
    index = np.array([0, 1, 0])
    batch = optimize_latent_paths(model.generator, gates, index, lines, "jerk", 30, 1e-3)
    single = optimize_latent_paths(model.generator, gates, index[1:2], lines[1:2], "jerk", 30, 1e-3)
    assert np.allclose(batch.joint_path[1], single.joint_path[0], atol=1e-5)
    assert batch.history.shape == (31,)
    critic = _PreferJoint1Low()
    d_gates = condition_gates(critic, depth[None])
    plain = optimize_latent_paths(
        model.generator,
        gates[:1] and condition_gates(model.generator, depth[None]),
        [0],
        lines[:1],
        "velocity",
        40,
        3e-3,
    )
    bent = optimize_latent_paths(
        model.generator,
        condition_gates(model.generator, depth[None]),
        [0],
        lines[:1],
        "velocity",
        40,
        3e-3,
        discriminator=critic,
        discriminator_gates=d_gates,
        collision_weight=10.0,
    )
    # the collision term pulled the postures toward what the critic scores free
    assert bent.joint_path[0, :, 0].mean() < plain.joint_path[0, :, 0].mean() - 0.01
    assert all(p.requires_grad for p in model.generator.parameters())


def test_bad_objective_is_an_input_error(model, depth):
    with pytest.raises(InputError, match="objective"):
        plan_latent(model, depth, START, GOAL, objective="snap", iterations=1)
