"""Best-snapshot selection (issue 24, ``train.select_every`` > 0): held-out training conditions,
model.pt = the networks at the selected step, resume, and the params' checks."""

import dataclasses

import numpy as np
import pytest
import torch
import yaml
from conftest import REPO, tiny_train_params

from latentcgan.config import TrainParams, load_section, load_variants
from latentcgan.errors import InputError
from latentcgan.learning import train as T
from latentcgan.learning.models import load_model
from latentcgan.learning.quality import build_quality_set, evaluate_quality
from latentcgan.motion.selection import candidate_success
from latentcgan.world.conditions import conditions
from latentcgan.world.regions import REGIONS
from latentcgan.world.scene import JOINT_LOWER, JOINT_UPPER, Scene

MODEL, PARAMS = tiny_train_params()
SELECT = dataclasses.replace(PARAMS, select_every=2, select_conditions=4, select_queries=2)
NETS = ("generator", "encoder", "discriminator")


def _train(tiny_data, tmp_path, name, params=SELECT, **kw):
    ds, depth = tiny_data
    d = tmp_path / name
    kw.setdefault("candidate_score", candidate_success)
    out = T.train(
        MODEL, params, "full", ds, depth, d / "model.pt", d / "live", d / "resume.pt", **kw
    )
    return out, d


def _path_targets(ds, points: int = 5) -> dict:
    """Two straight target lines per training condition of ``ds`` (as data/path_targets.npz)."""
    ci = np.repeat(np.asarray(ds.condition_index), 2)
    rng = np.random.default_rng(3)
    s, g = (rng.uniform(JOINT_LOWER, JOINT_UPPER, (len(ci), 1, 6)) for _ in range(2))
    t = np.linspace(0.0, 1.0, points)[None, :, None]
    return {"condition_index": ci, "start": s[:, 0], "goal": g[:, 0], "targets": s + t * (g - s)}


def _same_weights(a, b) -> bool:
    for net in NETS:
        sa, sb = getattr(a, net).state_dict(), getattr(b, net).state_dict()
        if not all(torch.equal(sa[k], sb[k]) for k in sa):
            return False
    return True


def test_held_out_conditions_are_not_in_the_training_data(tiny_data, tmp_path, monkeypatch):
    ds, depth = tiny_data
    held = T.selection_conditions(ds.condition_index, SELECT)
    assert len(set(held.tolist())) == 4 and set(held) <= set(ds.condition_index)
    assert held[0] == ds.condition_index[0] and held[-1] == ds.condition_index[-1]
    assert len(T.selection_conditions(ds.condition_index, PARAMS)) == 0  # off: nothing held out
    seen = {}
    prepare = T.prepare_data

    def spy(dataset, depth_table, path_targets=None, **kwargs):
        seen["columns"] = np.asarray(dataset.condition_index)
        seen["targets"] = np.asarray(path_targets["condition_index"])
        data = prepare(dataset, depth_table, path_targets, **kwargs)
        seen["shapes"] = (data.depth.shape[0], data.clearance.shape[1], data.shelf.shape[1])
        return data

    monkeypatch.setattr(T, "prepare_data", spy)
    paths = _path_targets(ds)
    params = dataclasses.replace(SELECT, steps=2, lambda_path=1.0, quality_conditions=0)
    out, _ = _train(tiny_data, tmp_path, "held", params, path_targets=paths)
    assert sorted(out["select"]["condition_indices"]) == sorted(held.tolist())
    n = len(ds.condition_index)
    assert not np.isin(seen["columns"], held).any() and len(seen["columns"]) == n - 4
    assert seen["shapes"] == (n - 4,) * 3
    assert not np.isin(seen["targets"], held).any()
    assert len(seen["targets"]) == len(paths["condition_index"]) - 2 * 4  # 2 targets each


def test_saved_model_is_the_snapshot_at_the_selected_step(tiny_data, tmp_path):
    ds, depth = tiny_data
    out, d = _train(tiny_data, tmp_path, "select")
    step = out["selected_step"]
    assert step < SELECT.steps  # else the test could not tell a snapshot from the final model
    model = load_model(d / "model.pt")
    assert model.step == step and model.train_params["select_every"] == 2
    # the rule: the first step of the best score (DVCLive's select curve)
    head, *rows = (d / "live/plots/metrics/select/line_success.tsv").read_text().splitlines()
    steps, scores = np.array([[float(x) for x in r.split("\t")] for r in rows]).T
    assert steps.tolist() == [2, 4, 6, 8] and steps[np.argmax(scores)] == step
    assert out["select"]["line_success"] == scores.max()
    # training is deterministic: a run stopping at the selected step ends with these weights
    short, ds_ = _train(tiny_data, tmp_path, "short", dataclasses.replace(SELECT, steps=step))
    assert _same_weights(model, load_model(ds_ / "model.pt"))
    # ... and the final networks (select only at the end) are other weights
    _, dl = _train(tiny_data, tmp_path, "last", dataclasses.replace(SELECT, select_every=8))
    last = load_model(dl / "model.pt")
    assert last.step == SELECT.steps and not _same_weights(model, last)
    # the score is the saved model's on the held-out conditions
    grid = {g.index: g for g in conditions("train")}
    items = [grid[i] for i in out["select"]["condition_indices"] for _ in range(2)]
    qset = build_quality_set(
        items, depth[[g.index for g in items]], T.SELECT_SAMPLES, 1, seed=T.SELECT_SEED
    )
    assert evaluate_quality(model, qset, Scene())["c/success"] == out["select"]["line_success"]


def test_dense_selection_scores_the_planners_verdict(tiny_data, tmp_path):
    """``select_metric: dense``: the score is the line's success with the line also densely
    free (never above the line success at the same step), the saved model's on the held-out
    conditions, and the selected step is the first of the best score."""
    ds, depth = tiny_data
    params = dataclasses.replace(SELECT, select_metric="dense")
    out, d = _train(tiny_data, tmp_path, "dense", params)
    plots = d / "live/plots/metrics/select"

    def curve(name):
        head, *rows = (plots / f"{name}.tsv").read_text().splitlines()
        return np.array([[float(x) for x in r.split("\t")] for r in rows]).T

    steps, dense = curve("dense_success")
    _, line = curve("line_success")
    assert steps.tolist() == [2, 4, 6, 8] and np.all(dense <= line)
    assert out["select"]["metric"] == "dense" and out["select"]["dense_success"] == dense.max()
    assert out["selected_step"] == steps[np.argmax(dense)]
    model = load_model(d / "model.pt")
    grid = {g.index: g for g in conditions("train")}
    items = [grid[i] for i in out["select"]["condition_indices"] for _ in range(2)]
    qset = build_quality_set(
        items, depth[[g.index for g in items]], T.SELECT_SAMPLES, 1, seed=T.SELECT_SEED
    )
    got = evaluate_quality(model, qset, Scene(), dense_step=T.SELECT_DENSE_STEP)
    assert got["c/dense_success"] == out["select"]["dense_success"]
    assert got["c/dense_success"] <= got["c/success"]


def test_candidate_selection_scores_the_planners_candidate_pass(tiny_data, tmp_path):
    """``select_metric: candidates``: the score is the K = 16 candidate pass's success on the
    held-out queries, logged, the saved model's, and the selected step the first of the best."""
    ds, depth = tiny_data
    params = dataclasses.replace(SELECT, select_metric="candidates")
    out, d = _train(tiny_data, tmp_path, "cand", params)
    head, *rows = (d / "live/plots/metrics/select/candidates_success.tsv").read_text().splitlines()
    steps, scores = np.array([[float(x) for x in r.split("\t")] for r in rows]).T
    assert steps.tolist() == [2, 4, 6, 8] and out["selected_step"] == steps[np.argmax(scores)]
    assert out["select"]["metric"] == "candidates"
    assert out["select"]["candidates_success"] == scores.max()
    grid = {g.index: g for g in conditions("train")}
    items = [grid[i] for i in out["select"]["condition_indices"] for _ in range(2)]
    qset = build_quality_set(
        items, depth[[g.index for g in items]], T.SELECT_SAMPLES, 1, seed=T.SELECT_SEED
    )
    model = load_model(d / "model.pt")
    assert candidate_success(model, qset, Scene(), T.SELECT_CANDIDATES) == scores.max()


def test_candidate_selection_without_the_planners_score_is_refused(tiny_data, tmp_path):
    params = dataclasses.replace(SELECT, select_metric="candidates")
    with pytest.raises(InputError, match="select_metric=candidates needs"):
        _train(tiny_data, tmp_path, "none", params, candidate_score=None)


def test_the_candidate_pass_frees_at_least_the_densely_free_lines(tiny_data):
    """The joint-space curves (``Planner(None)``: G = E = identity) on region-to-region queries:
    the straight joint line is their shortest candidate, so whenever it is densely free the
    candidate pass finds a free curve; the Bézier curves free some more."""
    _, depth = tiny_data
    train = conditions("train")
    items = [train[i] for i in range(0, 120, 5)]
    qset = build_quality_set(items, depth[[g.index for g in items]], 8, 1, seed=0)
    scene = Scene()
    lines = evaluate_quality(_JointSpace, qset, scene, dense_step=0.01)["c/dense_success"]
    curves = candidate_success(None, qset, scene, 16)
    assert curves >= lines and curves > 0
    assert candidate_success(None, qset, scene, 1) == lines  # K = 1: the line alone


def test_resumed_selecting_run_keeps_the_best_snapshot_so_far(tiny_data, tmp_path):
    whole, a = _train(tiny_data, tmp_path, "whole")
    part, b = _train(tiny_data, tmp_path, "parts", stop_after=3)
    assert part == {"interrupted_at": 3}
    rest, _ = _train(tiny_data, tmp_path, "parts")
    assert rest["resumed_from"] == 3 and rest["selected_step"] == whole["selected_step"]
    assert rest["select"] == whole["select"]
    assert _same_weights(load_model(a / "model.pt"), load_model(b / "model.pt"))


def test_selection_off_records_no_selection_keys():
    assert TrainParams().select_every == 0
    assert load_section("train", TrainParams, REPO / "params.yaml").select_every == 0
    assert not set(T.SELECTION_KEYS) & set(T.recorded_params(PARAMS))
    assert set(T.SELECTION_KEYS) <= set(T.recorded_params(SELECT))


@pytest.mark.parametrize(
    "key, value",
    [
        ("select_every", -1),
        ("select_conditions", 0),
        ("select_queries", 0),
        ("select_queries", 7),
        ("select_metric", "planner"),
        ("select_metric", "Candidates"),
    ],
)
def test_bad_selection_values_are_refused(key, value):
    with pytest.raises(InputError, match=f"train.{key}"):
        dataclasses.replace(SELECT, **{key: value}).validate()


def test_more_selection_conditions_than_the_dataset_has_are_refused(tiny_data, tmp_path):
    n = len(tiny_data[0].condition_index)
    too_many = dataclasses.replace(SELECT, select_conditions=n)
    with pytest.raises(InputError, match=f"train.select_conditions.*{n} training conditions"):
        _train(tiny_data, tmp_path, "many", too_many)


def test_a_variant_may_turn_selection_on(tmp_path):
    """``make experiment ... SET="-S variants.flow_pathdistill.select_every=500"``."""
    raw = yaml.safe_load((REPO / "params.yaml").read_text())
    raw["variants"]["flow_pathdistill"].update(select_every=500, steps=12000)
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(raw))
    train = load_section("train", TrainParams, path)
    p = T.variant_params(train, "flow_pathdistill", load_variants(path))
    assert (p.select_every, p.select_conditions, p.steps) == (500, 48, 12000)
    raw["variants"]["flow_pathdistill"]["select_conditions"] = 0
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(InputError, match="select_conditions"):
        load_variants(path)


class _JointSpace:
    """G = E = identity on scaled joints: the latent line is the straight joint line."""

    @staticmethod
    def encode(theta, depth):
        from latentcgan.world.scene import scale_joints

        return scale_joints(np.asarray(theta))

    @staticmethod
    def generate(z, depth):
        from latentcgan.world.scene import unscale_joints

        return unscale_joints(np.asarray(z))


def test_dense_success_is_the_line_success_with_the_dense_verdict(tiny_data, monkeypatch):
    """``evaluate_quality(dense_step=...)``: a success also needs the dense check to pass; a
    dense check that always passes gives (c)'s success, one that always fails gives 0."""
    _, depth = tiny_data
    train = conditions("train")
    items = [train[i] for i in range(0, 60, 5)]
    qset = build_quality_set(items, depth[[g.index for g in items]], 8, 2, seed=0)
    # lines between the two postures of one region (short, mostly free), region by region
    pick = np.arange(len(items)) % len(REGIONS) * 2
    qset = dataclasses.replace(qset, query=np.stack([pick, pick + 1], axis=1))
    scene = Scene()
    plain = evaluate_quality(_JointSpace, qset, scene)
    assert "c/dense_success" not in plain and plain["c/success"] > 0
    real = evaluate_quality(_JointSpace, qset, scene, dense_step=0.01)
    assert 0 <= real["c/dense_success"] <= real["c/success"] == plain["c/success"]
    monkeypatch.setattr(Scene, "path_first_collision", lambda self, path, step=0.01: None)
    assert evaluate_quality(_JointSpace, qset, scene, 0.01)["c/dense_success"] == plain["c/success"]
    monkeypatch.setattr(Scene, "path_first_collision", lambda self, path, step=0.01: 0)
    assert evaluate_quality(_JointSpace, qset, scene, 0.01)["c/dense_success"] == 0
