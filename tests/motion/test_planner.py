"""The batched latent planner (issue 12): candidate curves, one G call for all of them, the
cheap-first check, K = 1 as before, the CAG fallback, and the three-line Python API."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

import latentcgan
from latentcgan.config import ModelParams, PlanParams
from latentcgan.errors import InputError
from latentcgan.learning.models import build_model
from latentcgan.motion import planner as planner_module
from latentcgan.motion.planner import Planner
from latentcgan.planning import repair
from latentcgan.planning.latent import (
    candidate_controls,
    candidate_curves,
    latent_line,
    plan_latent,
)
from latentcgan.planning.repair import cag_repair, check_candidates
from latentcgan.world.scene import Condition

# left and right of the shelf: the straight joint line between them hits it (test_repair.py)
START = np.array([1.2, -1.0, 1.2, -0.6, 1.57, 0.0])
GOAL = np.array([-1.2, -1.0, 1.2, -0.6, 1.57, 0.0])
# a query where some joint-space Bézier curves are free and the straight line is not
START2 = np.array([0.9413, -1.2464, 1.6022, -0.5386, 2.5371, -2.1708])
GOAL2 = np.array([-0.9527, -1.0745, -0.0377, 0.1396, -0.1317, 0.2585])
STEPS = 40
CONDITION = Condition(0.65, 0.0, 0.55)


pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def model():
    """Tiny untrained model; E near the identity, G a non-linear warp of it (test_latent.py)."""
    m = build_model(ModelParams(trunk=(32,) * 7, conv_channels=(2,) * 5, obs_width=16), seed=1)
    return m


def planner_for(model, scene, k: int, **params) -> Planner:
    p = PlanParams(steps=STEPS, candidates=k, timeout_s=20.0, **params)
    planner = Planner(model, p, scene)
    planner.set_condition(CONDITION)
    return planner


def test_candidates_start_with_the_straight_line_and_stay_in_the_cube():
    zs, zg = torch.tensor([0.1] * 6), torch.tensor([0.8, 0.2, 0.5, 0.9, 0.3, 0.6])
    curves = candidate_curves(zs, zg, candidate_controls(8, seed=0), STEPS)
    assert curves.shape == (8, STEPS, 6)
    assert torch.equal(curves[0], latent_line(zs[None], zg[None], STEPS)[0])
    assert torch.equal(curves[:, 0], zs.expand(8, 6)) and torch.equal(
        curves[:, -1], zg.expand(8, 6)
    )
    assert curves.min() >= 0 and curves.max() <= 1
    assert not torch.allclose(curves[1], curves[0])  # the others are bent
    # a larger K only adds curves; K = 1 is the line alone; seeded
    assert np.array_equal(candidate_controls(16)[:7], candidate_controls(8))
    assert len(candidate_curves(zs, zg, candidate_controls(1), STEPS)) == 1


def test_a_batch_gives_the_same_paths_and_verdicts_as_one_by_one(model, scene):
    """All K curves through G in one call = each alone; the proposal's choice = the best (in its
    ranking) of the candidates that are densely free when checked one by one. The joint-space
    planner (G = E = identity) on a query where the line collides and some curves do not."""
    scene.set_condition(CONDITION)
    planner = planner_for(model, scene, 8)
    latent = planner.propose(START, GOAL).latent
    batch = planner.generate(latent)
    alone = np.stack([planner.generate(latent[k : k + 1])[0] for k in range(8)])
    assert np.allclose(batch, alone, atol=1e-5)

    joint = Planner(None, PlanParams(steps=STEPS, candidates=8), scene)
    joint.set_condition(CONDITION)
    prop = joint.propose(START2, GOAL2)
    alone = np.stack([joint.generate(prop.latent[k : k + 1])[0] for k in range(8)])
    free = [k for k in range(8) if scene.path_is_free(alone[k], max_step=0.01)]
    assert 0 not in free and len(free) >= 1  # the constructed mix
    verdicts = [check_candidates(scene, alone[k : k + 1]).chosen == 0 for k in range(8)]
    assert verdicts == [k in free for k in range(8)]
    ranked = [int(k) for k in prop.order if k in free]
    assert prop.chosen == ranked[0] and np.allclose(prop.path, alone[prop.chosen])
    before = prop.order[: list(prop.order).index(prop.chosen)]  # ranked better, seen colliding
    assert (prop.colliding[free] == 0).all() and (prop.colliding[before] > 0).all()
    result = joint.plan(START2, GOAL2)  # a free candidate: no CAG, only the seams checked
    assert result.free_without_cag and not result.repaired and result.candidate == prop.chosen
    assert scene.path_is_free(result.path)


def test_the_chosen_candidate_is_densely_free(scene):
    """Constructed: two colliding candidates (the straight joint line and a copy) and a free one
    (an RRT-Connect path, subdivided): the check picks the free one, which passes the dense
    check, and ranks the colliding ones by the waypoints seen colliding."""
    scene.set_condition(CONDITION)
    found = repair.plan_ompl(scene, START, GOAL, timeout_s=20.0, seed=0).path
    n = 10  # postures per segment: the subdivided polyline is the planner's path itself
    free = np.concatenate(
        [
            a + np.linspace(0, 1, n, endpoint=False)[:, None] * (b - a)
            for a, b in zip(found[:-1], found[1:], strict=True)
        ]
        + [found[-1:]]
    )
    line = START + np.linspace(0, 1, len(free))[:, None] * (GOAL - START)
    paths = np.stack([line, line[::-1].copy(), free])
    check = check_candidates(scene, paths, order=np.array([1, 0, 2]))
    assert not scene.path_is_free(line) and scene.path_is_free(free)
    assert check.chosen == 2 and scene.path_is_free(paths[check.chosen], max_step=0.01)
    assert check.colliding[0] > 0 and check.colliding[1] > 0 and check.colliding[2] == 0
    none_free = check_candidates(scene, paths[:2], order=np.array([1, 0]))
    assert none_free.chosen is None and none_free.dense_checked == 0
    assert none_free.fewest_colliding(np.array([1, 0])) == 1  # a tie: the better ranked


@pytest.mark.parametrize("start, goal", [(START, GOAL), (START, START * 0.9)])
def test_k1_reproduces_the_straight_line_planner(model, scene, start, goal):
    """K = 1: the same generated path and the same CAG result as plan_latent + cag_repair."""
    scene.set_condition(CONDITION)
    if not scene.is_free(goal):
        pytest.skip("constructed goal collides")
    planner = planner_for(model, scene, 1, shorten="none", repair="cag")  # the paper's
    result = planner.plan(start, goal)
    before = plan_latent(model, planner.depth, start, goal, steps=STEPS)
    assert np.allclose(result.generated, before.joint_path, atol=1e-6)
    cag = cag_repair(scene, before.joint_path, start, goal, 20.0, 0)
    assert result.candidate == 0 and result.solved == cag.solved
    assert result.status.split(" ")[0] == cag.status.split(" ")[0]
    if cag.solved and cag.status == "free":
        assert np.allclose(result.path, cag.path, atol=1e-6)
    assert scene.path_is_free(result.path)


def test_cag_widens_a_window_it_cannot_repair(scene, monkeypatch):
    """The first RRT-Connect call on a stretch fails (a narrow passage, simulated): the window is
    widened to free postures farther out and repaired; the path is densely free."""
    real, calls = repair.plan_ompl, []

    def flaky(scene_, a, b, *args, **kwargs):
        calls.append((np.array(a), np.array(b), kwargs.get("simplify", True)))
        if len(calls) == 1:
            return repair.OmplResult(None, 0.0, 0.0, 0, "rrtconnect", "Timeout (simulated)")
        return real(scene_, a, b, *args, **kwargs)

    monkeypatch.setattr(repair, "plan_ompl", flaky)
    line = START + np.linspace(0, 1, 200)[:, None] * (GOAL - START)
    result = cag_repair(scene, line, seed=0, timeout_s=30.0)
    assert result.status == "repaired", result.status
    assert len(calls) == 2 and not calls[1][2]
    idx = [[int(np.argmin(np.abs(line - q).sum(1))) for q in c[:2]] for c in calls]
    assert idx[1][0] < idx[0][0] and idx[1][1] > idx[0][1]  # wider on both sides
    assert scene.path_is_free(result.path)


def test_cag_plans_start_to_goal_directly_as_a_last_resort(scene, monkeypatch):
    real = repair.plan_ompl

    def no_stretch(scene_, a, b, *args, **kwargs):
        if not kwargs.get("simplify", True):  # every window repair fails
            return repair.OmplResult(None, 0.0, 0.0, 0, "rrtconnect", "Timeout (simulated)")
        return real(scene_, a, b, *args, **kwargs)

    monkeypatch.setattr(repair, "plan_ompl", no_stretch)
    line = START + np.linspace(0, 1, 200)[:, None] * (GOAL - START)
    result = cag_repair(scene, line, seed=0, timeout_s=30.0)
    assert result.solved and result.status.startswith("direct RRT-Connect"), result.status
    assert np.array_equal(result.path[0], START) and np.array_equal(result.path[-1], GOAL)
    assert scene.path_is_free(result.path)
    # the paper's CAG alone (no fallback) fails on the same case
    assert not cag_repair(scene, line, seed=0, timeout_s=30.0, fallback=False).solved


def test_planner_api_in_three_lines(model):
    """The README's three lines (there with Planner.load), on a tiny model."""
    planner = latentcgan.Planner(model, PlanParams(steps=STEPS, timeout_s=20.0))
    planner.set_condition(0.65, 0.0, 0.55)
    result = planner.plan(START, GOAL)
    assert result.solved and planner.scene.path_is_free(result.path)
    assert np.array_equal(result.path[0], START) and np.array_equal(result.path[-1], GOAL)
    assert result.seconds["total"] > 0 and result.candidates == 16


def test_the_planner_runs_a_flow_model_whose_line_ends_are_exact(scene):
    """The flow extension (model.kind: flow): E = G^-1, so the straight line's ends decode to the
    query's postures; candidates, CAG and the objective optimisation run on it unchanged."""
    flow = ModelParams(
        conv_channels=(2,) * 5,
        obs_width=8,
        kind="flow",
        flow_transforms=2,
        flow_bins=4,
        flow_hidden=(8,),
        flow_context=4,
    )
    m = build_model(flow, seed=2)
    with torch.no_grad():
        gen = torch.Generator().manual_seed(0)
        for p in m.generator.parameters():
            p.add_(0.3 * torch.randn(p.shape, generator=gen))
    planner = planner_for(m, scene, 4)
    result = planner.plan(START2, GOAL2)
    assert result.solved and planner.scene.path_is_free(result.path)
    depth = planner.depth
    line = m.generate(m.encode(np.stack([START2, GOAL2]), depth), depth)
    np.testing.assert_allclose(line, np.stack([START2, GOAL2]), atol=1e-4)


def test_the_found_path_is_shortened_under_the_dense_check(model, scene):
    """objective None: the planner's path (here repaired by CAG) is shortened by our shortcut
    within its budget: the same exact ends, densely free, no longer than unshortened; with
    ``shorten: none`` it is the path CAG gave."""
    scene.set_condition(CONDITION)
    plain = planner_for(model, scene, 4, shorten="none").plan(START, GOAL)
    short = planner_for(model, scene, 4, shorten="shortcut", shorten_budget_s=1.0).plan(START, GOAL)
    assert plain.solved and short.solved
    assert repair.joint_length(short.path) < repair.joint_length(plain.path)
    assert np.array_equal(short.path[0], START) and np.array_equal(short.path[-1], GOAL)
    assert scene.path_is_free(short.path, max_step=0.01)
    assert short.seconds["shorten"] > 0 and plain.seconds["shorten"] < 1e-3  # not run
    assert short.seconds["total"] >= short.seconds["shorten"]


@pytest.mark.parametrize("simplify", [True, False])
@pytest.mark.parametrize("policy", ["direct", "auto"])
def test_the_repair_policy_starts_over_with_rrt_connect(scene, monkeypatch, policy, simplify):
    """The straight joint line through the shelf (joint-space planner, K = 1). ``repair:
    direct``: no stretch is repaired, RRT-Connect plans start -> goal (simplified by OMPL as
    the baseline is, not shortened again; ``direct_simplify: false``: unsimplified, the shortening
    alone); ``auto`` with a zero CAG budget: the same after CAG gave up."""
    scene.set_condition(CONDITION)
    calls = []
    real = repair.plan_ompl

    def spy(scene_, a, b, *args, **kwargs):
        calls.append((np.array_equal(a, START) and np.array_equal(b, GOAL), kwargs))
        return real(scene_, a, b, *args, **kwargs)

    monkeypatch.setattr(repair, "plan_ompl", spy)
    planner = planner_for(  # the joint line
        None, scene, 1, repair=policy, repair_budget_s=0.0, direct_simplify=simplify
    )
    result = planner.plan(START, GOAL)
    assert not result.free_without_cag
    assert result.solved and result.status.startswith("direct RRT-Connect"), result.status
    assert calls and calls[-1][0] and calls[-1][1]["simplify"] is simplify
    assert all(not whole for whole, _ in calls[:-1])  # only stretches before the direct call
    assert scene.path_is_free(result.path, max_step=0.01)


def test_a_direct_path_simplified_by_ompl_is_not_shortened_again(scene, monkeypatch):
    """``repair: direct`` with ``direct_simplify``: the path goes out as OMPL simplified it
    (``shorten_direct: false``, the default); ``shorten_direct: true`` or an unsimplified
    direct path: our shortening runs on it."""
    scene.set_condition(CONDITION)
    calls = []
    real = planner_module.shorten_path

    def spy(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(planner_module, "shorten_path", spy)
    for simplify, again, runs in ((True, False, 0), (True, True, 1), (False, False, 1)):
        calls.clear()
        result = planner_for(
            None, scene, 1, repair="direct", direct_simplify=simplify, shorten_direct=again
        ).plan(START, GOAL)
        assert result.solved and result.status.startswith("direct RRT-Connect"), result.status
        assert len(calls) == runs, (simplify, again)
        assert scene.path_is_free(result.path, max_step=0.01)


@pytest.mark.parametrize(
    "start, goal, expected", [(START2, GOAL2, "kept"), (GOAL2, START2, "restarted")]
)
def test_a_detour_is_raced_against_a_direct_rrt_connect(scene, monkeypatch, start, goal, expected):
    """``plan.detour_restart``: a final path longer than that times the straight joint distance
    gets a direct start -> goal RRT-Connect (simplified, within ``detour_budget_s``); the shorter
    in joint space is kept, densely free, with the exact ends (here ours one way, RRT-Connect's
    the other way). Off (0) or a ratio the path stays under: no such call. An RRT-Connect path
    longer than ours: ours is kept."""
    scene.set_condition(CONDITION)
    calls, forced = [], {}
    real = repair.plan_ompl

    def spy(scene_, a, b, *args, **kwargs):
        out = real(scene_, a, b, *args, **kwargs)
        if forced.get("longer") is not None:  # a longer free path than the planner's
            out = dataclasses.replace(out, path=forced["longer"])
        calls.append(((a, b, args, kwargs), out))
        return out

    monkeypatch.setattr(repair, "plan_ompl", spy)

    def plan(**params):
        calls.clear()
        planner = planner_for(None, scene, 4, shorten_budget_s=None, **params)  # no clock
        return planner.plan(start, goal)

    plain = plan()
    assert plain.solved and plain.free_without_cag and not calls and plain.detour == ""
    ratio = repair.joint_length(plain.path) / np.linalg.norm(goal - start)
    assert ratio > 1.0
    assert plan(detour_restart=ratio * 1.01).detour == "" and not calls  # under the ratio
    raced = plan(detour_restart=1.0, detour_budget_s=2.0)
    assert len(calls) == 1
    (a, b, args, kwargs), theirs = calls[0]
    assert np.array_equal(a, start) and np.array_equal(b, goal)
    assert args[:2] == ("rrtconnect", 2.0) and kwargs["simplify"] is True
    assert raced.detour == expected and raced.free_without_cag
    assert scene.path_is_free(raced.path, max_step=0.01)
    assert np.array_equal(raced.path[0], start) and np.array_equal(raced.path[-1], goal)
    mine, other = repair.joint_length(plain.path), repair.joint_length(theirs.path)
    assert repair.joint_length(raced.path) == pytest.approx(min(mine, other))
    if expected == "restarted":
        assert np.array_equal(raced.path, theirs.path) and not raced.repaired
        assert raced.status.startswith("direct RRT-Connect after a detour (free:")
    else:
        assert np.array_equal(raced.path, plain.path) and raced.status == "free"
    forced["longer"] = np.concatenate([plain.path, plain.path[::-1][1:], plain.path[1:]])
    kept = plan(detour_restart=1.0, detour_budget_s=2.0)
    assert len(calls) == 1 and kept.detour == "kept" and np.array_equal(kept.path, plain.path)


def test_detour_params_are_checked():
    with pytest.raises(InputError, match="detour_restart=0.5"):
        PlanParams(detour_restart=0.5).validate()
    with pytest.raises(InputError, match="detour_budget_s=0"):
        PlanParams(detour_budget_s=0.0).validate()


def test_degenerate_queries_stay_put_or_go_straight(model, scene):
    """start = goal: a path of that one posture (no motion); start and goal within one dense
    step: the straight joint segment; a colliding start: refused in the status, no path."""
    scene.set_condition(CONDITION)
    planner = planner_for(model, scene, 4)
    same = planner.plan(START, START.copy())
    assert same.solved and same.path.shape == (1, 6) and np.array_equal(same.path[0], START)
    assert same.status == "start = goal" and same.checks == 1
    near = START + np.array([0.004, -0.009, 0.0, 0.002, 0.0, 0.01])
    close = planner.plan(START, near)
    assert close.solved and np.array_equal(close.path, np.stack([START, near]))
    assert scene.path_is_free(close.path, max_step=0.01)
    inside_floor = np.array([0.0, 1.9, 0.0, 0.0, 0.0, 0.0])
    bad = planner.plan(inside_floor, inside_floor)
    assert not bad.solved and "start collides" in bad.status
    farther = START + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.011])  # beyond one dense step
    assert planner.plan(START, farther).candidates == 4  # planned as any query


def test_planner_load_takes_the_checkouts_params_and_variant(model, tmp_path, monkeypatch):
    """Issue 25: Planner.load() as `latentcgan plan`: the plan section and the planning
    variant of the checkout's params.yaml, a scene keeping trajectory.clearance; outside a
    checkout the defaults, and no path is one line naming where the shipped weights are."""
    import shutil

    import yaml
    from conftest import REPO as repo

    from latentcgan.config import TrajectoryParams
    from latentcgan.errors import InputError
    from latentcgan.learning.models import save_model

    root = tmp_path / "checkout"
    (root / "models/mine").mkdir(parents=True)
    params = yaml.safe_load((repo / "params.yaml").read_text())
    params["plan"].update(variant="mine", candidates=3, steps=STEPS)
    params["trajectory"].update(clearance=0.02)
    (root / "params.yaml").write_text(yaml.safe_dump(params))
    shutil.copy(repo / "dvc.yaml", root / "dvc.yaml")
    save_model(root / "models/mine/model.pt", model)
    monkeypatch.chdir(root)
    planner = Planner.load()
    assert planner.params.candidates == 3 and planner.params.variant == "mine"
    assert planner.scene.clearance_margin == 0.02
    planner.set_condition(0.65, 0.0, 0.55)
    result = planner.plan(START2, GOAL2)
    assert result.solved and result.candidates == 3
    explicit = PlanParams(steps=STEPS, candidates=2)
    assert Planner.load("models/mine", explicit).params == explicit  # given params win
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    outside = Planner.load(root / "models/mine")
    assert outside.params == PlanParams()
    assert outside.scene.clearance_margin == TrajectoryParams().clearance
    with pytest.raises(InputError, match=r"pass a path .*the shipped weights are in"):
        Planner.load()


@pytest.mark.parametrize("rank", ["joint", "flange"])
def test_candidates_free_at_their_coarse_waypoints_are_ranked_by_joint_or_flange_length(
    scene, rank
):
    """``plan.candidate_rank``: the first candidate the dense check tries is, of those free at
    the first round's waypoints, the shortest in joint space along them, or with ``flange`` the
    one whose flange path along them is shortest (on this query the two differ)."""
    scene.set_condition(CONDITION)
    planner = planner_for(None, scene, 16, candidate_rank=rank)  # the joint-space curves
    prop = planner.propose(START2, GOAL2)
    t = prop.latent.shape[1]
    coarse = np.unique(np.r_[np.arange(0, t, planner.stride), t - 1])
    head = np.zeros(len(coarse), dtype=bool)
    head[::4] = head[-1] = True
    first = planner.generate(prop.latent[:, coarse[head]])
    alive = np.flatnonzero(~scene.collides(first.reshape(-1, 6)).reshape(16, -1).any(axis=1))
    assert len(alive) > 1
    joint = repair.joint_length
    lengths = {
        "joint": np.array([joint(first[c]) for c in alive]),
        "flange": np.array(
            [
                np.linalg.norm(np.diff(scene.flange_position(first[c]), axis=0), axis=1).sum()
                for c in alive
            ]  # fmt: skip
        ),
    }
    assert alive[np.argmin(lengths["joint"])] != alive[np.argmin(lengths["flange"])]
    ranked = prop.order[: len(alive)]
    assert sorted(ranked) == sorted(alive)
    assert np.all(np.diff(lengths[rank][np.searchsorted(alive, ranked)]) >= 0)


def test_started_over_reads_the_repair_statuses():
    """``started_over`` / ``PlanResult.restarted``: the one test for a direct restart (a path),
    not for a failure that also names the direct RRT-Connect."""
    from latentcgan.planning.repair import started_over

    assert started_over("direct RRT-Connect after 3 stretches spanning 0.67 rad")
    assert not started_over("free") and not started_over("repaired")
    assert not started_over("CAG failed on 2 stretches; direct timeout")
