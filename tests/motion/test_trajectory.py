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


# RRT-Connect's path (seed 0, 1 cm clearance) for `latentcgan plan --planner rrtconnect` at
# condition (0.66, 0.05, 0.52): its straight segment 4 -> 5 dips 2.5 µm into the clearance margin
# between the postures its 0.01 rad check passed. No curve fallback could avoid that; the
# refinements ended on a re-tightened limit ("joint 4 acceleration at 1.3276 x the limit"),
# flagged no collision, and solve_query's CAG repair of the path never ran.
GRAZING_CONDITION = (0.66, 0.05, 0.52)
GRAZING_PATH = np.array(
    [
        [0.3778, -0.9062, 2.0065, -2.3903, 3.0265, -2.0827],
        [-0.1354651939929336, -1.4597893135793116, 2.036540052173985, 0.7626901156182607,
         -0.6835112695867632, -1.1896201295636768],
        [-0.16773203244323076, -1.500932969833744, 2.0124710501981125, 0.8806805190566138,
         -0.813341794089832, -1.1826627840974504],
        [-0.23838729450761845, -1.5574454318356992, 1.9402238042313464, 1.0247564331129033,
         -0.973161617407069, -1.1884224015908345],
        [-0.8368522996471388, -1.3967427463787976, 1.4892667629533847, 0.374067893979424,
         -0.9766055470314507, -0.8206678169851418],
        [-1.0919086631229384, -1.1309848570691956, 1.3950712328101487, -0.37498829244086695,
         -0.864065858743873, -0.5519281550476651],
        [-1.2428, -0.9385, 1.3563, -0.9019, -0.7784, -0.3748],
    ]
)  # fmt: skip


@pytest.fixture(scope="module")
def grazing_scene():
    from latentcgan.world.scene import Condition, Scene

    return Scene(Condition(*GRAZING_CONDITION))


def test_a_path_that_grazes_the_margin_between_its_checks_is_flagged_for_repair(grazing_scene):
    margin_view = grazing_scene.with_clearance(PARAMS.clearance)
    assert margin_view.path_first_collision(GRAZING_PATH, PARAMS.collision_step) is None
    assert margin_view.path_first_collision(GRAZING_PATH, PARAMS.collision_step / 5) is not None
    with pytest.raises(TrajectoryError, match="joint path itself is not free") as info:
        time_parameterise(grazing_scene, GRAZING_PATH, PARAMS)
    assert info.value.samples is not None  # a collision: solve_query repairs the path


def test_the_grazing_rrtconnect_query_is_repaired_and_timed(grazing_scene, monkeypatch):
    import latentcgan.planning.repair as repair
    from latentcgan.config import PlanParams
    from latentcgan.motion.solve import solve_query

    real, calls = repair.plan_ompl, []

    def planned(*args, **kwargs):  # RRT-Connect's answer to the query; CAG's bridges are real
        calls.append(args)
        if len(calls) == 1:
            return repair.OmplResult(GRAZING_PATH.copy(), 0.0, 0.0, 0, "rrtconnect", "fixed")
        return real(*args, **kwargs)

    monkeypatch.setattr(repair, "plan_ompl", planned)
    start, goal = GRAZING_PATH[0], GRAZING_PATH[-1]
    params = dataclasses.replace(PARAMS, max_refinements=8)  # the budget the query failed with
    sol = solve_query(
        grazing_scene, start, goal, "rrtconnect", params=PlanParams(timeout_s=20.0),
        trajectory_params=params,
    )  # fmt: skip
    assert "CAG on the timed curve" in sol.stages and sol.extra["retime_repairs"] == "1"
    assert verify(grazing_scene, sol.trajectory, start, goal, PARAMS) == []
    assert sol.trajectory.peak_acceleration_fraction <= 1 + PARAMS.limit_tolerance


# the timing race's path for test query 686 (Ours, K = 1; condition (0.7, -0.075, 0.51), no
# clearance margin): the spline collides where the polyline is free; PCHIP, const_accel and
# denser knots free it, but each fallback re-tightens the limits from 1 and it times only at
# refinement 9 (8 were allowed)
FALLBACK_CONDITION = (0.7, -0.075, 0.51)
FALLBACK_PATH = np.array(
    [
        [-0.504981, -0.84961, 1.767642, -3.027091, -0.79141, 0.235192],
        [-1.134188, -1.061132, 1.83742, -2.452985, -0.4857, 0.479004],
        [-1.202576, -1.065466, 1.788619, -2.427598, -0.432463, 0.613907],
        [-1.241065, -1.053686, 1.718178, -2.44152, -0.38725, 0.772456],
        [-1.272451, -1.027236, 1.60983, -2.486289, -0.332316, 0.999617],
        [-1.312426, -0.972891, 1.4094, -2.584289, -0.240193, 1.408972],
        [-1.385274, -0.849532, 0.970634, -2.811137, -0.046225, 2.296295],
    ]
)


def test_a_curve_freed_only_by_the_last_fallbacks_times_within_the_budget(grazing_scene):
    from latentcgan.world.scene import Condition

    grazing_scene.set_condition(Condition(*FALLBACK_CONDITION))
    try:
        params = dataclasses.replace(PARAMS, clearance=0.0)
        traj = time_parameterise(grazing_scene, FALLBACK_PATH, params)
        assert verify(grazing_scene, traj, FALLBACK_PATH[0], FALLBACK_PATH[-1], params) == []
        assert traj.refinements > 8 and traj.curve == "pchip"
    finally:
        grazing_scene.set_condition(Condition(*GRAZING_CONDITION))
