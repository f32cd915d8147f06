"""OMPL baselines and CAG on the real scene."""

from __future__ import annotations

import numpy as np
import pytest

from latentcgan.errors import InputError
from latentcgan.planning.repair import (
    cag_repair,
    colliding_stretches,
    dense_postures,
    direct_rrtconnect,
    flange_length,
    flange_lengths,
    joint_length,
    path_is_free_early,
    plan_ompl,
    round_corners,
    segment_collisions,
    shortcut_path,
    shorten_path,
)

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


def test_segment_check_matches_scene_dense_check(scene):
    line = START + np.linspace(0, 1, 40)[:, None] * (GOAL - START)
    waypoint, segment, checks = segment_collisions(scene, line)
    k = int(segment.argmax())
    assert segment.any() and not scene.path_is_free(line)
    assert scene.path_is_free(line[: k + 1]) and not scene.path_is_free(line[k : k + 2])
    assert waypoint.tolist() == scene.collides(line).tolist()
    assert checks >= 40
    assert colliding_stretches(np.array([0, 1, 1, 0, 0, 1, 0], bool)) == [(1, 3), (5, 6)]


def test_cag_repairs_a_path_through_the_shelf_densely_free(scene):
    """The straight joint line from left of the shelf to its right runs through it (a planted
    obstacle): CAG must keep the free ends of the path and replace only the colliding stretch."""
    line = START + np.linspace(0, 1, 200)[:, None] * (GOAL - START)
    waypoint, segment, _ = segment_collisions(scene, line)
    assert segment.any()
    result = cag_repair(scene, line, seed=0, timeout_s=30.0)
    assert result.solved and result.needed and result.status == "repaired", result.status
    assert result.stretches == len(colliding_stretches(segment))
    assert np.array_equal(result.path[0], START) and np.array_equal(result.path[-1], GOAL)
    assert scene.path_is_free(result.path, max_step=0.01)
    first_bad = int(segment.argmax())
    assert np.array_equal(result.path[: first_bad - 10], line[: first_bad - 10])  # untouched
    free = cag_repair(scene, result.path)
    assert free.status == "free" and not free.needed and np.array_equal(free.path, result.path)


def _free_detour(scene):
    """A densely free but roundabout path: RRT-Connect's (unsimplified), each segment cut into
    10 with a small jitter kept only where the result stays free."""
    found = plan_ompl(scene, START, GOAL, timeout_s=20.0, seed=1, simplify=False).path
    rng = np.random.default_rng(0)
    pieces = [START[None]]
    for a, b in zip(found[:-1], found[1:], strict=True):
        inner = a + np.linspace(0, 1, 11)[1:-1, None] * (b - a)
        wiggled = inner + rng.normal(0, 0.02, inner.shape)
        trial = np.concatenate([pieces[-1][-1:], wiggled, b[None]])
        pieces.append(
            np.concatenate([wiggled, b[None]])
            if scene.path_is_free(trial)
            else np.concatenate([inner, b[None]])
        )
    path = np.concatenate(pieces)
    assert scene.path_is_free(path, max_step=0.01)
    return path


@pytest.mark.parametrize("method", ["shortcut", "ompl"])
def test_shortening_keeps_the_ends_the_dense_check_and_never_lengthens(scene, method):
    path = _free_detour(scene)
    result = shorten_path(scene, path, method, 0.01, budget_s=1.0, seed=0)
    assert np.array_equal(result.path[0], START) and np.array_equal(result.path[-1], GOAL)
    assert scene.path_is_free(result.path, max_step=0.01)
    assert result.length <= result.length_before == pytest.approx(joint_length(path))
    assert result.length < 0.9 * joint_length(path) and result.shortcuts > 0
    assert result.length == pytest.approx(joint_length(result.path))
    assert result.checks > 0 and result.method == method
    if method == "shortcut":  # seeded, and a zero budget changes nothing
        again = shorten_path(scene, path, method, 0.01, budget_s=1.0, seed=0)
        assert np.array_equal(again.path, result.path)
        idle = shorten_path(scene, path, method, 0.01, budget_s=0.0)
        assert np.array_equal(idle.path, path) and idle.shortcuts == 0
    with pytest.raises(InputError, match="shorten method"):
        shorten_path(scene, path, "spline")


def test_shortcut_pair_choices_each_give_a_free_shorter_path_and_a_bad_one_is_refused(scene):
    path = _free_detour(scene)
    flange = {}
    for pick in ("uniform", "joint", "flange"):
        result = shortcut_path(scene, path, 0.01, budget_s=None, seed=0, pick=pick)
        assert np.array_equal(result.path[0], START) and np.array_equal(result.path[-1], GOAL)
        assert scene.path_is_free(result.path, max_step=0.01)
        assert result.length < joint_length(path)
        flange[pick] = flange_length(scene, result.path)
    assert max(flange.values()) < flange_length(scene, path)
    with pytest.raises(InputError, match="shortcut pick 'nearest'"):
        shortcut_path(scene, path, pick="nearest")


def test_early_exit_dense_check_agrees_with_the_segment_check(scene):
    line = START + np.linspace(0, 1, 40)[:, None] * (GOAL - START)
    free_path = _free_detour(scene)
    for path in (line, free_path, line[:5]):
        _, segment, n = segment_collisions(scene, path)
        free, spent = path_is_free_early(scene, path)
        assert free == (not segment.any()) and spent <= n
        assert len(dense_postures(path)) == n
    assert path_is_free_early(scene, line)[1] < segment_collisions(scene, line)[2] / 4


def test_dense_check_of_a_path_with_free_waypoints_checks_only_between_them(scene):
    # free waypoints, a colliding segment between them: still caught; a free path: the same
    # verdict with every waypoint's check left out
    hop = np.stack([START, GOAL])
    assert scene.is_free(START) and scene.is_free(GOAL)
    assert path_is_free_early(scene, hop, waypoints_free=True)[0] is False
    free_path = _free_detour(scene)
    assert all(scene.is_free(q) for q in free_path)
    free, spent = path_is_free_early(scene, free_path, waypoints_free=True)
    assert free and spent == len(dense_postures(free_path)) - len(free_path)
    assert path_is_free_early(scene, free_path[[0, 0]], waypoints_free=True) == (True, 0)


def test_cag_policy_goes_direct_on_many_stretches_or_an_exhausted_budget(scene):
    line = START + np.linspace(0, 1, 200)[:, None] * (GOAL - START)
    many = cag_repair(scene, line, seed=0, timeout_s=30.0, max_stretches=0)
    assert many.solved and many.status == "direct RRT-Connect after 1 colliding stretches"
    spent = cag_repair(scene, line, seed=0, timeout_s=30.0, stretch_budget_s=0.0)
    assert spent.solved and spent.status.startswith("direct RRT-Connect after timeout")
    wide = cag_repair(scene, line, seed=0, timeout_s=30.0, max_span=0.0)
    assert wide.solved and "colliding stretches spanning" in wide.status
    for r in (many, spent, wide):
        assert np.array_equal(r.path[0], START) and np.array_equal(r.path[-1], GOAL)
        assert scene.path_is_free(r.path, max_step=0.01)
    kept = cag_repair(
        scene, line, seed=0, timeout_s=30.0, max_stretches=1, max_span=10.0, shortcut=False
    )
    assert kept.status == "repaired" and scene.path_is_free(kept.path, max_step=0.01)


def test_corner_rounding_cuts_corners_where_free_and_stays_densely_free(scene):
    """Chaikin rounds on a shortcut path: more vertices, no longer, the same ends, densely
    free; a corner whose cut would collide is kept (a constructed pocket)."""
    short = shorten_path(scene, _free_detour(scene), "shortcut", 0.01, 1.0).path
    for rounds in (1, 3):
        rounded, checks = round_corners(scene, short, 0.01, rounds)
        assert len(rounded) > len(short) and checks > 0
        assert joint_length(rounded) <= joint_length(short) + 1e-12
        assert np.array_equal(rounded[0], START) and np.array_equal(rounded[-1], GOAL)
        assert scene.path_is_free(rounded, max_step=0.01)

    class Pocket:  # an obstacle inside the corner's cut, off the polyline itself
        def collides(self, theta):
            q = np.atleast_2d(theta)
            return (q[:, 0] > 0.05) & (q[:, 0] < 0.2) & (q[:, 1] > 0.8) & (q[:, 1] < 0.95)

    corner = np.zeros((3, 6))
    corner[1, 1], corner[2, :2] = 1.0, 1.0  # (0, 0) -> (0, 1) -> (1, 1)
    kept, _ = round_corners(Pocket(), corner, 0.01, 1)
    assert np.array_equal(kept, corner)
    cut, _ = round_corners(Pocket(), corner, 0.01, 1, cut=0.05)  # a smaller cut misses it
    assert len(cut) == 4 and not Pocket().collides(cut).any()


def test_greedy_pass_pays_one_dense_check_per_hop_where_the_coarse_check_misleads(
    scene, monkeypatch
):
    """The greedy pass's coarse search can pick a hop that collides densely (the coarse
    postures miss a thin obstacle). A fake checker on a straight 40-waypoint path: motions of
    up to 10 waypoints pass the coarse check, of up to 7 the dense one. Every hop of the result
    must be densely free, and each is found by coarse searches with exactly one dense check
    that passes (the accepted hop's): a dense binary search would pay a whole dense check for
    every free probe."""
    from latentcgan.planning import repair

    path = np.zeros((40, 6))
    path[:, 0] = np.linspace(0.0, 0.39, 40)
    index = {round(float(q[0]) * 100): k for k, q in enumerate(path)}
    dense_free = []

    def motion_free(self, a, b, coarse_only=False):
        i, j = index[round(float(a[0]) * 100)], index[round(float(b[0]) * 100)]
        self.checks += 1
        free = j - i <= (10 if coarse_only else 7)
        if free and not coarse_only:
            dense_free.append((i, j))
        return free

    monkeypatch.setattr(repair._Checker, "motion_free", motion_free)
    out = shortcut_path(scene, path, budget_s=None, tries=0, rounds=0)
    hops = [index[round(float(q[0]) * 100)] for q in out.path]
    assert hops[0] == 0 and hops[-1] == 39
    assert all(0 < b - a <= 7 for a, b in np.c_[hops[:-1], hops[1:]])  # each densely free
    assert len(dense_free) == len(hops) - 1  # one passing dense check per hop


def test_the_direct_restart_is_rrtconnects_path_densely_checked_and_flange_lengths_batch(scene):
    path, checks, status = direct_rrtconnect(scene, START, GOAL, 20.0, 3)
    ompl = plan_ompl(scene, START, GOAL, "rrtconnect", 20.0, 3)  # the same seeded call
    assert np.array_equal(path, ompl.path) and checks > ompl.checks and status == ompl.status
    assert scene.path_is_free(path, max_step=0.01)
    inside_floor = np.array([0.0, 1.9, 0.0, 0.0, 0.0, 0.0])
    none, _, status = direct_rrtconnect(scene, inside_floor, GOAL, 1.0, 0)
    assert none is None and "start" in status
    line = START + np.linspace(0, 1, 30)[:, None] * (GOAL - START)
    paths = np.stack([line, line[::-1], path[np.linspace(0, len(path) - 1, 30).astype(int)]])
    batch = flange_lengths(scene, paths)
    assert batch.shape == (3,) and batch[0] > 0.1
    assert batch.tolist() == [flange_length(scene, p) for p in paths]
    assert np.isclose(batch[0], batch[1])  # reversed: the same chords
