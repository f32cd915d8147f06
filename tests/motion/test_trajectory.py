"""TOPP-RA time parameterisation: limits, exact ends and collision-freedom hold on the samples."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from latentcgan.config import TrajectoryParams
from latentcgan.motion.trajectory import (
    TrajectoryError,
    deduplicate,
    densify,
    time_parameterise,
    verify,
)
from latentcgan.planning.repair import plan_ompl
from latentcgan.recording.trajectory_mcap import ExportInfo, export_bytes

# condition (0.65, 0, 0.55): a start beside the shelf (left) and a goal above the centre board
START = np.array([0.9413, -1.2464, 1.6022, -0.5386, 2.5371, -2.1708])
GOAL = np.array([-0.9527, -1.0745, -0.0377, 0.1396, -0.1317, 0.2585])
PARAMS = TrajectoryParams()


@pytest.fixture(scope="module")
def rrt_path(scene):
    result = plan_ompl(scene, START, GOAL, "rrtconnect", timeout_s=20.0, seed=0)
    assert result.path is not None
    return result.path


@pytest.fixture(scope="module")
def traj(scene, rrt_path):
    return time_parameterise(scene, rrt_path, PARAMS)


def test_limits_hold_on_every_sample(traj):
    tol = 1 + PARAMS.limit_tolerance
    assert np.abs(traj.velocity).max() <= np.pi * tol
    assert np.abs(traj.acceleration).max() <= 5.0 * tol
    # time-optimal: some joint runs at (nearly) a limit somewhere
    assert max(traj.peak_velocity_fraction, traj.peak_acceleration_fraction) > 0.95


def test_samples_are_500hz_with_exact_ends(traj):
    assert traj.time[0] == 0.0
    assert np.allclose(np.diff(traj.time), 1 / 500, atol=1e-12)
    assert np.array_equal(traj.position[0], START)
    assert np.array_equal(traj.position[-1], GOAL)
    assert np.abs(traj.velocity[[0, -1]]).max() == 0.0


def test_velocities_and_accelerations_are_the_derivatives_of_the_samples(traj):
    dt = 1 / 500
    fd_v = np.diff(traj.position, axis=0) / dt
    mid_v = 0.5 * (traj.velocity[1:] + traj.velocity[:-1])
    assert np.abs(fd_v - mid_v).max() < 0.02  # rad/s: trapezoid of q' matches the q steps
    fd_a = np.diff(traj.velocity, axis=0) / dt
    # acceleration is piecewise constant; away from switches it equals the velocity's slope
    close = np.abs(fd_a - traj.acceleration[:-1]) < 0.05
    assert close.mean() > 0.9


def test_sampled_trajectory_is_collision_free_when_checked_densely(scene, traj):
    assert scene.path_is_free(traj.position, max_step=0.005)
    assert verify(scene, traj, START, GOAL, PARAMS) == []


def test_verify_reports_every_kind_of_violation(scene, traj):
    fast = dataclasses.replace(traj, velocity=traj.velocity * 1.1)
    assert any("speed" in p for p in verify(scene, fast, START, GOAL, PARAMS))
    jerky = dataclasses.replace(traj, acceleration=traj.acceleration * 1.1)
    assert any("acceleration" in p for p in verify(scene, jerky, START, GOAL, PARAMS))
    position = traj.position.copy()
    position[len(position) // 2] = 0.0  # q = 0 reaches into the shelf
    bad = dataclasses.replace(traj, position=position)
    assert any("collision" in p for p in verify(scene, bad, START, GOAL, PARAMS))
    assert any("start/goal" in p for p in verify(scene, traj, GOAL, START, PARAMS))
    # and such a trajectory is never exported
    with pytest.raises(TrajectoryError):
        export_bytes(scene, bad, ExportInfo("rrtconnect"), PARAMS)


def test_a_colliding_path_is_refused(scene):
    with pytest.raises(TrajectoryError, match="collides"):
        time_parameterise(scene, np.stack([START, np.zeros(6), GOAL]), PARAMS)


def test_tight_limits_give_a_slower_trajectory_within_them(scene, rrt_path, traj):
    slow = time_parameterise(
        scene, rrt_path, dataclasses.replace(PARAMS, velocity_limit=1.0, acceleration_limit=1.0)
    )
    assert slow.duration > traj.duration
    assert np.abs(slow.velocity).max() <= 1.0 + 1e-6
    assert np.abs(slow.acceleration).max() <= 1.0 + 1e-6


def test_duplicates_are_dropped_and_segments_densified():
    path = np.stack([START, START, GOAL, GOAL + 1e-12])
    dedup = deduplicate(path)
    assert len(dedup) == 2 and np.array_equal(dedup[-1], path[-1])
    dense = densify(dedup, 0.05)
    assert np.abs(np.diff(dense, axis=0)).max() <= 0.05 + 1e-12
    assert np.array_equal(dense[0], START) and np.allclose(dense[-1], GOAL)


def test_start_equal_goal_is_a_single_sample(scene):
    t = time_parameterise(scene, np.stack([START, START]), PARAMS)
    assert len(t.time) == 1 and np.array_equal(t.position[0], START)


def test_the_jerk_limited_timing_holds_the_limits_and_lowers_the_jerk(scene, rrt_path, traj):
    from latentcgan.motion.trajectory import smoothness

    widths = (0.1, 0.05)
    slow = time_parameterise(scene, rrt_path, PARAMS, jerk_filter_s=widths)
    assert verify(scene, slow, START, GOAL, PARAMS) == []  # limits, ends, clearance: samples
    assert slow.parametrizer == "filtered" and slow.jerk_filter_s == widths
    # velocities and accelerations are the positions' derivatives (not only within limits)
    rate = slow.sample_rate_hz
    assert np.abs(np.gradient(slow.position, axis=0) * rate - slow.velocity)[1:-1].max() < 0.01
    assert np.abs(np.gradient(slow.velocity, axis=0) * rate - slow.acceleration)[2:-2].max() < 0.2
    # the jerk's peak falls to a fraction, the motion lasts about as long as the optimal one
    assert smoothness(slow)["peak_jerk_rad_s3"] < 0.5 * smoothness(traj)["peak_jerk_rad_s3"]
    assert slow.duration < 1.2 * traj.duration + sum(widths)
