"""Smooth accelerations: the smoothness measure, knot smoothing, and the jerk it removes."""

from __future__ import annotations

import dataclasses

import numpy as np

from latentcgan.config import TrajectoryParams
from latentcgan.motion.trajectory import (
    Trajectory,
    smooth_knots,
    smoothness,
    time_parameterise,
    verify,
)
from latentcgan.planning.repair import cag_repair

START = np.array([0.9413, -1.2464, 1.6022, -0.5386, 2.5371, -2.1708])
GOAL = np.array([-0.9527, -1.0745, -0.0377, 0.1396, -0.1317, 0.2585])


def _traj(acc: np.ndarray, rate: float = 500.0) -> Trajectory:
    t = np.arange(len(acc)) / rate
    z = np.zeros_like(acc)
    lim = np.full(acc.shape[1], 5.0)
    return Trajectory(t, z, z, acc, z[:2], lim, lim, rate, 0)


def test_smoothness_counts_sign_changes_and_jerk():
    t = np.arange(1001) / 500.0  # 2 s
    acc = np.zeros((1001, 6))
    acc[:, 0] = 2.0 * np.sign(np.sin(2 * np.pi * 3 * t + 0.1))  # 3 Hz square wave: 12 changes
    acc[:, 1] = 1e-3 * np.sin(2 * np.pi * 20 * t)  # below the deadband: no change counted
    m = smoothness(_traj(acc))
    assert m["accel_sign_changes_per_s"] == 6.0
    assert m["accel_sign_changes_per_s_mean"] == 1.0
    assert m["peak_jerk_rad_s3"] == 4.0 * 500.0


def test_smooth_knots_keeps_the_ends_and_straight_lines():
    line = START + np.linspace(0, 1, 40)[:, None] * (GOAL - START)
    out = smooth_knots(line, 3.0)
    assert np.array_equal(out[[0, -1]], line[[0, -1]])
    assert np.allclose(out, line, atol=1e-12)
    wiggly = line + 0.05 * np.sin(np.linspace(0, 12 * np.pi, 40))[:, None]
    smoothed = smooth_knots(wiggly, 3.0)
    bend = np.abs(np.diff(smoothed, 2, axis=0)).max()
    assert bend < 0.3 * np.abs(np.diff(wiggly, 2, axis=0)).max()
    assert np.array_equal(smooth_knots(wiggly, 0.0), wiggly)


def test_a_wiggly_generated_path_gets_fewer_sign_changes_and_less_jerk(scene):
    """A latent-like path (the straight line plus smooth wiggles, made free by CAG) timed with
    the earlier settings and with the current ones: the limits and the margin hold on every
    sample of both, chatter and peak jerk drop."""
    params = TrajectoryParams()
    view = scene.with_clearance(params.clearance)
    rng = np.random.default_rng(0)
    u = np.linspace(0, 1, 200)[:, None]
    wiggle = 0.03 * np.sin(2 * np.pi * 6 * u + rng.uniform(0, 6, 6)) * np.sin(np.pi * u)
    repaired = cag_repair(view, START + u * (GOAL - START) + wiggle, START, GOAL, 20.0, 0)
    assert repaired.path is not None
    before = dataclasses.replace(params, parametrizer="const_accel", smoothing=0.0)
    old = time_parameterise(scene, repaired.path, before)
    new = time_parameterise(scene, repaired.path, params)
    for traj, p in ((old, before), (new, params)):
        assert verify(scene, traj, START, GOAL, p) == []
    m_old, m_new = smoothness(old), smoothness(new)
    assert m_new["peak_jerk_rad_s3"] < 0.5 * m_old["peak_jerk_rad_s3"]
    assert m_new["accel_sign_changes_per_s"] < m_old["accel_sign_changes_per_s"]
    assert new.duration < 1.2 * old.duration
