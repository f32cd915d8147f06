"""Jerk smoothing of a joint path (objective jerk, issue 22): the exact quadratic minimum, the
fixed ends, and the dense verification with its fallback."""

from __future__ import annotations

import numpy as np

from latentcgan.planning.smoothing import smooth_jerk, third_difference_cost, whittaker

START = np.array([0.0, -1.57, 0.0, -1.57, 0.0, 0.0])
GOAL = np.array([-0.8, -1.2, 0.6, -1.2, 0.8, 0.5])


class _Scene:
    """Every posture free, or every posture colliding."""

    def __init__(self, free: bool):
        self.free = free

    def collides(self, theta):
        return np.full(len(np.atleast_2d(theta)), not self.free)


def _zigzag():
    t = np.linspace(0.0, 1.0, 41)[:, None]
    path = START + t * (GOAL - START)
    path[1:-1:2] += 0.05  # waypoint-scale jitter
    return path


def test_whittaker_is_the_minimum_and_keeps_the_ends():
    path = _zigzag()
    out = whittaker(path, 100.0)
    assert np.array_equal(out[[0, -1]], path[[0, -1]])
    assert third_difference_cost(out) < 0.01 * third_difference_cost(path)

    def cost(q):
        return ((q - path) ** 2).sum() + 100.0 * third_difference_cost(q)

    rng = np.random.default_rng(0)
    for _ in range(5):  # any interior perturbation costs more: the quadratic's minimum
        bump = np.zeros_like(out)
        bump[1:-1] = 1e-3 * rng.standard_normal(bump[1:-1].shape)
        assert cost(out + bump) > cost(out)
    straight = np.linspace(START, GOAL, 30)
    assert np.allclose(whittaker(straight, 1e4), straight)  # a straight line stays straight


def test_smooth_jerk_is_verified_and_falls_back_to_the_input():
    path = _zigzag()
    free = smooth_jerk(_Scene(True), path, 100.0)
    assert free.weight == 100.0 and free.checks > 0
    assert np.array_equal(free.path[[0, -1]], path[[0, -1]])
    assert third_difference_cost(free.path) < third_difference_cost(path)
    blocked = smooth_jerk(_Scene(False), path, 100.0)  # every weight collides: the input back
    assert blocked.weight == 0.0 and blocked.path is path
