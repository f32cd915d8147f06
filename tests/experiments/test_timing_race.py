"""The timing race in-process at tiny size (issue 12): every method on every query, interleaved,
the same seed and cap for CAG and RRT-Connect; K = 1 and K rows and the joint-space baseline."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from latentcgan.config import ModelParams, TimingParams
from latentcgan.experiments.timing_race import (
    METHODS,
    TIMED_METHODS,
    condition_feature_stats,
    growth_rows,
    growth_slopes,
    run_timing,
    summarize,
    table3_markdown,
)
from latentcgan.learning.models import build_model
from latentcgan.planning.repair import joint_length
from latentcgan.world.queries import Queries

# left -> right through the shelf, and upper -> bottom (the CLI test's query)
STARTS = np.array(
    [[1.2, -1.0, 1.2, -0.6, 1.57, 0.0], [0.9413, -1.2464, 1.6022, -0.5386, 2.5371, -2.1708]]
)
GOALS = np.array(
    [[-1.2, -1.0, 1.2, -0.6, 1.57, 0.0], [-0.9527, -1.0745, -0.0377, 0.1396, -0.1317, 0.2585]]
)


@pytest.fixture(scope="module")
def race(scene):
    torch.set_num_threads(1)
    m = build_model(
        ModelParams(trunk=(16,) * 7, conv_channels=(2,) * 5, obs_width=16, residual=True)
    )
    with torch.no_grad():  # E = identity, G a warp of it
        m.encoder.out.weight.zero_()
        m.encoder.out.bias.zero_()
        m.generator.out.weight.mul_(10.0)
    queries = Queries(
        split=np.array(["test", "test"]),
        condition_index=np.array([0, 0]),
        condition=np.array([[0.65, 0.0, 0.55]] * 2),
        query_index=np.array([0, 1]),
        start=STARTS,
        goal=GOALS,
        start_region=np.array(["left", "upper"]),
        goal_region=np.array(["right", "bottom"]),
    )
    p = TimingParams(trials=2, timeout_s=5.0, cag_timeout_s=5.0, steps=40, candidates=4)
    depth = scene.depth_image()[None]
    trials, features = run_timing(m, scene, queries, depth, np.array([0, 1]), p)
    return trials, features, queries, p


def test_every_method_runs_on_every_query_in_order(race):
    trials, features, _, _ = race
    runs = ["ours_wo_cag_k1", "ours_wo_cag", "ours_k1", "ours", "joint_curves", "rrtconnect", "rrt"]
    runs.append("rrtconnect_solve")
    assert set(runs) | {"ours_only_cag"} == set(METHODS)
    assert [t.method for t in trials] == runs * 4  # interleaved per query and trial
    assert len(features) == 1  # condition features once per condition
    k1 = [t for t in trials if t.method == "ours_wo_cag_k1"]
    assert all(t.detail["candidates"] == 1 and t.detail["candidate"] == 0 for t in k1)
    for t in trials:
        if t.method in ("ours", "ours_k1"):  # CAG's success is a densely free path, exact ends
            assert t.success and t.path is not None
            assert np.array_equal(t.path[0], STARTS[t.query])


def test_summary_and_table_have_k_rows_ratios_and_cag_against_rrtconnect(race):
    trials, features, queries, p = race
    met = summarize(trials, queries, p)
    met.update(
        machine="test",
        growth_slopes=growth_slopes(growth_rows(trials)),
        condition_features_ms=condition_feature_stats(features),
    )
    assert met["overall"]["ours"]["success_rate"] == 100.0
    assert met["overall"]["ours_k1"]["success_rate"] == 100.0
    assert met["cag_vs_rrtconnect"]["ours_failed_rrtconnect_solved"] == 0
    assert met["cag_vs_rrtconnect_k1"]["ours_failed_rrtconnect_solved"] == 0
    assert met["pairs"]["left-right"]["ours_over_rrtconnect_median"] > 0
    assert met["overall"]["joint_curves"]["trials"] == 4
    table = table3_markdown(met, p, "test")
    assert "Ours w/o CAG, K = 1" in table and "Ours w/o CAG, K = 4" in table
    assert "Joint-space curves, K = 4" in table and "per start-goal pair" in table


def test_what_the_user_gets_lengths_durations_jerk_and_ratios(race, scene):
    """Every successful path has its joint-space length; TOPP-RA timed the first trial of each
    (query, method) with a whole motion, not the second; the solve-only row is RRT-Connect's
    unsimplified path (no shorter than the simplified one); the ratios are the medians'."""
    trials, _, queries, p = race
    for t in trials:
        if t.success and t.path is not None:
            assert t.detail["joint_length_rad"] == pytest.approx(joint_length(t.path))
        timed = t.success and t.method in TIMED_METHODS and t.trial == 0
        assert ("duration_s" in t.detail or "timing_error" in t.detail) == timed
        if "duration_s" in t.detail:
            assert t.detail["duration_s"] > 0 and t.detail["peak_jerk_rad_s3"] > 0
    by = {(t.method, t.query, t.trial): t for t in trials}
    for q in (0, 1):
        solve, simple = by[("rrtconnect_solve", q, 0)], by[("rrtconnect", q, 0)]
        assert solve.detail["solve_s"] <= solve.time_s
        assert simple.detail["joint_length_rad"] <= solve.detail["joint_length_rad"] + 1e-9
    met = summarize(trials, queries, p)
    ours, ref = met["overall"]["ours"], met["overall"]["rrtconnect"]
    ratio = met["ratios_to_rrtconnect"]["ours"]
    assert ratio["duration_median"] == pytest.approx(
        ours["duration_s"]["median"] / ref["duration_s"]["median"]
    )
    assert ratio["time_mean"] == pytest.approx(ours["time_ms"]["mean"] / ref["time_ms"]["mean"])
    assert met["ratios_to_rrtconnect"]["rrtconnect"]["joint_length_median"] == 1.0
    met.update(machine="test", growth_slopes={}, condition_features_ms={})
    table = table3_markdown(met, p, "test")
    assert "What the user gets" in table and "RRT Connect, solve only" in table
    assert f"{ours['duration_s']['median']:.2f} ({ratio['duration_median']:.2f})" in table


def test_rrt_can_run_on_fewer_trials_than_the_others(scene):
    """``rrt_trials``: RRT on the first n trials of each query only; the rest as before."""
    m = build_model(ModelParams(trunk=(8,) * 7, conv_channels=(1,) * 5, obs_width=8))
    queries = Queries(
        split=np.array(["test"]),
        condition_index=np.array([0]),
        condition=np.array([[0.65, 0.0, 0.55]]),
        query_index=np.array([0]),
        start=STARTS[1:],
        goal=GOALS[1:],
        start_region=np.array(["upper"]),
        goal_region=np.array(["bottom"]),
    )
    p = TimingParams(trials=2, rrt_trials=1, steps=20, candidates=2, time_trials=0)
    trials, _ = run_timing(m, scene, queries, scene.depth_image()[None], np.array([0]), p)
    assert [t.trial for t in trials if t.method == "rrt"] == [0]
    assert [t.trial for t in trials if t.method == "rrtconnect"] == [0, 1]
    assert not any("duration_s" in t.detail for t in trials)  # time_trials 0
